"""Ctrl-C while rclpy's C++ side runs: pybind11 swallows the ``KeyboardInterrupt`` raised while
it converts a message and raises ``RuntimeError("Unable to convert call argument ...")`` in its
place. A gh-bt ROS 2 command must still end as interrupted (exit 0 from ``ros2 perceive``, a
zero twist from the executive), not with that error's traceback."""

from __future__ import annotations

import os
import signal
import time

import pytest

from tests.ros2.conftest import needs_rclpy

pytestmark = needs_rclpy


def _as_pybind11_does(sig: int = signal.SIGINT) -> None:
    """A signal that arrives inside a conversion: its exception is replaced by pybind11's."""

    try:
        os.kill(os.getpid(), sig)
        time.sleep(1.0)  # the handler runs here
    except KeyboardInterrupt:
        raise RuntimeError("Unable to convert call argument '0' to Python object") from None
    raise AssertionError("the signal did not arrive")


def test_ctrl_c_swallowed_inside_rclpy_is_still_an_interrupt(session):
    from gh_bt.ros2.session import interrupts_kept

    with pytest.raises(KeyboardInterrupt), interrupts_kept():
        _as_pybind11_does()


def test_a_runtime_error_without_an_interrupt_stays_an_error(session):
    from gh_bt.ros2.session import interrupts_kept

    # an earlier interrupt (handled) does not turn a later error into one
    with pytest.raises(KeyboardInterrupt), interrupts_kept():
        _as_pybind11_does()
    with pytest.raises(RuntimeError, match="a real one"), interrupts_kept():
        raise RuntimeError("a real one")


def test_sigterm_of_the_ros2_commands_is_counted_too():
    from gh_bt.cli.ros2 import _sigterm_interrupts
    from gh_bt.ros2.session import interrupts_kept

    with pytest.raises(KeyboardInterrupt), _sigterm_interrupts(), interrupts_kept():
        _as_pybind11_does(signal.SIGTERM)


def test_the_session_gives_back_the_ctrl_c_handler_it_found():
    from gh_bt.ros2.session import Session

    before = signal.getsignal(signal.SIGINT)
    s = Session()
    try:
        assert signal.getsignal(signal.SIGINT) is not before
        with pytest.raises(KeyboardInterrupt):  # Ctrl-C still raises outside rclpy
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
    finally:
        s.close()
    assert signal.getsignal(signal.SIGINT) is before
