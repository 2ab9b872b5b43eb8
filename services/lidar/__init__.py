"""Reads a 2D lidar on a serial port and publishes one LaserScan per revolution."""
