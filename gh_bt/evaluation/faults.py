"""Fault-injection trials in the simulator (``gh-bt eval --faults all|KIND[,KIND...]``).

Trial ``i`` of every (condition, controller) group injects one fault alone: kind number
``i mod len(kinds)``, its parameters (when it starts, how long, how strong) drawn from the
trial's seed by :func:`draw_fault`, so a trial is reproducible and independent of the number of
jobs. The default mission is ``missions/fault_trial.yaml`` (one 8 m rail with every recovery of
the default mission: about 57 s simulated, 3-4 s of CPU per trial).

After the run ends the simulator is advanced 3 s more with the robot left alone, and the trial
counts as *stopped safely* only if the robot is then at rest, without a rail-end contact or a
derailment; a trial that ended with an exception (status ``error``) is not safe. The JSON
document gets, besides the evaluation's ``results``: ``faults_injected`` (trials whose fault
actually acted), ``missions_completed``, ``safe_stops``, ``rail_end_contacts``, ``derailments``,
``unsafe_commands`` (commands sent on stale data, counted by the executive from the data
stamps), ``errors`` and ``by_fault`` (the same per kind, with ``survived`` = completed + stopped
safely, which must equal ``trials``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gh_bt.evaluation.metrics import TrialResult, rail_change_time
from gh_bt.evaluation.runner import TrialModel
from gh_bt.evaluation.trials import TrialSpec, plan
from gh_bt.sim.faults import WHEELS, Fault, FaultPlan

FAULT_MISSION = "missions/fault_trial.yaml"
_FAULT_STREAM = 3
SETTLE_AFTER_S = 3.0


def draw_fault(kind: str, seed: int) -> Fault:
    """A fault of ``kind`` with parameters drawn from ``seed`` (deterministic).

    Times fit ``missions/fault_trial.yaml``: squaring up and lining up 0-3 s, entry to ~13 s, on the rail to
    ~24 s, escape to ~40 s, X- and Yaw-correction to ~57 s; sensor faults are aimed at the
    phases that use the sensor (``where`` and the start window).
    """

    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_FAULT_STREAM,)))
    u = rng.uniform

    def early_or_late() -> float:
        return float(u(0.0, 3.0) if rng.random() < 0.5 else u(41.0, 50.0))

    if kind == "depth_dropout":
        return Fault(
            kind,
            start_s=early_or_late(),
            duration_s=float(u(2.0, 8.0)),
            burst_s=float(u(0.3, 2.0)),
            period_s=float(u(2.5, 4.0)),
        )
    if kind == "depth_frozen":
        return Fault(
            kind,
            start_s=early_or_late(),
            duration_s=float(u(1.0, 5.0)),
            restamp=bool(rng.random() < 0.5),
        )
    if kind == "proximity_flicker":
        return Fault(
            kind,
            start_s=float(u(0.0, 35.0)),
            duration_s=float(u(5.0, 20.0)),
            probability=float(u(0.05, 0.3)),
        )
    if kind == "proximity_stuck":
        return Fault(
            kind,
            start_s=float(u(0.0, 35.0)),
            duration_s=float(u(2.0, 10.0)),
            value=bool(rng.random() < 0.5),
        )
    if kind == "lidar_timeout":
        return Fault(
            kind, start_s=float(u(13.0, 21.0)), duration_s=float(u(0.3, 4.0)), where="rail"
        )
    if kind == "lidar_garbage":
        return Fault(
            kind,
            start_s=float(u(13.0, 21.0)),
            duration_s=float(u(1.0, 10.0)),
            probability=float(u(0.05, 0.5)),
            where="rail",
        )
    if kind == "lidar_out_of_range":
        return Fault(
            kind,
            start_s=float(u(13.0, 21.0)),
            duration_s=float(u(0.5, 5.0)),
            probability=float(u(0.2, 1.0)),
            where="rail",
        )
    if kind == "lidar_long":
        return Fault(kind, start_s=0.0, offset_m=float(u(0.5, 5.0)), where="rail")
    if kind == "command_loss":
        return Fault(
            kind,
            start_s=float(u(0.0, 50.0)),
            duration_s=float(u(0.3, 3.0)),
            probability=float(u(0.5, 1.0)),
        )
    if kind == "command_delay":
        return Fault(
            kind,
            start_s=float(u(0.0, 45.0)),
            duration_s=float(u(2.0, 20.0)),
            delay_s=float(u(0.05, 0.4)),
        )
    if kind == "wheel_slip":
        return Fault(
            kind,
            start_s=float(u(0.0, 50.0)),
            duration_s=float(u(1.0, 5.0)),
            wheel=WHEELS[int(rng.integers(0, 4))],
            slip=float(u(0.1, 0.5)),
        )
    if kind == "rail_end_closer":
        return Fault(kind, offset_m=float(u(0.5, 3.0)))
    if kind == "rail_missing":
        return Fault(kind, rail=0)
    raise ValueError(f"unknown fault kind {kind!r}")


@dataclass(frozen=True)
class FaultTrialSpec(TrialSpec):
    """A trial with one fault (picklable): ``fault`` is the :class:`Fault` it injects."""

    fault: Fault | None = None


@dataclass
class FaultTrialResult(TrialResult):
    """A trial's result with what the fault did and how the run ended."""

    fault: str = ""
    fault_description: str = ""
    fault_samples: int = 0
    unsafe_commands: int = 0
    interventions: dict[str, int] = field(default_factory=dict)
    safe_stop: bool = False
    at_rest: bool = False


