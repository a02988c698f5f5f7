"""gh-bt on ROS 2: the perception node, the executive's robot over topics, and bag reading.

The optional extra ``pip install 'gh-bt[ros2]'`` brings rclpy, Fast DDS and the message packages
as wheels (no ROS installation needed) and ``rosbags``. Nothing here imports rclpy until a node
is made, so ``gh_bt.ros2`` itself, :mod:`gh_bt.ros2.images`, :mod:`gh_bt.ros2.domain` and
:mod:`gh_bt.ros2.bags` (which needs only ``rosbags``) load without it.

* :mod:`gh_bt.ros2.session` -- one ROS 2 context: arguments, QoS profiles, stamps, spinning;
* :mod:`gh_bt.ros2.wire` -- gh-bt's values as ROS 2 messages and back;
* :mod:`gh_bt.ros2.perception_node` -- ``gh_bt_perception``: every depth frame answered on
  ``/diagnostics``, ``/rail_pose`` and ``/ground_boundary``;
* :mod:`gh_bt.ros2.robot` -- :class:`~gh_bt.ros2.robot.Ros2Robot`, the
  :class:`gh_bt.robot.Robot` of any robot whose drivers speak the thesis's topics;
* :mod:`gh_bt.ros2.observer` -- what the executive node publishes about its run;
* :mod:`gh_bt.ros2.images` -- depth images and camera info from message fields (numpy only);
* :mod:`gh_bt.ros2.bags` -- depth frames from rosbag2 and ROS 1 bags (``rosbags`` only);
* :mod:`gh_bt.ros2.domain` -- a private DDS domain on the loopback interface (tests, tools).

Topic and frame names are :mod:`gh_bt.topics`'s; docs/ros2.md lists them with types and QoS.
"""

from __future__ import annotations

from gh_bt.errors import GhBtError

__all__ = [
    "INSTALL_HINT",
    "Ros2Error",
    "Ros2Unavailable",
    "require_rclpy",
    "require_rosbags",
]

#: what to install for every ROS 2 feature
INSTALL_HINT = "pip install 'gh-bt[ros2]'"


class Ros2Unavailable(GhBtError):
    """The ROS 2 extra is not installed (the message says what to install)."""


class Ros2Error(GhBtError):
    """A ROS 2 graph that does not behave: a topic or the clock that stays silent, bad
    ``--ros-args``, a message gh-bt cannot use."""


def require_rclpy(what: str = "ROS 2") -> None:
    """Raise :class:`Ros2Unavailable` (one line: what to install) unless rclpy imports."""

    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        raise Ros2Unavailable(
            f"{what} needs rclpy, which is not installed ({exc}): {INSTALL_HINT}"
        ) from None


def require_rosbags(what: str = "reading bags") -> None:
    """Raise :class:`Ros2Unavailable` unless ``rosbags`` is installed."""

    try:
        import rosbags  # noqa: F401
    except ImportError as exc:
        raise Ros2Unavailable(
            f"{what} needs rosbags, which is not installed ({exc}): {INSTALL_HINT}"
        ) from None
