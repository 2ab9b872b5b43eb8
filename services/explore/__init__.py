"""Explores an unknown world: picks frontiers on the live map and sends the robot."""
