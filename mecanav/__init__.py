"""mecanav: a ROS-free navigation stack for a four-wheeled mecanum robot over Zenoh."""

__version__ = "0.1.0"
