"""The rig loop: the four rig nodes' cores called directly, once per period, in real time."""
