"""Command lines of the suite's executables (pure Python, no rclpy).

``ros2 run pkg exe ARGS --ros-args ...`` hands a program its own arguments followed by the ROS
ones; :func:`split_ros_args` is the one place that separates them.
"""
from __future__ import annotations

import sys

ROS_ARGS = "--ros-args"


def split_ros_args(argv=None) -> tuple[list, list]:
    """(the program's own arguments, the ROS arguments from ``--ros-args`` on).

    ``argv`` excludes the program name (``sys.argv[1:]`` when None). Everything from the first
    ``--ros-args`` on (``--remap``, ``-p``, ``--params-file`` ...) is ROS's, as rcl reads it.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if ROS_ARGS in argv:
        i = argv.index(ROS_ARGS)
        return argv[:i], argv[i:]
    return argv, []


def user_args(argv=None) -> list:
    """The program's own arguments (what argparse should see)."""
    return split_ros_args(argv)[0]
