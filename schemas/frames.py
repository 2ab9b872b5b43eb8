"""The robot's frame ids: map → odom → base_link → laser, imu, phone."""

MAP = "map"
ODOM = "odom"
BASE_LINK = "base_link"
LASER = "laser"
IMU = "imu"
PHONE = "phone"
