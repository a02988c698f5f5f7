"""Control nodes on the simulated clock: timeout, retry, repeat, recovery, guard, for_each_rail."""

from __future__ import annotations

from py_trees.common import Status

from gh_bt.testing import FakeRobot, Harness
from gh_bt.trees.mission import Layout


def test_timeout_fails_and_halts_its_child_on_the_simulated_clock():
    robot = FakeRobot(x=-1.5)
    h = Harness("timeout:\n  seconds: 1.0\n  child: enter_rail", robot=robot)
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.FAILURE
    assert len(trace) in (21, 22)  # 1 s at 20 Hz
    child = h.root.children[0]
    assert child.status is Status.INVALID  # halted
    assert robot.command_v.is_zero
    assert "timed out" in h.root.feedback_message


def test_timeout_passes_success_through():
    trace = Harness("timeout: {seconds: 5, child: {wait: {seconds: 1}}}").tick(200, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 21


def test_retry_runs_the_child_again_after_a_failure():
    robot = FakeRobot()
    robot.rail_visible = False
    h = Harness("retry:\n  attempts: 3\n  child: rail_detected", robot=robot)
    trace = h.tick(2, until="done")
    assert trace == [Status.RUNNING, Status.RUNNING]  # first attempt failed, retrying
    robot.rail_visible = True
    trace = h.tick(10, until="done")
    assert trace[-1] is Status.SUCCESS


def test_retry_gives_up_after_its_attempts():
    robot = FakeRobot()
    robot.rail_visible = False
    h = Harness("retry: {attempts: 3, child: rail_detected}", robot=robot)
    trace = h.tick(50, until="done")
    assert trace[-1] is Status.FAILURE
    assert len(h.perception.calls) == 3


def test_repeat_runs_the_child_n_times():
    trace = Harness("repeat: {times: 3, child: {wait: {seconds: 0.5}}}").tick(200, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 3 * 11


def test_recovery_recovers_then_retries_the_child():
    robot = FakeRobot(x=-1.5)
    robot.rail_visible = False
    h = Harness(
        "recovery:\n  retries: 2\n  child: rail_detected\n  recover: {move: {axis: x, distance_m: -0.2}}",
        robot=robot,
    )
    h.tick(3)
    assert robot.command_v.vx < 0  # recovering: backing off
    robot.rail_visible = True
    trace = h.tick(400, until="done")
    assert trace[-1] is Status.SUCCESS
    assert h.root.used == 1
    assert robot.x < -1.65


def test_recovery_fails_when_the_budget_is_spent():
    robot = FakeRobot()
    robot.rail_visible = False
    h = Harness(
        "recovery: {retries: 2, child: rail_detected, recover: {wait: {seconds: 0.2}}}", robot=robot
    )
    trace = h.tick(200, until="done")
    assert trace[-1] is Status.FAILURE and h.root.used == 2
    assert "after 2 recoveries" in h.root.feedback_message


def test_guard_halts_the_child_when_the_condition_fails():
    robot = FakeRobot(x=-1.5)
    h = Harness(
        "guard:\n  condition: off_rail\n  child: {move: {axis: x, distance_m: 3.0}}", robot=robot
    )
    trace = h.tick(400, until="done")
    assert trace[-1] is Status.FAILURE  # drove forward until the sensor reached the pipe
    assert robot.true_on_rail()
    assert robot.command_v.is_zero


def test_for_each_rail_runs_once_per_rail_and_fails_fast():
    layout = Layout(rails=4)
    h = Harness("for_each_rail: {child: {wait: {seconds: 0.1}}}", layout=layout)
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 4 * 3
    assert [r.result for r in h.executive.rails] == ["done"] * 4

    robot = FakeRobot(layout)
    robot.rail_visible = False
    h = Harness("for_each_rail: {child: rail_detected}", robot=robot, layout=layout)
    trace = h.tick(100, until="done")
    assert trace[-1] is Status.FAILURE
    assert [r.result for r in h.executive.rails] == [
        "failed",
        "not reached",
        "not reached",
        "not reached",
    ]


def test_parallel_policies():
    one = Harness(
        "parallel:\n  policy: one\n  children: [{wait: {seconds: 0.5}}, {wait: {seconds: 2}}]"
    )
    trace = one.tick(100, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 11
    assert one.root.children[1].status is Status.INVALID  # the slower child was halted
    every = Harness("parallel:\n  children: [{wait: {seconds: 0.5}}, {wait: {seconds: 1}}]")
    trace = every.tick(100, until="done")
    assert trace[-1] is Status.SUCCESS and len(trace) == 21


def test_sigterm_during_a_run_is_an_estop(tmp_path):
    import json
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    mission = Path(__file__).resolve().parents[2] / "missions" / "thesis.yaml"
    log = tmp_path / "run.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gh_bt", "run", str(mission), "--json", "--log", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not (log.exists() and log.stat().st_size > 0) and time.monotonic() < deadline:
        time.sleep(0.05)  # the run has started once its log gets its first block
    os.kill(proc.pid, signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    summary = json.loads(out)
    assert summary["status"] == "stopped" and "SIGTERM" in summary["reason"]
