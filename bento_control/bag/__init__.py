"""Bags: rosbag2-compatible MCAP writing and reading (ROS-free parts; no rosbag2_py needed)."""
