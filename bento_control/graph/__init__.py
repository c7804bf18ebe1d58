"""What the node graph is: topic names, the launch plan (nodes, parameters) and what the
launcher announces of it, lockstep step gathering (ROS-free)."""
