"""ROS 2 interface of the planner: the gait_planner node (the only package part using rclpy)."""
