"""PNG figures of an evaluation (matplotlib, Agg backend; nothing is shown on screen).

* ``bar_chart(measure, groups, path)``: like the thesis's Fig. 3-6: for each condition, the
  thesis's RMSE (pooled over its runs, with each run as a dot) beside this project's RMSE per
  controller; the max is drawn as a tick above each bar.
* ``path_plot(trials, world, path)``: the true driven paths (top view) over the rails.
* ``plot_run(summary, mission, world, path)``: ``gh-bt run --plot``: one run's driven path over
  the greenhouse map. The map follows the team's world frame: rail pair k's centreline at
  ``y = k * pitch * s`` (s = +1 for a next rail on the left), pipes at +/- gauge/2, from x = 0 to
  the rail length, the aisle edge at ``x = edge_x``. The path is the simulator's true pose per
  tick (hardware runs have no path; the map is drawn alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from gh_bt.errors import ConfigError, Location  # noqa: E402
from gh_bt.evaluation.metrics import GroupResult, TrialResult  # noqa: E402
from gh_bt.evaluation.thesis import MEASURE_BY_KEY, thesis_pooled, thesis_runs  # noqa: E402
from gh_bt.geometry import THESIS_RAIL_GEOMETRY  # noqa: E402

__all__ = ["bar_chart", "path_plot", "plot_run"]

#: the rail gauge the map of a run without a simulated world is drawn with (m)
_COLOURS = {"thesis": "#7f7f7f", "pid": "#1f77b4", "bangbang": "#d62728"}


def bar_chart(measure: str, groups: Sequence[GroupResult], path: str | Path) -> Path:
    """Grouped bars of one measure's RMSE: thesis vs each controller, per condition."""

    m = MEASURE_BY_KEY[measure]
    conditions = list(dict.fromkeys(g.condition for g in groups))
    controllers = list(dict.fromkeys(g.controller for g in groups))
    series = ["thesis", *controllers]
    width = 0.8 / len(series)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    for j, name in enumerate(series):
        xs, hs, maxes = [], [], []
        for i, cond in enumerate(conditions):
            x = i + (j - (len(series) - 1) / 2) * width
            if name == "thesis":
                v = thesis_pooled(measure, cond)
                for run in thesis_runs(measure, cond):
                    ax.plot([x], [run], "k.", ms=5)
                mx = None
            else:
                g = next((g for g in groups if g.condition == cond and g.controller == name), None)
                v = g.stats[measure].rmse if g else None
                mx = g.stats[measure].max if g else None
            if v is None:
                continue
            xs.append(x)
            hs.append(v)
            maxes.append(mx)
        bars = ax.bar(xs, hs, width * 0.95, label=name, color=_COLOURS.get(name))
        for b, mx in zip(bars, maxes, strict=True):
            ax.annotate(
                f"{b.get_height():.2f}",
                (b.get_x() + b.get_width() / 2, b.get_height()),
                ha="center",
                va="bottom",
                fontsize=7,
            )
            if mx is not None:
                cx = b.get_x() + b.get_width() / 2
                ax.plot([cx - width * 0.3, cx + width * 0.3], [mx, mx], color="k", lw=1)
    if m.target is not None:
        ax.axhline(m.target, color=_COLOURS["pid"], ls="--", lw=1, label=f"target {m.target:g}")
    ax.set_xticks(range(len(conditions)), conditions)
    ax.set_ylabel(f"RMSE ({m.unit}); tick = max")
    ax.set_title(m.title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out


def path_plot(trials: Sequence[TrialResult], world: object, path: str | Path) -> Path:
    """True driven paths of ``trials`` (top view, world frame) over the rail pipes: the whole
    greenhouse on top, the aisle (where the corrections happen) below at a larger scale."""

    fig, (top, low) = plt.subplots(2, 1, figsize=(8.0, 7.2), dpi=100, height_ratios=(1, 1.4))
    rails = int(getattr(world, "rails", 1))
    length = float(getattr(world, "rail_length_m", 10.0))
    edge = float(getattr(world, "edge_x_m", 0.0))
    for ax in (top, low):
        for k in range(rails):
            for yp in world.pipe_centres_y(k):  # type: ignore[attr-defined]
                ax.plot([0.0, length], [yp, yp], color="0.6", lw=1.5)
        ax.axvline(edge, color="g", ls=":", lw=1, label="aisle edge")
    seen: set[str] = set()
    for t in trials:
        if not t.path:
            continue
        xs = [p[0] for p in t.path]
        ys = [p[1] for p in t.path]
        key = f"{t.condition}/{t.controller}"
        style = {
            "lw": 0.6,
            "alpha": 0.6,
            "color": _COLOURS.get(t.controller),
            "ls": "-" if t.condition == "night" else "--",
        }
        top.plot(xs, ys, label=None if key in seen else key, **style)
        low.plot(xs, ys, **style)
        seen.add(key)
    low.set_xlim(edge - 2.2, edge + 0.6)
    top.set_title("driven paths (ground truth, robot origin)", fontsize=10)
    low.set_title("the aisle: corrections, entries and exits", fontsize=10)
    for ax in (top, low):
        ax.set_xlabel("x along the rails (m)")
        ax.set_ylabel("y (m, +left)")
    top.legend(fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out


def _annotate_errors(ax: Any, summary: Any, ys: list[float], target_x: float) -> None:
    """Each rail's entry error (true lateral offset at the entry) and stop error (true x minus
    the X-correction's target where it stopped in the aisle), in mm."""

    for r in summary.rails:
        off = r.truth_entry_offset_m if r.truth_entry_offset_m is not None else r.entry_offset_m
        if off is not None and r.index < len(ys):
            ax.annotate(
                f"entry {1000 * off:+.1f} mm", (0.0, ys[r.index]), xytext=(4, 6),
                textcoords="offset points", fontsize=7, color="tab:blue",
            )  # fmt: skip
    for rail, x, y in getattr(summary, "stops", ()):
        ax.plot([x], [y], "x", color="tab:purple", ms=5)
        ax.annotate(
            f"stop {1000 * (x - target_x):+.0f} mm (rail {rail + 1})", (x, y), xytext=(-4, -10),
            textcoords="offset points", fontsize=7, color="tab:purple", ha="right",
        )  # fmt: skip


def _aisle_zoom(ax: Any, summary: Any, ys: list[float], edge_x: float, target_x: float) -> None:
    """An inset of the aisle: the stops before the rails and the entries, 1:1."""

    zoom = ax.inset_axes([0.36, 0.08, 0.26, 0.84])
    zoom.plot([p[0] for p in summary.path], [p[1] for p in summary.path], color="tab:red", lw=0.8)
    zoom.axvline(edge_x, color="tab:green", lw=0.8, ls="--")
    zoom.axvline(target_x, color="tab:purple", lw=0.6, ls=":")
    for _rail, x, y in getattr(summary, "stops", ()):
        zoom.plot([x], [y], "x", color="tab:purple", ms=4)
    zoom.set_xlim(target_x - 0.6, edge_x + 1.2)
    zoom.set_ylim(min(ys) - 0.4, max(ys) + 0.4)
    zoom.set_title("aisle (zoom)", fontsize=7)
    zoom.tick_params(labelsize=6)
    ax.indicate_inset_zoom(zoom, edgecolor="0.5")


def plot_run(summary: Any, mission: Any, world: Any, path: str | Path) -> Path:
    """Write the map with the driven path to ``path`` (PNG) and return it: the title names the
    controller and the condition, each rail's entry and stop errors are written beside it, and
    an inset zooms on the aisle."""

    lay = mission.layout
    rails = getattr(world, "rails", lay.rails)
    length = getattr(world, "rail_length_m", lay.rail_length_m)
    edge_x = getattr(world, "edge_x_m", 0.0)
    side = 1 if lay.next_rail == "left" else -1
    fig, ax = plt.subplots(figsize=(10, 2.0 + 0.9 * rails))
    for k in range(rails):
        if world is not None and hasattr(world, "pipe_centres_y"):
            pipes = world.pipe_centres_y(k)
        else:
            yc = k * lay.rail_pitch_m * side
            gauge = THESIS_RAIL_GEOMETRY.gauge_m  # no world: the thesis's rail
            pipes = (yc - gauge / 2, yc + gauge / 2)
        for yp in pipes:
            ax.plot([0.0, length], [yp, yp], color="0.45", lw=2.0, solid_capstyle="butt")
        ax.text(length + 0.3, sum(pipes) / 2, f"rail {k + 1}", va="center", fontsize=8)
    ys = [k * lay.rail_pitch_m * side for k in range(rails)]
    ax.axvline(edge_x, color="tab:green", lw=1.0, ls="--", label="aisle edge")
    if summary.path:
        xs = [p[0] for p in summary.path]
        yy = [p[1] for p in summary.path]
        ax.plot(xs, yy, color="tab:red", lw=1.0, label="driven path (truth)")
        ax.plot(xs[:1], yy[:1], "o", color="tab:red", ms=4)
    ax.set_xlim(min(edge_x - 3.0, *(p[0] - 0.5 for p in summary.path[:1])), length + 2.0)
    ax.set_ylim(min(ys) - 1.2, max(ys) + 1.2)
    ax.set_xlabel("x along the rails (m)")
    ax.set_ylabel("y (m, left)")
    ax.set_aspect("auto")
    info = getattr(summary, "run_info", {}) or {}
    ax.set_title(
        f"{summary.mission}: {summary.status}, {summary.rails_done}/{summary.rails_total} rails, "
        f"{summary.sim_time_s:.0f} s; controller {summary.controller}, "
        f"{info.get('condition') or 'real robot'}"
        + (f", seed {info['seed']}" if info.get("seed") is not None else "")
    )
    target_x = edge_x - mission.params.edge_distance_m
    _annotate_errors(ax, summary, ys, target_x)
    if summary.path:
        _aisle_zoom(ax, summary, ys, edge_x, target_x)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    out = Path(path)
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise ConfigError(f"cannot write the plot: {exc.strerror}", Location(str(out))) from None
    finally:
        plt.close(fig)
    return out
