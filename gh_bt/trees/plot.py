"""``gh-bt run --plot``: the driven path over the greenhouse map (matplotlib, Agg backend).

The map follows the team's world frame: rail pair k's centreline at ``y = k * pitch * s``
(s = +1 for a next rail on the left), pipes at +/- gauge/2, from x = 0 to the rail length, the
aisle edge at ``x = edge_x``. The path is the simulator's true pose per tick (hardware runs have
no path; the map is drawn alone).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gh_bt.errors import ConfigError, Location

GAUGE_M = 0.55


def plot_run(summary: Any, mission: Any, world: Any, path: str | Path) -> Path:
    """Write the map with the driven path to ``path`` (PNG) and return it."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
            pipes = (yc - GAUGE_M / 2, yc + GAUGE_M / 2)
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
    ax.set_title(
        f"{summary.mission}: {summary.status}, {summary.rails_done}/{summary.rails_total} rails, "
        f"{summary.sim_time_s:.0f} s"
    )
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
