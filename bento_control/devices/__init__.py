"""Input devices: the evdev gamepad, an EMG stream over LSL, synthetic EMG (ROS-free)."""
