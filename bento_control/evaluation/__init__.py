"""Offline evaluation of bags: loading a recording, metrics, the re-learning counterfactual,
figures (ROS-free)."""
