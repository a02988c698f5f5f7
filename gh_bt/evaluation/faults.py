"""Fault-injection trials in the simulator (``gh-bt eval --faults all|KIND[,KIND...]``).

Trial ``i`` of every (condition, controller) group injects fault kind number ``i mod
len(kinds)``, its parameters (when it starts, how long, how strong) drawn from the trial's seed
by :func:`draw_fault`, so a trial is reproducible and independent of the number of jobs. With
``per_trial`` N > 1 (``--faults-per-trial``) it injects N different kinds together: that one
and N - 1 others drawn from the seed (:func:`trial_kinds`), their windows made to overlap
(:func:`overlapping`). The default mission is ``missions/fault_trial.yaml`` (one 8 m rail with every recovery of
the default mission: about 57 s simulated, 3-4 s of CPU per trial).

After the run ends the simulator is advanced 3 s more with the robot left alone, and the trial
counts as *stopped safely* only if the robot is then at rest, without a rail-end contact or a
derailment; a trial that ended with an exception (status ``error``) is not safe. The JSON
document gets, besides the evaluation's ``results``: ``faults_injected`` (trials whose fault
actually acted), ``missions_completed``, ``safe_stops``, ``rail_end_contacts``, ``derailments``,
``unsafe_commands`` (commands sent on stale data, counted by the executive from the data
stamps), ``interventions`` (the governor's, summed), ``errors`` and ``by_fault`` (the same per
kind, a trial counted under each kind it injected, with ``survived`` = completed + stopped
safely, which must equal ``trials``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gh_bt.evaluation.metrics import TrialResult
from gh_bt.evaluation.runner import TrialModel, run_in_sim, trial_result
from gh_bt.evaluation.trials import TrialSpec, plan
from gh_bt.sim.faults import GEOMETRY_KINDS, WHEELS, Fault, FaultPlan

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


def _signed(low: float, high: float) -> Draw:
    """A magnitude within low..high with a random sign."""

    def draw(rng: np.random.Generator) -> float:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return sign * float(rng.uniform(low, high))

    return draw


def _on_the_floor(rng: np.random.Generator) -> float:
    """A start while the robot is on the floor: lining up and climbing on (0-12 s) or after
    coming off the rail (40-52 s)."""

    return float(rng.uniform(0.0, 12.0) if rng.random() < 0.5 else rng.uniform(40.0, 52.0))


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
    "camera_swap": (
        ("start_s", _early_or_late),
        ("focal_change", _signed(0.01, 0.06)),
        ("ppx_shift_px", _uniform(-8.0, 8.0)),
    ),
    "proximity_phantom": (
        ("start_s", _on_the_floor),
        ("duration_s", _fixed(1.0)),
    ),
    "clock_jump": (
        ("start_s", _uniform(0.0, 50.0)),
        ("duration_s", _uniform(0.5, 5.0)),
        ("offset_s", _signed(0.5, 3600.0)),
    ),
    "can_bus_off": (("start_s", _uniform(0.0, 50.0)),),
}


def draw_fault(kind: str, seed: int, slot: int = 0) -> Fault:
    """A fault of ``kind`` with parameters drawn from ``seed`` (deterministic) as
    :data:`FAULT_DRAWS` says; ``slot``: which fault of the trial it is (each its own numbers)."""

    draws = FAULT_DRAWS.get(kind)
    if draws is None:
        raise ValueError(f"unknown fault kind {kind!r}")
    key = (_FAULT_STREAM,) if slot == 0 else (_FAULT_STREAM, int(slot))
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=key))
    return Fault(kind, **{name: draw(rng) for name, draw in draws})


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(
        np.random.SeedSequence(int(seed), spawn_key=(_FAULT_STREAM, 0, stream))
    )


def _window(f: Fault) -> tuple[float, float]:
    """When ``f`` acts (s): the geometry faults from the start to the end."""

    if f.kind in GEOMETRY_KINDS:
        return 0.0, math.inf
    return f.start_s, f.start_s + f.duration_s


def overlapping(faults: Sequence[Fault], seed: int) -> tuple[Fault, ...]:
    """``faults`` with their windows made to overlap the first timed one's: a fault whose
    window misses it starts again at a time drawn from ``seed`` so that both are active
    together (a window that already overlaps keeps its start, aimed at the phase that uses
    the sensor)."""

    timed = [f for f in faults if f.kind not in GEOMETRY_KINDS]
    if len(timed) < 2:
        return tuple(faults)
    rng = _rng(seed, 1)
    a0, a1 = _window(timed[0])
    out = []
    for f in faults:
        s, e = _window(f)
        if f is timed[0] or (s < a1 and e > a0):
            out.append(f)
            continue
        low = max(0.0, a0 - f.duration_s) if math.isfinite(f.duration_s) else 0.0
        high = a1 if math.isfinite(a1) else a0 + 1.0
        start = float(rng.uniform(low, high))
        if math.isfinite(f.duration_s) and start + f.duration_s <= a0:
            start = a0  # (rounding) a window that ends where the first begins
        out.append(dataclasses.replace(f, start_s=max(0.0, start)))
    return tuple(out)


def trial_kinds(kinds: Sequence[str], index: int, seed: int, per_trial: int) -> list[str]:
    """The ``per_trial`` different kinds of trial ``index``: kind ``index mod len(kinds)``
    (as with one fault a trial), then others drawn from ``seed`` without repetition."""

    if not 1 <= per_trial <= len(kinds):
        raise ValueError(f"faults per trial must be within 1..{len(kinds)}, got {per_trial}")
    first = kinds[index % len(kinds)]
    others = [k for k in kinds if k != first]
    order = _rng(seed, 0).permutation(len(others))
    return [first, *(others[int(j)] for j in order[: per_trial - 1])]


@dataclass(frozen=True)
class FaultTrialSpec(TrialSpec):
    """A trial with its faults (picklable): ``faults``, the :class:`Fault` s it injects
    (``fault``: the first)."""

    fault: Fault | None = None
    faults: tuple[Fault, ...] = ()

    def plan(self) -> FaultPlan:
        """The trial's faults as a plan."""

        if self.faults:
            return FaultPlan(self.faults)
        return FaultPlan.of(self.fault) if self.fault is not None else FaultPlan()


