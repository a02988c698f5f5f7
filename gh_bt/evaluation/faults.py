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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gh_bt.evaluation.metrics import TrialResult
from gh_bt.evaluation.runner import TrialModel, run_in_sim, trial_result
from gh_bt.evaluation.trials import TrialSpec, plan
from gh_bt.sim.faults import WHEELS, Fault, FaultPlan

__all__ = [
    "FAULT_DRAWS",
    "FAULT_MISSION",
    "SETTLE_AFTER_S",
    "Draw",
    "FaultModel",
    "FaultTrialResult",
    "FaultTrialSpec",
    "draw_fault",
    "fault_report",
    "format_fault_report",
    "plan_fault_trials",
    "run_fault_trial",
]

FAULT_MISSION = "missions/fault_trial.yaml"
_FAULT_STREAM = 3
SETTLE_AFTER_S = 3.0


Draw = Callable[[np.random.Generator], Any]


def _uniform(low: float, high: float) -> Draw:
    return lambda rng: float(rng.uniform(low, high))


def _fixed(value: Any) -> Draw:
    return lambda rng: value


def _coin(rng: np.random.Generator) -> bool:
    return bool(rng.random() < 0.5)


def _early_or_late(rng: np.random.Generator) -> float:
    """A start while squaring up and lining up (0-3 s) or during the X- and Yaw-correction."""

    return float(rng.uniform(0.0, 3.0) if rng.random() < 0.5 else rng.uniform(41.0, 50.0))


def _wheel(rng: np.random.Generator) -> str:
    return WHEELS[int(rng.integers(0, 4))]


#: How each fault kind is drawn: its :class:`Fault` fields, each with how its value is drawn, in
#: the order they are drawn (the order fixes which random number goes where). Times fit
#: ``missions/fault_trial.yaml``: squaring up and lining up 0-3 s, entry to ~13 s, on the rail to
#: ~24 s, escape to ~40 s, X- and Yaw-correction to ~57 s; sensor faults are aimed at the phases
#: that use the sensor (``where`` and the start window).
FAULT_DRAWS: dict[str, tuple[tuple[str, Draw], ...]] = {
    "depth_dropout": (
        ("start_s", _early_or_late),
        ("duration_s", _uniform(2.0, 8.0)),
        ("burst_s", _uniform(0.3, 2.0)),
        ("period_s", _uniform(2.5, 4.0)),
    ),
    "depth_frozen": (
        ("start_s", _early_or_late),
        ("duration_s", _uniform(1.0, 5.0)),
        ("restamp", _coin),
    ),
    "proximity_flicker": (
        ("start_s", _uniform(0.0, 35.0)),
        ("duration_s", _uniform(5.0, 20.0)),
        ("probability", _uniform(0.05, 0.3)),
    ),
    "proximity_stuck": (
        ("start_s", _uniform(0.0, 35.0)),
        ("duration_s", _uniform(2.0, 10.0)),
        ("value", _coin),
    ),
    "lidar_timeout": (
        ("start_s", _uniform(13.0, 21.0)),
        ("duration_s", _uniform(0.3, 4.0)),
        ("where", _fixed("rail")),
    ),
    "lidar_garbage": (
        ("start_s", _uniform(13.0, 21.0)),
        ("duration_s", _uniform(1.0, 10.0)),
        ("probability", _uniform(0.05, 0.5)),
        ("where", _fixed("rail")),
    ),
    "lidar_out_of_range": (
        ("start_s", _uniform(13.0, 21.0)),
        ("duration_s", _uniform(0.5, 5.0)),
        ("probability", _uniform(0.2, 1.0)),
        ("where", _fixed("rail")),
    ),
    "lidar_long": (
        ("start_s", _fixed(0.0)),
        ("offset_m", _uniform(0.5, 5.0)),
        ("where", _fixed("rail")),
    ),
    "command_loss": (
        ("start_s", _uniform(0.0, 50.0)),
        ("duration_s", _uniform(0.3, 3.0)),
        ("probability", _uniform(0.5, 1.0)),
    ),
    "command_delay": (
        ("start_s", _uniform(0.0, 45.0)),
        ("duration_s", _uniform(2.0, 20.0)),
        ("delay_s", _uniform(0.05, 0.4)),
    ),
    "wheel_slip": (
        ("start_s", _uniform(0.0, 50.0)),
        ("duration_s", _uniform(1.0, 5.0)),
        ("wheel", _wheel),
        ("slip", _uniform(0.1, 0.5)),
    ),
    "rail_end_closer": (("offset_m", _uniform(0.5, 3.0)),),
    "rail_missing": (("rail", _fixed(0)),),
}


def draw_fault(kind: str, seed: int) -> Fault:
    """A fault of ``kind`` with parameters drawn from ``seed`` (deterministic) as
    :data:`FAULT_DRAWS` says."""

    draws = FAULT_DRAWS.get(kind)
    if draws is None:
        raise ValueError(f"unknown fault kind {kind!r}")
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_FAULT_STREAM,)))
    return Fault(kind, **{name: draw(rng) for name, draw in draws})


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
    executive's JSON-lines log (a path), for looking into one trial.

    The robot is the described one (no as-built camera error, no commissioning); after the run
    it is left alone :data:`SETTLE_AFTER_S` more seconds: a safe stop stays stopped.
    """

    from gh_bt.trees import load_mission

    fault = spec.fault
    faults = FaultPlan.of(fault) if fault is not None else FaultPlan()
    mission = load_mission(spec.mission).with_controller(spec.controller)
    result = trial_result(
        spec,
        FaultTrialResult,
        fault=fault.kind if fault else "",
        fault_description=fault.describe() if fault else "",
    )
    robot, summary, _ = run_in_sim(
        spec, mission, FaultModel(faults), result, log=log, settle_s=SETTLE_AFTER_S
    )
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
