"""Running the system without ROS processes: the ROS-free session loop."""
