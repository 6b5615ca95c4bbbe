"""The ROS nodes of the evolution side: the population manager and the recorder."""
