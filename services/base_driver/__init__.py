"""Drives the Arduino Due over the framed serial link and publishes wheel odometry."""
