"""Bags: record, read back, verify and recover rosbag2 bags with rosbags (no rclpy)."""