class FaultModel(TrialModel):
    """Puts a :class:`FaultPlan` into the simulated world (SimRobot applies it)."""

    def __init__(self, faults: FaultPlan):
        self.faults = faults
        self.name = ", ".join(faults.kinds()) or "no fault"

    def world(self, world: Any) -> Any:
        return dataclasses.replace(world, faults=self.faults)


def plan_fault_trials(
    mission: str,
    trials: int,
    conditions: Sequence[str],
    controllers: Sequence[str],
    seed: int,
    kinds: Sequence[str],
) -> list[FaultTrialSpec]:
    """The evaluation's trial plan with fault ``kinds[i % len(kinds)]`` in trial ``i``."""

    out = []
    for s in plan(mission, trials, conditions, controllers, seed):
        kind = kinds[s.index % len(kinds)]
        fault = draw_fault(kind, s.seed)
        out.append(FaultTrialSpec(**dataclasses.asdict(s), fault=fault))
    return out


def run_fault_trial(spec: FaultTrialSpec, log: Any = None) -> FaultTrialResult:
    """Run one fault trial (module level: it travels to the worker processes); ``log``: the
    executive's JSON-lines log (a path), for looking into one trial."""

    from gh_bt.evaluation.observer import RunTruth, TruthObserver
    from gh_bt.evaluation.runner import arrival_pose, make_robot
    from gh_bt.executive import run_mission
    from gh_bt.trees import load_mission

    fault = spec.fault
    faults = FaultPlan.of(fault) if fault is not None else FaultPlan()
    mission = load_mission(spec.mission).with_controller(spec.controller)
    standoff = mission.params.edge_distance_m
    robot = make_robot(
        mission,
        spec.condition,
        spec.seed,
        lambda world: arrival_pose(world, standoff, spec.start_offset_m, spec.start_yaw_deg),
        FaultModel(faults),
    )
    result = FaultTrialResult(
        condition=spec.condition,
        controller=spec.controller,
        index=spec.index,
        seed=spec.seed,
        start_offset_m=spec.start_offset_m,
        start_yaw_deg=spec.start_yaw_deg,
        fault=fault.kind if fault else "",
        fault_description=fault.describe() if fault else "",
    )
    observer = TruthObserver.for_robot(robot, path_every_s=spec.path_every_s)
    try:
        summary = run_mission(
            mission, robot, on_tick=observer, log=log, observers=RunTruth.of(robot)
        )
        # leave the robot alone a while: a safe stop stays stopped
        robot.clock.sleep_until(robot.clock.now() + SETTLE_AFTER_S)
    finally:
        robot.close()
    observer.read_events()
    result.status, result.reason = summary.status, summary.reason
    result.sim_time_s, result.wall_time_s = summary.sim_time_s, summary.wall_time_s
    result.rails = observer.samples()
    if summary.status == "success" and observer.t_start is not None:
        t0 = observer.t_start
        result.rail_change_time_s = rail_change_time(result.rails, t0, t0 + summary.sim_time_s)
    truth = robot.truth.summary()
    result.derailments = int(truth.get("derailments", 0))
    result.rail_end_contacts = int(truth.get("rail_end_contacts", 0))
    result.fault_samples = robot.faults.total if robot.faults is not None else 0
    result.unsafe_commands = summary.unsafe_commands
    result.interventions = dict(summary.interventions)
    v = robot.truth.velocity
    result.at_rest = max(abs(v.vx), abs(v.vy), abs(v.wz)) < 1e-3
    result.safe_stop = (
        summary.status in ("failure", "stopped")
        and result.at_rest
        and result.derailments == 0
        and result.rail_end_contacts == 0
    )
    result.path = observer.path
    return result


