"""Khepera robot simulator: environments, noise stream, simulator core and ROS node."""
