"""Simulates the robot and its world behind the real device wire formats."""