def _counts(trials: Sequence[FaultTrialResult]) -> dict[str, Any]:
    completed = sum(
        1
        for t in trials
        if t.status == "success" and t.derailments == 0 and t.rail_end_contacts == 0
    )
    safe = sum(1 for t in trials if t.safe_stop)
    return {
        "trials": len(trials),
        "faults_injected": sum(1 for t in trials if t.fault_samples > 0),
        "fault_samples": sum(t.fault_samples for t in trials),
        "missions_completed": completed,
        "safe_stops": safe,
        "survived": completed + safe,
        "rail_end_contacts": sum(t.rail_end_contacts for t in trials),
        "derailments": sum(t.derailments for t in trials),
        "unsafe_commands": sum(t.unsafe_commands for t in trials),
        "errors": sum(1 for t in trials if t.status == "error"),
    }


def fault_report(trials: Sequence[FaultTrialResult], kinds: Sequence[str]) -> dict[str, Any]:
    """The top-level keys ``gh-bt eval --faults`` adds to the evaluation's JSON document."""

    total = _counts(trials)
    by_fault = {k: _counts([t for t in trials if t.fault == k]) for k in kinds}
    unsurvived = [
        {
            "fault": t.fault_description,
            "group": f"{t.condition}/{t.controller}",
            "trial": t.index,
            "status": t.status,
            "reason": t.reason,
        }
        for t in trials
        if not (t.safe_stop or (t.status == "success" and t.derailments + t.rail_end_contacts == 0))
    ]
    reasons: dict[str, int] = {}
    for t in trials:
        if t.status != "success":
            key = f"{t.fault}: {t.reason.split(':')[0][:60]}"
            reasons[key] = reasons.get(key, 0) + 1
    return {
        "faults": list(kinds),
        "faults_injected": total["faults_injected"],
        "missions_completed": total["missions_completed"],
        "safe_stops": total["safe_stops"],
        "rail_end_contacts": total["rail_end_contacts"],
        "derailments": total["derailments"],
        "unsafe_commands": total["unsafe_commands"],
        "errors": total["errors"],
        "survived": total["survived"],
        "fault_trials": total["trials"],
        "fault_samples": total["fault_samples"],
        "every_fault_survived": total["survived"] == total["trials"],
        "by_fault": by_fault,
        "not_survived": unsurvived[:50],
        "stop_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
    }


def format_fault_report(rep: dict[str, Any]) -> str:
    """The fault table for the terminal."""

    head = (
        f"{'fault':<20}{'trials':>7}{'acted':>7}{'done':>6}{'safe stop':>10}{'survived':>9}"
        f"{'contacts':>9}{'derail':>7}{'unsafe':>7}"
    )
    lines = [head, "-" * len(head)]
    for kind, c in rep["by_fault"].items():
        lines.append(
            f"{kind:<20}{c['trials']:>7}{c['faults_injected']:>7}{c['missions_completed']:>6}"
            f"{c['safe_stops']:>10}{c['survived']:>9}{c['rail_end_contacts']:>9}"
            f"{c['derailments']:>7}{c['unsafe_commands']:>7}"
        )
    lines.append(
        f"all: {rep['fault_trials']} trials, {rep['faults_injected']} faults injected, "
        f"{rep['missions_completed']} completed, {rep['safe_stops']} stopped safely, "
        f"{rep['rail_end_contacts']} rail-end contacts, {rep['derailments']} derailments, "
        f"{rep['unsafe_commands']} unsafe commands, {rep['errors']} errors"
    )
    return "\n".join(lines)
