"""softleg simulation: the joint-space plant of the soft leg and its ROS simulator node."""
