"""The tuner on a ROS 1 robot: ``python -m ptdrl.ros.node`` (``node.py``, needs rospy) or
``roslaunch ptdrl ptdrl_tuner.launch run:=<run folder>``; its ROS-free logic (inputs, fallback,
change detection) is ``logic.py``. Importing this package imports no ROS module."""

from __future__ import annotations

import sys
from types import SimpleNamespace

# Debian's ROS 1 packages (python3-rospy, ...) live in the system Python's dist-packages, which a
# virtual environment does not see.
ROS_DIST_PACKAGES = "/usr/lib/python3/dist-packages"
INSTALL_HINT = (
    "install ROS 1: apt-get install ros-core python3-rospy python3-nav-msgs "
    "python3-geometry-msgs python3-dynamic-reconfigure (Debian; python3-nav-msgs forgets to "
    "depend on python3-geometry-msgs), or source a ROS distro (ROS Noetic: "
    "source /opt/ros/noetic/setup.bash)"
)


def import_ros() -> SimpleNamespace:
    """The ROS 1 modules the node uses (``rospy``, ``numpy_msg``, the message types and
    dynamic_reconfigure's ``Client``). Where ``import rospy`` fails (a virtual environment),
    :data:`ROS_DIST_PACKAGES` is appended to the END of ``sys.path`` (the environment's numpy and
    torch still win) and the imports are tried again; an ImportError says what to install."""
    try:
        import rospy
    except ImportError:
        if ROS_DIST_PACKAGES not in sys.path:
            sys.path.append(ROS_DIST_PACKAGES)
        try:
            import rospy
        except ImportError as err:
            raise ImportError(f"ptdrl.ros needs rospy ({err}): {INSTALL_HINT}") from err
    try:
        from dynamic_reconfigure.client import Client
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import OccupancyGrid, Odometry
        from rospy.numpy_msg import numpy_msg
        from std_msgs.msg import String
    except ImportError as err:
        raise ImportError(f"ptdrl.ros: {err}: {INSTALL_HINT}") from err
    return SimpleNamespace(
        rospy=rospy,
        numpy_msg=numpy_msg,
        Client=Client,
        OccupancyGrid=OccupancyGrid,
        Odometry=Odometry,
        Twist=Twist,
        String=String,
    )
