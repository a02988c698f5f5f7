"""The figures of an evaluation on random sites (``gh-bt eval --sites random``): per site range
and pooled.

Each trial ran in a greenhouse of its own rail geometry (:func:`gh_bt.evaluation.trials.random_site`)
after a commissioning survey. :func:`site_ranges` groups the trials of each controller by
thirds of each accepted range (gauge 0.40-0.70 m, pipe diameter 30-80 mm, pipe-centre height up
to 0.30 m) and pools them all; every row gives the run counts, the corrections' RMSE from ground
truth, the safety counts and the survey's worst error. :func:`format_site_ranges` prints them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gh_bt.evaluation.metrics import TrialResult, rmse
from gh_bt.geometry import DIAMETER_RANGE_M, GAUGE_RANGE_M, HEIGHT_MAX_M

__all__ = ["SITE_BINS", "format_site_ranges", "site_ranges"]

#: per quantity, the three ranges the report splits the trials by (m)
SITE_BINS: dict[str, tuple[tuple[float, float], ...]] = {
    "gauge_m": ((GAUGE_RANGE_M[0], 0.50), (0.50, 0.60), (0.60, GAUGE_RANGE_M[1])),
    "pipe_diameter_m": (
        (DIAMETER_RANGE_M[0], 0.0467),
        (0.0467, 0.0633),
        (0.0633, DIAMETER_RANGE_M[1]),
    ),
    "pipe_height_m": ((0.0, 0.10), (0.10, 0.20), (0.20, HEIGHT_MAX_M)),
}
_QUANTITIES = tuple(SITE_BINS)


def _row(label: str, controller: str, trials: Sequence[TrialResult]) -> dict[str, Any]:
    rails = [r for t in trials for r in t.rails]

    def measure(key: str) -> float | None:
        v = rmse(x for x in (r.value(key) for r in rails) if x is not None)
        return None if v is None else round(v, 4)

    errors = [
        abs(t.survey[q] - t.site[q]) * 1e3
        for t in trials
        for q in _QUANTITIES
        if t.site is not None and t.survey is not None and t.survey.get(q) is not None
    ]
    return {
        "sites": label,
        "controller": controller,
        "trials": len(trials),
        "missions_completed": sum(1 for t in trials if t.status == "success"),
        "surveys_refused": sum(1 for t in trials if t.survey and not t.survey.get("ok")),
        "entry_attempts": sum(t.entry_attempts for t in trials),
        "entries": sum(t.entries for t in trials),
        "y_rmse_mm": measure("y"),
        "x_rmse_mm": measure("x"),
        "yaw_after_rmse_deg": measure("yaw_after"),
        "derailments": sum(t.derailments for t in trials),
        "rail_end_contacts": sum(t.rail_end_contacts for t in trials),
        "survey_max_error_mm": round(max(errors), 2) if errors else None,
    }


def _label(quantity: str, lo: float, hi: float) -> str:
    if quantity == "pipe_diameter_m":
        return f"pipes {1e3 * lo:.0f}-{1e3 * hi:.0f} mm"
    name = "gauge" if quantity == "gauge_m" else "centres"
    return f"{name} {lo:.2f}-{hi:.2f} m"


def site_ranges(trials: Sequence[TrialResult]) -> list[dict[str, Any]]:
    """Per controller: one row per third of each quantity's range, then the pooled row
    (``sites`` "all sites"). Only trials that ran on a site of their own count."""

    sited = [t for t in trials if t.site is not None]
    out: list[dict[str, Any]] = []
    for controller in dict.fromkeys(t.controller for t in sited):
        mine = [t for t in sited if t.controller == controller]
        for q, bins in SITE_BINS.items():
            for i, (lo, hi) in enumerate(bins):
                last = i == len(bins) - 1
                part = [t for t in mine if lo <= t.site[q] < hi or (last and t.site[q] == hi)]
                if part:
                    out.append(_row(_label(q, lo, hi), controller, part))
        out.append(_row("all sites", controller, mine))
    return out


def _f(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def format_site_ranges(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a plain-text table."""

    lines = [
        "Random sites: per site range and pooled (Y, X: mm; yaw after: deg; RMSE from truth)",
        f"  {'sites':<20} {'controller':<9} {'trials':>6} {'done':>5} {'entries':>9} "
        f"{'Y':>6} {'X':>6} {'yaw':>6} {'derail':>6} {'end hit':>7} {'survey max':>10}",
    ]
    for r in rows:
        entries = f"{r['entries']}/{r['entry_attempts']}"
        lines.append(
            f"  {r['sites']:<20} {r['controller']:<9} {r['trials']:>6} "
            f"{r['missions_completed']:>5} {entries:>9} "
            f"{_f(r['y_rmse_mm'], '6.2f')} {_f(r['x_rmse_mm'], '6.2f')} "
            f"{_f(r['yaw_after_rmse_deg'], '6.3f')} {r['derailments']:>6} "
            f"{r['rail_end_contacts']:>7} {_f(r['survey_max_error_mm'], '8.1f')} mm"
        )
    return "\n".join(lines)
