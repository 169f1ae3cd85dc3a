"""HOIGPT-ROS: language-driven hand-object interaction generation for ROS 2 robots."""

__version__ = "0.1.0"