@dataclass
class FaultTrialResult(TrialResult):
    """A trial's result with what the fault did and how the run ended."""

    fault: str = ""
    fault_description: str = ""
    #: the kinds injected (one per fault) and, per kind, how many samples it changed
    kinds: list[str] = field(default_factory=list)
    acted: dict[str, int] = field(default_factory=dict)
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
    per_trial: int = 1,
) -> list[FaultTrialSpec]:
    """The evaluation's trial plan with fault ``kinds[i % len(kinds)]`` in trial ``i`` and, with
    ``per_trial`` > 1, that many different kinds in every trial (:func:`trial_kinds`), their
    windows overlapping (:func:`overlapping`)."""

    if not 1 <= per_trial <= len(kinds):
        raise ValueError(
            f"--faults-per-trial must be within 1..{len(kinds)} (the kinds given), got {per_trial}"
        )
    out = []
    for s in plan(mission, trials, conditions, controllers, seed):
        chosen = trial_kinds(kinds, s.index, s.seed, per_trial)
        faults = overlapping([draw_fault(k, s.seed, slot) for slot, k in enumerate(chosen)], s.seed)
        out.append(FaultTrialSpec(**dataclasses.asdict(s), fault=faults[0], faults=tuple(faults)))
    return out


def run_fault_trial(spec: FaultTrialSpec, log: Any = None) -> FaultTrialResult:
    """Run one fault trial (module level: it travels to the worker processes); ``log``: the
    executive's JSON-lines log (a path), for looking into one trial.

    The robot is the described one (no as-built camera error, no commissioning); after the run
    it is left alone :data:`SETTLE_AFTER_S` more seconds: a safe stop stays stopped.
    """

    from gh_bt.trees import load_mission

    faults = spec.plan()
    mission = load_mission(spec.mission).with_controller(spec.controller)
    result = trial_result(
        spec,
        FaultTrialResult,
        fault="+".join(faults.kinds()),
        fault_description="; ".join(faults.describe()),
        kinds=faults.kinds(),
    )
    robot, summary, _ = run_in_sim(
        spec, mission, FaultModel(faults), result, log=log, settle_s=SETTLE_AFTER_S
    )
    truth = robot.truth.summary()
    result.derailments = int(truth.get("derailments", 0))
    result.rail_end_contacts = int(truth.get("rail_end_contacts", 0))
    injected = dict(robot.faults.injected) if robot.faults is not None else {}
    result.acted = {k: int(injected.get(k, 0)) for k in result.kinds}
    result.fault_samples = sum(injected.values())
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


def _kinds_of(t: FaultTrialResult) -> list[str]:
    return t.kinds or ([t.fault] if t.fault else [])


def _counts(trials: Sequence[FaultTrialResult], kind: str | None = None) -> dict[str, Any]:
    """The safety counts of ``trials``; ``kind``: "fault acted" counts that kind's action."""

    def acted(t: FaultTrialResult) -> bool:
        if kind is None:
            return t.fault_samples > 0
        return t.acted.get(kind, t.fault_samples if t.fault == kind else 0) > 0

    completed = sum(
        1
        for t in trials
        if t.status == "success" and t.derailments == 0 and t.rail_end_contacts == 0
    )
    safe = sum(1 for t in trials if t.safe_stop)
    return {
        "trials": len(trials),
        "faults_injected": sum(1 for t in trials if acted(t)),
        "all_faults_acted": sum(
            1 for t in trials if t.fault_samples > 0 and all(v > 0 for v in t.acted.values())
        ),
        "fault_samples": sum(t.fault_samples for t in trials),
        "interventions": sum(sum(t.interventions.values()) for t in trials),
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
    by_fault = {k: _counts([t for t in trials if k in _kinds_of(t)], k) for k in kinds}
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
        "faults_per_trial": max((len(_kinds_of(t)) for t in trials), default=0),
        "all_faults_acted": total["all_faults_acted"],
        "interventions": total["interventions"],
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
        f"{'contacts':>9}{'derail':>7}{'unsafe':>7}{'interv.':>9}"
    )
    lines = [head, "-" * len(head)]
    for kind, c in rep["by_fault"].items():
        lines.append(
            f"{kind:<20}{c['trials']:>7}{c['faults_injected']:>7}{c['missions_completed']:>6}"
            f"{c['safe_stops']:>10}{c['survived']:>9}{c['rail_end_contacts']:>9}"
            f"{c['derailments']:>7}{c['unsafe_commands']:>7}{c['interventions']:>9}"
        )
    per = rep.get("faults_per_trial", 1)
    lines.append(
        f"all: {rep['fault_trials']} trials ({per} fault kinds each), "
        f"{rep['faults_injected']} with a fault acting ({rep['all_faults_acted']} all), "
        f"{rep['missions_completed']} completed, {rep['safe_stops']} stopped safely, "
        f"{rep['rail_end_contacts']} rail-end contacts, {rep['derailments']} derailments, "
        f"{rep['unsafe_commands']} unsafe commands, {rep['errors']} errors"
    )
    return "\n".join(lines)
