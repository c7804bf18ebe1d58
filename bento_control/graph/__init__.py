"""What the node graph is: topic names, the launch plan (nodes, parameters), lockstep step
gathering (ROS-free)."""
