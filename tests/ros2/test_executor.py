"""The executor a ROS 2 session spins: rclpy's events executor by default, the single-threaded
one on request (``GH_BT_ROS2_EXECUTOR=single``) or where the events executor cannot start; a
value that is neither is refused with the variable named. Both carry a message from a
publisher to a subscription of the same session."""

from __future__ import annotations

import io
import sys
import time

import pytest

from tests.ros2.conftest import needs_rclpy

pytestmark = needs_rclpy


def _round_trip(session) -> list[str]:
    from std_msgs.msg import String

    node = session.node("executor_probe")
    got: list[str] = []
    node.create_subscription(String, "/executor_probe", lambda m: got.append(m.data), 10)
    pub = node.create_publisher(String, "/executor_probe", 10)
    deadline = time.monotonic() + 10.0
    while not got and time.monotonic() < deadline:
        pub.publish(String(data="hello"))
        session.spin_once(0.05)
    return got


@pytest.mark.parametrize("choice", ["events", "single", ""])
def test_the_session_spins_the_chosen_executor(monkeypatch, choice):
    from rclpy.executors import SingleThreadedExecutor

    from gh_bt.ros2.session import EXECUTOR_ENV, Session

    pytest.importorskip("rclpy.experimental")
    monkeypatch.setenv(EXECUTOR_ENV, choice)
    with Session() as session:
        single = isinstance(session.executor, SingleThreadedExecutor)
        assert single == (choice == "single")  # "" is the default: events
        got = _round_trip(session)
        assert got and got[0] == "hello"


def test_a_stderr_without_a_file_gets_the_single_threaded_executor(monkeypatch):
    """The events executor turns on faulthandler on sys.stderr, which needs a file."""

    from rclpy.executors import SingleThreadedExecutor

    from gh_bt.ros2.session import EXECUTOR_ENV, Session

    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with Session() as session:
        assert isinstance(session.executor, SingleThreadedExecutor)
        got = _round_trip(session)
        assert got and got[0] == "hello"


def test_an_unknown_executor_is_refused_naming_the_variable(monkeypatch):
    from gh_bt.ros2 import Ros2Error
    from gh_bt.ros2.session import EXECUTOR_ENV, Session

    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    with pytest.raises(Ros2Error, match="GH_BT_ROS2_EXECUTOR='multi': expected events or single"):
        Session()
