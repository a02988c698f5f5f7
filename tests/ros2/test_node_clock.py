""":class:`gh_bt.ros2.robot.NodeClock` on ``/clock`` (``use_sim_time``): a Ctrl-C anywhere in
``sleep_until`` leaves the clock working, with the spinning thread still taking ``/clock``."""

from __future__ import annotations

from typing import Any

import pytest

from tests.interrupts import CtrlCAtReturn
from tests.ros2.conftest import eventually, needs_rclpy

pytestmark = needs_rclpy


def _sleep_counting_returns(clock: Any, nth: int) -> tuple[str, int]:
    """``clock.sleep_until`` a time the clock never reaches (it stalls), with a Ctrl-C as the
    ``nth`` function called in it returns: how it ended, and how many returns it had."""

    from gh_bt.ros2.robot import ClockStalled

    with CtrlCAtReturn(nth) as ctrl_c:
        try:
            clock.sleep_until(clock.now() + 100.0)
            ended = "returned"
        except KeyboardInterrupt:
            ended = "interrupted"
        except ClockStalled:
            ended = "stalled"
    return ended, ctrl_c.returns


def test_a_ctrl_c_anywhere_in_sleep_until_leaves_the_clock_taking_clock_messages() -> None:
    from rosgraph_msgs.msg import Clock

    from gh_bt.ros2.robot import NodeClock
    from gh_bt.ros2.session import CLOCK_QOS, Session, stamp_msg

    session = Session(["-p", "use_sim_time:=true"])
    try:
        sim = session.node("test_sim_clock")
        pub = sim.create_publisher(Clock, "/clock", CLOCK_QOS)
        session.spin_in_background()
        t = 1.0

        def tick(clock: NodeClock) -> None:
            """Two /clock steps, each seen by the clock: its jump callback ran both times."""

            nonlocal t
            for _ in range(2):
                t += 1.0
                pub.publish(Clock(clock=stamp_msg(t)))
                eventually(lambda at=t: clock.now() >= at - 1e-9, 5.0, f"the clock at {t:g} s")

        clock = NodeClock(session.node("test_executive"), session, 0.06)
        eventually(lambda: clock.sim_time, 5.0, "use_sim_time")
        tick(clock)
        nth, interrupted = 1, 0
        while nth < 200:
            ended, returns = _sleep_counting_returns(clock, nth)
            if ended != "interrupted":  # it stalled before its nth return: all were tried
                assert ended == "stalled" and returns < nth
                break
            interrupted += 1
            tick(clock)  # the spinning thread still runs the clock's jump callback
            nth += 1
        assert interrupted >= 10, interrupted
    finally:
        session.close()


@pytest.mark.parametrize("moves", [True, False])
def test_sleep_until_wakes_when_the_clock_moves_and_stalls_when_it_does_not(moves: bool) -> None:
    import threading
    import time

    from rosgraph_msgs.msg import Clock

    from gh_bt.ros2.robot import ClockStalled, NodeClock
    from gh_bt.ros2.session import CLOCK_QOS, Session, stamp_msg

    session = Session(["-p", "use_sim_time:=true"])
    try:
        sim = session.node("test_sim_clock")
        pub = sim.create_publisher(Clock, "/clock", CLOCK_QOS)
        clock = NodeClock(session.node("test_executive"), session, 0.5)
        session.spin_in_background()
        pub.publish(Clock(clock=stamp_msg(1.0)))
        eventually(lambda: clock.now() >= 1.0, 5.0, "the first /clock")
        done = threading.Event()

        def publish() -> None:  # 10 ms of simulated time every 2 ms, to 1.5 s
            for k in range(1, 51):
                if done.is_set():
                    return
                pub.publish(Clock(clock=stamp_msg(1.0 + 0.01 * k)))
                time.sleep(0.002)

        feeder = threading.Thread(target=publish, daemon=True)
        if moves:
            feeder.start()
            clock.sleep_until(1.3)
            assert 1.3 <= clock.now() < 1.5
        else:
            t0 = time.monotonic()
            with pytest.raises(ClockStalled, match="no /clock for 0.5 s"):
                clock.sleep_until(1.3)
            assert time.monotonic() - t0 >= 0.5
        done.set()
        if moves:
            feeder.join()
    finally:
        session.close()
