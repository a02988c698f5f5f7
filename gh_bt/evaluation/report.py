"""The evaluation's output: the thesis's tables beside this project's, target checks, JSON, CSV.

``format_tables(groups)`` prints, per measure, the thesis's figure (per test run, and pooled per
condition) and this project's RMSE and max per condition and controller, then rail entries,
derailments, rail-end contacts and rail-change times. ``checks(groups)`` compares PID + Kalman
with the evaluation's targets (docs/evaluation.md) and bang-bang with the thesis
(calibration). ``to_json`` builds the one JSON object of ``gh-bt eval --json``.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gh_bt.evaluation.metrics import GroupResult, TrialResult
from gh_bt.evaluation.thesis import (
    CALIBRATION_FACTOR,
    MEASURES,
    RAIL_CHANGE_TIME_RATIO_TARGET,
    thesis_band,
    thesis_pooled,
    thesis_runs,
    within_factor,
)


def _f(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def format_tables(groups: Sequence[GroupResult]) -> str:
    """The thesis's three tables (and Y) with this project's numbers, as plain text."""

    conditions = list(dict.fromkeys(g.condition for g in groups))
    lines: list[str] = []
    for m in MEASURES:
        digits = 2 if m.unit == "deg" else 1
        lines.append(f"{m.title}, {m.unit}")
        lines.append(
            f"  {'condition':<9}  {'source':<16}  {'RMSE':>7}  {'max':>7}  {'mean':>7}  {'n':>4}"
        )
        for cond in conditions:
            runs = thesis_runs(m.key, cond)
            if runs:
                per = " / ".join(f"{r:.2f}" for r in runs)
                lines.append(
                    f"  {cond:<9}  {'thesis (pooled)':<16}  {_f(thesis_pooled(m.key, cond)):>7}"
                    f"  {'-':>7}  {'-':>7}  {'-':>4}   runs: {per}"
                )
            else:
                lines.append(f"  {cond:<9}  {'thesis':<16}  {'n/a':>7}  (not legible in our copy)")
            for g in groups:
                if g.condition != cond:
                    continue
                s = g.stats[m.key]
                miss = f"   ({s.missing} missing)" if s.missing else ""
                lines.append(
                    f"  {cond:<9}  {g.controller:<16}  {_f(s.rmse, digits):>7}"
                    f"  {_f(s.max, digits):>7}  {_f(s.mean, digits):>7}  {s.n:>4}{miss}"
                )
        if m.target is not None:
            lines.append(f"  target for pid: RMSE <= {m.target:g} {m.unit}")
        lines.append("")
    lines.append("Runs, rail entries, safety and rail-change time")
    lines.append(
        f"  {'condition':<9}  {'controller':<10}  {'trials':>6}  {'done':>5}  {'entries':>9}"
        f"  {'rate':>6}  {'derail':>6}  {'end hit':>7}  {'change_s':>8}"
    )
    for g in groups:
        rate = g.entry_success_rate
        lines.append(
            f"  {g.condition:<9}  {g.controller:<10}  {g.trials:>6}  {g.completed:>5}"
            f"  {f'{g.entries}/{g.entry_attempts}':>9}  {_f(None if rate is None else 100 * rate, 1):>5}%"
            f"  {g.derailments:>6}  {g.rail_end_contacts:>7}  {_f(g.rail_change_time_s, 1):>8}"
        )
    lines.append("")
    lines.append(
        "Camera mount yaw error (true minus believed): as built, and what the mission's robot "
        "did not know"
    )
    lines.append(
        f"  {'condition':<9}  {'controller':<10}  {'calibrated':>10}  {'as built deg':>12}"
        f"  {'residual deg':>12}  {'max deg':>7}  {'y resid mm':>10}"
    )
    for g in groups:
        lines.append(
            f"  {g.condition:<9}  {g.controller:<10}  {f'{g.calibrated_trials}/{g.trials}':>10}"
            f"  {_f(g.mount_yaw_error_rmse_deg):>12}  {_f(g.mount_yaw_residual_rmse_deg):>12}"
            f"  {_f(g.mount_yaw_residual_max_deg):>7}  {_f(g.mount_y_residual_rmse_mm, 1):>10}"
        )
    lines.append("  (RMSE over trials; residual = the as-built error when not calibrated)")
    return "\n".join(lines)


def checks(groups: Sequence[GroupResult]) -> list[dict[str, Any]]:
    """The evaluation's pass/fail checks that the groups allow.

    Per condition with a ``pid`` group: every measure's target, 100 % entries, no derailment,
    no rail-end contact and (with a ``bangbang`` group) rail-change time <= 0.8 x bang-bang's.
    Per condition with a ``bangbang`` group: X and yaw-after RMSE within a factor of two of the
    thesis's band (calibration). Each check: ``{"check", "condition", "value", "limit", "ok"}``;
    ``ok`` is None when the value could not be measured.
    """

    out: list[dict[str, Any]] = []
    by = {(g.condition, g.controller): g for g in groups}
    conditions = list(dict.fromkeys(g.condition for g in groups))

    def add(name: str, cond: str, value: float | None, limit: Any, ok: bool | None) -> None:
        out.append({"check": name, "condition": cond, "value": value, "limit": limit, "ok": ok})

    for cond in conditions:
        pid, bb = by.get((cond, "pid")), by.get((cond, "bangbang"))
        if pid is not None:
            for m in MEASURES:
                if m.target is None:
                    continue
                v = pid.stats[m.key].rmse
                add(
                    f"pid {m.key} RMSE ({m.unit})",
                    cond,
                    _r(v),
                    f"<= {m.target:g}",
                    None if v is None else v <= m.target,
                )
            rate = pid.entry_success_rate
            add(
                "pid entry success rate",
                cond,
                _r(rate),
                "== 1",
                None if rate is None else rate == 1.0,
            )
            add("pid derailments", cond, pid.derailments, "== 0", pid.derailments == 0)
            add(
                "pid rail-end contacts",
                cond,
                pid.rail_end_contacts,
                "== 0",
                pid.rail_end_contacts == 0,
            )
            if bb is not None:
                a, b = pid.rail_change_time_s, bb.rail_change_time_s
                ratio = a / b if a is not None and b else None
                add(
                    "pid/bangbang rail-change time",
                    cond,
                    _r(ratio),
                    f"<= {RAIL_CHANGE_TIME_RATIO_TARGET:g}",
                    None if ratio is None else ratio <= RAIL_CHANGE_TIME_RATIO_TARGET,
                )
        if bb is not None:
            for key in ("x", "yaw_after"):
                band = thesis_band(key)
                v = bb.stats[key].rmse
                assert band is not None
                lo, hi = band[0] / CALIBRATION_FACTOR, band[1] * CALIBRATION_FACTOR
                add(
                    f"bangbang {key} RMSE vs thesis x/{CALIBRATION_FACTOR:g}..x{CALIBRATION_FACTOR:g}",
                    cond,
                    _r(v),
                    f"{lo:.3g}..{hi:.3g}",
                    None if v is None else within_factor(v, band, CALIBRATION_FACTOR),
                )
    return out


def _r(v: float | None) -> float | None:
    return None if v is None else round(v, 4)


def format_checks(items: Sequence[dict[str, Any]]) -> str:
    lines = ["Checks"]
    for c in items:
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[c["ok"]]
        lines.append(
            f"  {mark}  {c['condition']:<6} {c['check']:<44} {c['value']!s:>10}  ({c['limit']})"
        )
    return "\n".join(lines)


def to_json(trials_per_group: int, groups: Sequence[GroupResult], **extra: Any) -> dict[str, Any]:
    """The ``gh-bt eval --json`` object: ``trials``, ``results`` (one per group), ``checks`` and
    any ``extra`` top-level keys (the run's settings; fault injection adds its counts here)."""

    return {
        "trials": trials_per_group,
        "results": [g.to_json() for g in groups],
        "checks": checks(groups),
        **extra,
    }


def write_csv(path: str | Path, trials: Sequence[TrialResult]) -> None:
    """One row per rail of every trial (trial columns repeated)."""

    rows = [row for t in trials for row in t.to_rows()]
    if not rows:
        return
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
