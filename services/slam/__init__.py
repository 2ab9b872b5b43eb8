"""Builds a map with scan matching, loop closure and a pose graph."""
