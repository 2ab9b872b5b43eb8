"""Bridges a phone (or the MPU6050) to the robot as an Imu in base_link."""
