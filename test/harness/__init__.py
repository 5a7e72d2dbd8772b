"""Helpers for tests that run real ROS 2 processes on loopback."""
