"""Fuses wheel odometry and IMUs with an EKF into the odom frame."""
