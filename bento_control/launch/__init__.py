"""Launching a session: node processes, supervision, the launcher's monitor node, ROS domains."""
