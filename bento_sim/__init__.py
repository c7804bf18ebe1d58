"""Bento Arm simulation (PyBullet) and the simulated user (no ROS outside ``node.py``)."""
