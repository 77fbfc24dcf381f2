"""FindShape Fleet's ROS 2 suite, on top of the three libraries (findshape_sim,
findshape_language, findshape_policy), which import without rclpy: the topic table, message
layouts, typed parameters, the node runner, the nodes, the bag recorder and the tools."""
