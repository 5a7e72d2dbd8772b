"""ROS 2 nodes of the rig: thin adapters around the ROS-free core."""
