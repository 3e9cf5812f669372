"""Cubic-spline walking patterns for a biped robot, planned offline and streamed over ROS 2."""

__version__ = '0.2.0'
