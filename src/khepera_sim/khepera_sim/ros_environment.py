"""Process-wide ROS set-up shared by every entry point (nodes and the `aem` command)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable


def prepare_ros_environment() -> None:
    """Keep DDS discovery on this machine and find the pip wheels' ament index.

    Both are defaults only: a user on a real robot network or a full ROS install keeps
    whatever they exported.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not os.environ.get("AMENT_PREFIX_PATH"):
        os.environ["AMENT_PREFIX_PATH"] = sys.prefix


def spin_node(make_node: Callable[[], object], name: str, args=None) -> int:
    """The Jazzy entry-point idiom: init, spin until Ctrl-C or shutdown, clean up.

    A node whose start-up fails on bad input (ValueError, OSError: a bad parameter or
    file) is reported as a fatal log line and exit code 1, not a traceback.
    """
    prepare_ros_environment()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (ValueError, OSError) as error:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {error}")
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
