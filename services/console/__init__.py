"""Serves the browser console: live map, robot, plans, and operator tools."""
