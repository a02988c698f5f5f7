"""Per-trial records and their statistics (RMSE, max), pooled per condition and controller.

A *trial* is one mission run from one randomized arrival. For every rail the mission drives, a
:class:`RailSample` holds what ground truth said at the moments the thesis measures:

* ``y_entry_mm``: true lateral offset of the rail centreline from the robot origin (robot frame,
  +left) when the rail entry succeeds (the proximity sensor reports the pipe, debounced);
* ``x_error_mm``: true distance from the robot origin to the aisle edge along the robot's x axis,
  minus the mission's target, when the X-correction ends (+: the robot stopped farther out in
  the aisle than wanted, it backed up too far);
* ``yaw_before_deg`` / ``yaw_after_deg``: true rail direction in the robot frame when the
  Yaw-correction starts (the first attempt on that rail) and when it ends successfully;
* entry attempts and whether the rail was entered; the times (s, robot clock) the rail was
  entered and escaped.

A trial's *rail-change time* (:func:`rail_change_time`) is the time it spent off the rails per
rail driven: everything but running along the rails (Y-correction, rail entry, X-correction,
Yaw-correction and, between rails, the move to the next one), divided by the number of rails.
For a multi-rail mission that is the mean time from leaving one rail to being on the next one;
it is defined for a one-rail mission too.

:func:`summarise` pools the samples of many trials of one (condition, controller) into a
:class:`GroupResult`. Missing values (a correction that never finished) are left out of the RMSE
and counted in ``missing`` so that nothing is hidden.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from gh_bt.evaluation.thesis import MEASURES


def rmse(values: Iterable[float]) -> float | None:
    """Root mean square of ``values`` (same unit), None when there are none."""

    v = [float(x) for x in values]
    if not v:
        return None
    return math.sqrt(sum(x * x for x in v) / len(v))


def max_abs(values: Iterable[float]) -> float | None:
    """Largest magnitude among ``values``, None when there are none."""

    v = [abs(float(x)) for x in values]
    return max(v) if v else None


def mean(values: Iterable[float]) -> float | None:
    v = [float(x) for x in values]
    return sum(v) / len(v) if v else None


@dataclass
class RailSample:
    """Ground truth at the measured moments of one rail of one trial (mm, deg, s)."""

    rail: int
    y_start_mm: float | None = None
    y_entry_mm: float | None = None
    x_error_mm: float | None = None
    yaw_before_deg: float | None = None
    yaw_after_deg: float | None = None
    entry_attempts: int = 0
    entered: bool = False
    entry_t: float | None = None
    escape_t: float | None = None

    def value(self, measure: str) -> float | None:
        """The sample of ``measure`` (``y``, ``x``, ``yaw_before``, ``yaw_after``)."""

        return {
            "y": self.y_entry_mm,
            "x": self.x_error_mm,
            "yaw_before": self.yaw_before_deg,
            "yaw_after": self.yaw_after_deg,
        }[measure]


@dataclass
class TrialResult:
    """One trial: its identity, the start pose, the run's outcome and the per-rail samples.

    Attributes:
        condition, controller, index, seed: which trial (``seed`` is the simulator's).
        start_offset_m, start_yaw_deg: the randomized arrival (rail 0 offset +left, yaw +CCW).
        status, reason: the executive's summary status and reason.
        sim_time_s, wall_time_s: simulated and real duration of the run (s).
        rails: one sample per rail reached.
        rail_change_time_s: off-rail time per rail (:func:`rail_change_time`); None unless the
            mission completed.
        derailments, rail_end_contacts: counted from ground truth during the run.
        path: true (x, y, yaw) poses, a few per second (for plots).
        mount_yaw_error_deg: the robot's camera mount yaw error as built (deg, true minus the
            description's); None when the trial did not model one.
        camera_calibrated: the camera was calibrated on a rail before the mission.
        mount_yaw_residual_deg, mount_y_residual_mm: what the mission's robot did not know of
            its camera: true minus believed mount yaw (deg) and y (mm); the as-built error
            when not calibrated.
        site: the trial's true rail geometry (``gauge_m``, ``pipe_diameter_m``,
            ``pipe_height_m``) when it ran on a site of its own, else None.
        survey: the commissioning survey of that site (``gh-bt survey --json``'s object).
    """

    condition: str
    controller: str
    index: int
    seed: int
    start_offset_m: float
    start_yaw_deg: float
    status: str = "not run"
    reason: str = ""
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    rails: list[RailSample] = field(default_factory=list)
    rail_change_time_s: float | None = None
    derailments: int = 0
    rail_end_contacts: int = 0
    path: list[tuple[float, float, float]] = field(default_factory=list, repr=False)
    mount_yaw_error_deg: float | None = None
    camera_calibrated: bool = False
    mount_yaw_residual_deg: float | None = None
    mount_y_residual_mm: float | None = None
    site: dict[str, float] | None = None
    survey: dict[str, Any] | None = None

    @property
    def entry_attempts(self) -> int:
        return sum(r.entry_attempts for r in self.rails)

    @property
    def entries(self) -> int:
        return sum(1 for r in self.rails if r.entered)

    def to_rows(self) -> list[dict[str, Any]]:
        """One flat dict per rail (trial columns repeated), for the CSV file."""

        base = {
            "condition": self.condition,
            "controller": self.controller,
            "trial": self.index,
            "seed": self.seed,
            "start_offset_mm": round(self.start_offset_m * 1000.0, 3),
            "start_yaw_deg": round(self.start_yaw_deg, 4),
            "status": self.status,
            "reason": self.reason,
            "sim_time_s": round(self.sim_time_s, 3),
            "wall_time_s": round(self.wall_time_s, 3),
            "rail_change_time_s": _round(self.rail_change_time_s),
            "derailments": self.derailments,
            "rail_end_contacts": self.rail_end_contacts,
            "mount_yaw_error_deg": _round(self.mount_yaw_error_deg),
            "camera_calibrated": self.camera_calibrated,
            "mount_yaw_residual_deg": _round(self.mount_yaw_residual_deg),
            "mount_y_residual_mm": _round(self.mount_y_residual_mm),
        }
        if self.site is not None:
            for key, value in self.site.items():
                base[f"site_{key}"] = value
                surveyed = (self.survey or {}).get(key)
                base[f"surveyed_{key}"] = surveyed
        rails = self.rails or [RailSample(rail=-1)]
        rows = []
        for r in rails:
            d = asdict(r)
            rows.append({**base, **{k: _round(v) for k, v in d.items()}})
        return rows


def _round(v: Any) -> Any:
    return round(v, 4) if isinstance(v, float) else v


@dataclass(frozen=True)
class Stat:
    """RMSE, max magnitude, mean (the bias) and count of one measure over a group (its unit)."""

    rmse: float | None
    max: float | None
    n: int
    missing: int
    mean: float | None = None


@dataclass(frozen=True)
class GroupResult:
    """All trials of one condition and controller, pooled over trials and rails."""

    condition: str
    controller: str
    trials: int
    completed: int
    stats: dict[str, Stat]
    entry_attempts: int
    entries: int
    derailments: int
    rail_end_contacts: int
    rail_change_time_s: float | None
    rail_change_trials: int
    calibrated_trials: int = 0
    mount_yaw_error_rmse_deg: float | None = None
    mount_yaw_residual_rmse_deg: float | None = None
    mount_yaw_residual_max_deg: float | None = None
    mount_y_residual_rmse_mm: float | None = None

    @property
    def entry_success_rate(self) -> float | None:
        return self.entries / self.entry_attempts if self.entry_attempts else None

    def to_json(self) -> dict[str, Any]:
        """The group's result object (its documented keys first), with max values and counts
        added."""

        def r(v: float | None, d: int = 3) -> float | None:
            return None if v is None else round(v, d)

        s = self.stats
        out: dict[str, Any] = {
            "condition": self.condition,
            "controller": self.controller,
            "y_rmse_mm": r(s["y"].rmse),
            "x_rmse_mm": r(s["x"].rmse),
            "yaw_before_rmse_deg": r(s["yaw_before"].rmse, 4),
            "yaw_after_rmse_deg": r(s["yaw_after"].rmse, 4),
            "entry_success_rate": r(self.entry_success_rate, 4),
            "derailments": self.derailments,
            "rail_end_contacts": self.rail_end_contacts,
            "rail_change_time_s": r(self.rail_change_time_s),
            "y_max_mm": r(s["y"].max),
            "x_max_mm": r(s["x"].max),
            "yaw_before_max_deg": r(s["yaw_before"].max, 4),
            "yaw_after_max_deg": r(s["yaw_after"].max, 4),
            "y_mean_mm": r(s["y"].mean),
            "x_mean_mm": r(s["x"].mean),
            "yaw_before_mean_deg": r(s["yaw_before"].mean, 4),
            "yaw_after_mean_deg": r(s["yaw_after"].mean, 4),
            "samples": {k: v.n for k, v in s.items()},
            "missing": {k: v.missing for k, v in s.items()},
            "trials": self.trials,
            "missions_completed": self.completed,
            "entry_attempts": self.entry_attempts,
            "entries": self.entries,
            "rail_change_trials": self.rail_change_trials,
            "calibrated_trials": self.calibrated_trials,
            "mount_yaw_error_rmse_deg": r(self.mount_yaw_error_rmse_deg, 4),
            "mount_yaw_residual_rmse_deg": r(self.mount_yaw_residual_rmse_deg, 4),
            "mount_yaw_residual_max_deg": r(self.mount_yaw_residual_max_deg, 4),
            "mount_y_residual_rmse_mm": r(self.mount_y_residual_rmse_mm, 3),
        }
        return out


def summarise(trials: Sequence[TrialResult]) -> GroupResult:
    """Pool ``trials`` (all of one condition and controller) into a :class:`GroupResult`.

    Raises ValueError for an empty sequence or mixed groups.
    """

    if not trials:
        raise ValueError("no trials to summarise")
    groups = {(t.condition, t.controller) for t in trials}
    if len(groups) != 1:
        raise ValueError(f"trials of several groups given: {sorted(groups)}")
    condition, controller = groups.pop()
    samples = [r for t in trials for r in t.rails]
    stats = {}
    for m in MEASURES:
        vals = [r.value(m.key) for r in samples]
        present = [v for v in vals if v is not None]
        stats[m.key] = Stat(
            rmse(present), max_abs(present), len(present), len(vals) - len(present), mean(present)
        )
    changes = [t.rail_change_time_s for t in trials if t.rail_change_time_s is not None]

    def present(values: Iterable[float | None]) -> list[float]:
        return [v for v in values if v is not None]

    residual = present(t.mount_yaw_residual_deg for t in trials)
    return GroupResult(
        condition=condition,
        controller=controller,
        trials=len(trials),
        completed=sum(1 for t in trials if t.status == "success"),
        stats=stats,
        entry_attempts=sum(t.entry_attempts for t in trials),
        entries=sum(t.entries for t in trials),
        derailments=sum(t.derailments for t in trials),
        rail_end_contacts=sum(t.rail_end_contacts for t in trials),
        rail_change_time_s=mean(changes),
        rail_change_trials=len(changes),
        calibrated_trials=sum(1 for t in trials if t.camera_calibrated),
        mount_yaw_error_rmse_deg=rmse(present(t.mount_yaw_error_deg for t in trials)),
        mount_yaw_residual_rmse_deg=rmse(residual),
        mount_yaw_residual_max_deg=max_abs(residual),
        mount_y_residual_rmse_mm=rmse(present(t.mount_y_residual_mm for t in trials)),
    )


def rail_change_time(rails: Sequence[RailSample], t_start: float, t_end: float) -> float | None:
    """Off-rail time per rail (s): the run's duration minus the time between each rail's entry
    and escape, divided by the number of rails driven (entered and escaped). None if none was."""

    driven = [r for r in rails if r.entry_t is not None and r.escape_t is not None]
    if not driven:
        return None
    on_rails = sum(r.escape_t - r.entry_t for r in driven)  # type: ignore[operator]
    return (t_end - t_start - on_rails) / len(driven)


def group_trials(trials: Iterable[TrialResult]) -> dict[tuple[str, str], list[TrialResult]]:
    """Trials by (condition, controller), in first-seen order, each list sorted by index."""

    out: dict[tuple[str, str], list[TrialResult]] = {}
    for t in trials:
        out.setdefault((t.condition, t.controller), []).append(t)
    for v in out.values():
        v.sort(key=lambda t: t.index)
    return out
