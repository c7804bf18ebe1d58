"""The switching system's pure cores: switching list, controller, EMG processing, haptic mapping
(ROS-free)."""
