"""The ROS 2 layer: the nodes (thin wrappers of the ROS-free blocks), their shared protocol
(`ros_common`) and the one-process graph runner. The only package that imports rclpy."""
