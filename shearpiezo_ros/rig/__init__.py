"""The rig loop's own pieces (pacing, scheduling): plain Python and numpy, no rclpy."""
