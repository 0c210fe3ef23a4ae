"""Process-wide ROS settings every entry point applies before `rclpy.init()`."""

import os
import sys


def prepare_ros_environment() -> None:
    """Keep DDS discovery on this machine and find the pip wheels' ament index.

    Both are defaults only: a user on a real robot network or a full ROS install keeps
    whatever they exported.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not os.environ.get("AMENT_PREFIX_PATH"):
        os.environ["AMENT_PREFIX_PATH"] = sys.prefix
