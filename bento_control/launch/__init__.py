"""Launching a session: node processes, supervision, the launcher's monitor node, the announced
plan, ROS domains."""
