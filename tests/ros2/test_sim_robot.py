"""``gh-bt ros2 sim`` with ``gh-bt run --robot ros2`` on the simulated clock: a mission that
succeeds with the embedded simulator's events; a simulator killed mid-run and Ctrl-C on the
executive both end in a zero Twist and a clear reason.

The simulator runs at 5x real time with a 10 Hz camera (rendering a frame costs more than a
simulated step: the clock waits for it), on ``missions/single_rail.yaml`` with its rail cut to
3 m (the same steps, 28 s of robot time instead of 45), so a whole mission stays within a minute
here.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

from tests.ros2.conftest import SINGLE, Inbox, eventually, needs_rclpy

pytestmark = needs_rclpy


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> str:
    """``missions/single_rail.yaml`` on a 3 m rail."""

    text = Path(SINGLE).read_text()
    assert "rail_length_m: 10.0" in text
    path = tmp_path_factory.mktemp("ros2_sim") / "single_rail_3m.yaml"
    path.write_text(text.replace("rail_length_m: 10.0", "rail_length_m: 3.0"))
    return str(path)


def _sim(mission: str) -> tuple[str, ...]:
    return ("ros2", "sim", "--mission", mission, "--real-time-factor", "5", "--camera-rate-hz", "10")  # fmt: skip


def _run(mission: str, patient: bool = False) -> tuple[str, ...]:
    # a busy machine (two test workers, other jobs) may take long to start the simulator
    args = (
        *("run", mission, "--robot", "ros2", "--json"),
        *("--ros-args", "-p", "use_sim_time:=true", "-p", "startup_timeout_s:=90"),
    )
    # and to render a frame, while the simulated clock waits
    return (*args, "-p", "clock_timeout_s:=30") if patient else args


def _listen(session: Any) -> dict[str, Inbox]:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from rclpy.qos import HistoryPolicy, QoSProfile
    from std_msgs.msg import String

    from gh_bt.ros2.session import COMMAND_QOS, LATCHED_QOS, STATUS_QOS

    # the listener counts every status the executive published: its own queue holds 1000, so
    # that a test process busy with the embedded mission loses none (with STATUS_QOS's 10 it
    # lost 5 of 96 in a CI replica); reliability and durability as the publisher's
    every_status = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=STATUS_QOS.reliability,
        durability=STATUS_QOS.durability,
    )
    node = session.node("test_listener")
    inboxes = {"twist": Inbox(), "diagnostics": Inbox(), "tree": Inbox()}
    node.create_subscription(Twist, "/velocity_command", inboxes["twist"], COMMAND_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", inboxes["diagnostics"], every_status)
    node.create_subscription(String, "/gh_bt/tree", inboxes["tree"], LATCHED_QOS)
    session.spin_in_background()
    return inboxes


def _moving(inbox: Inbox) -> bool:
    return any(m.linear.x or m.linear.y or m.angular.z for m in inbox.snapshot())


def _wait_until_moving(inbox: Inbox, *procs: Any) -> None:
    deadline = time.monotonic() + 180
    while not _moving(inbox):
        alive = all(p.proc.poll() is None for p in procs)
        if not alive or time.monotonic() > deadline:
            pytest.fail("the robot was never driven:\n" + "\n".join(p.output() for p in procs))
        time.sleep(0.05)


def _last_is_zero(inbox: Inbox) -> bool:
    msgs = inbox.snapshot()
    return bool(msgs) and not (msgs[-1].linear.x or msgs[-1].linear.y or msgs[-1].angular.z)


def _summary(run: Any) -> dict[str, Any]:
    lines = run.stdout().splitlines()
    assert lines, run.output()
    return json.loads(lines[-1])


def _statuses(inbox: Inbox, name: str) -> list[Any]:
    return [s for arr in inbox.snapshot() for s in arr.status if s.name == name]


def test_a_mission_on_the_ros2_simulator_succeeds_with_the_embedded_simulators_events(
    gh_bt, session, short
):
    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import run_mission
    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.trees import load_mission

    sim = gh_bt("sim", *_sim(short))
    inbox = _listen(session)
    run = gh_bt("run", *_run(short, patient=True))
    mission = load_mission(short)  # the same mission in the embedded simulator, meanwhile
    robot = build_robot(RobotOptions("sim", mission=mission))
    embedded = run_mission(mission, robot, observers=RunTruth.of(robot))
    assert embedded.ok
    assert run.wait(240) == 0, run.output()
    summary = _summary(run)
    assert (summary["status"], summary["rails_done"]) == ("success", 1), run.output()
    # the simulator and this test's listener acknowledged the last zero Twist before it exited
    assert "not acknowledged" not in run.output()
    sim.interrupt()
    assert sim.wait(30) == 0, sim.output()
    truth = [line for line in sim.stdout().splitlines() if line.startswith("simulator truth: ")]
    assert truth, sim.output()
    counts = json.loads(truth[-1].split(": ", 1)[1])
    assert counts == {k: embedded.truth[k] for k in counts}, (counts, embedded.truth)
    assert counts["rail_entries"] == 1 and counts["derailments"] == 0
    # what the executive node published about its run
    perception = _statuses(inbox["diagnostics"], "gh_bt/perception")
    assert len(perception) == summary["corrections"]
    assert {kv.key for kv in perception[0].values} >= {"rail_found", "cx_error_px", "latency_ms"}
    tree = _statuses(inbox["diagnostics"], "gh_bt/tree")
    assert tree and {kv.key: kv.value for kv in tree[-1].values}["status"] == "success"
    assert "one rail" in inbox["tree"].snapshot()[-1].data
    assert _last_is_zero(inbox["twist"])


def test_killing_the_simulator_mid_run_stops_the_executive_with_a_zero_command(
    gh_bt, session, short
):
    sim = gh_bt("sim", *_sim(short))
    inbox = _listen(session)
    run = gh_bt("run", *_run(short))
    _wait_until_moving(inbox["twist"], sim, run)
    sim.proc.kill()
    assert run.wait(60) == 1, run.output()
    summary = _summary(run)
    assert summary["status"] == "error"
    assert "no /clock" in summary["reason"] and "simulator" in summary["reason"]
    eventually(lambda: _last_is_zero(inbox["twist"]), 10, "a zero Twist")


def test_ctrl_c_on_the_executive_publishes_a_zero_twist(gh_bt, session, short):
    sim = gh_bt("sim", *_sim(short))
    inbox = _listen(session)
    run = gh_bt("run", *_run(short, patient=True))
    _wait_until_moving(inbox["twist"], sim, run)
    run.interrupt()
    assert run.wait(60) == 1, run.output()
    summary = _summary(run)
    assert (summary["status"], summary["reason"]) == ("stopped", "interrupted")
    eventually(lambda: _last_is_zero(inbox["twist"]), 10, "a zero Twist")
