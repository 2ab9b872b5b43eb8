"""Localizes the robot on a saved map with a particle filter."""
