"""``gh-bt tune``: tune the PID gains of the corrections and compare them with bang-bang.

    gh-bt tune [--axis y|yaw|x|all] [--robot ROBOT.yaml] [--json] [--out DIR]

Per axis it prints the plant (continuous num/den from the velocity command to the measured
position in the error's units, and the pure delay), the gains of C(s) = kp + ki/s +
kd s/(tf s + 1), the loop's margins, and the step metrics of PID and of the thesis's bang-bang law
on the same plant. ``--json`` prints one JSON object per axis and line. ``--out DIR`` writes
``DIR/gains.yaml`` (the file missions load, :mod:`gh_bt.control.gains`) and one step-response
plot per axis, ``DIR/control_step_<axis>.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gh_bt.errors import InputError

if TYPE_CHECKING:
    from gh_bt.control.gains import GainSet
    from gh_bt.control.tuning import AxisResult

__all__ = ["gain_set", "register", "result_json", "result_text"]


def _finite(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return float(f"{value:.6g}")


def result_json(r: AxisResult) -> dict[str, object]:
    """The JSON object of one axis (the shape documented in docs/control.md)."""

    p, g, m = r.plant, r.gains, r.margins
    return {
        "axis": p.axis,
        "plant": {
            "num": [_finite(v) for v in p.num],
            "den": [_finite(v) for v in p.den],
            "delay_s": _finite(p.delay_s),
        },
        "gains": {"kp": g.kp, "ki": g.ki, "kd": g.kd, "tf": g.tf},
        "margins": {
            "gm": _finite(m.gm),
            "pm_deg": _finite(m.pm_deg),
            "wc_rad_s": _finite(m.wc_rad_s),
        },
        "pid": {
            "rise_s": _finite(r.pid.rise_s),
            "settling_s": _finite(r.pid.settling_s),
            "overshoot_pct": _finite(r.pid.overshoot_pct),
        },
        "bangbang": {
            "settling_s": _finite(r.bangbang.settling_s),
            "overshoot_pct": _finite(r.bangbang.overshoot_pct),
            "limit_cycle_amplitude": _finite(r.bangbang.limit_cycle_amplitude),
        },
    }


def _fmt(value: float | None, unit: str = "s") -> str:
    return "never" if value is None else f"{value:.3g} {unit}".rstrip()


def result_text(r: AxisResult) -> str:
    p, g, m = r.plant, r.gains, r.margins
    u = p.error_unit
    lines = [
        f"axis {p.axis}: error in {u}, command in {p.output_unit}",
        f"  plant     {p.gain:.6g} / ({p.lag_s:g} s^2 + s) * exp(-{p.delay_s:.4g} s)"
        f"   step {p.step:.4g} {u}, speed limit {p.speed_limit:.4g} {p.output_unit}",
        f"  gains     kp={g.kp:.4g} ki={g.ki:.4g} kd={g.kd:.4g} tf={g.tf:.4g} s",
        f"  margins   gm={m.gm:.3g} (factor)  pm={m.pm_deg:.1f} deg  wc={m.wc_rad_s:.3g} rad/s",
        f"  PID       rise {_fmt(r.pid.rise_s)}, settling {_fmt(r.pid.settling_s)}, "
        f"overshoot {r.pid.overshoot_pct:.2f} %   (linear, C P / (1 + C P))",
        f"  PID sim   rise {_fmt(r.pid_sim.rise_s)}, settling {_fmt(r.pid_sim.settling_s)}, "
        f"overshoot {r.pid_sim.overshoot_pct:.2f} %, peak command {r.peak_command:.3g} "
        f"{p.output_unit}   (discrete, saturated)",
        f"  slip      {p.disturbance:.3g} {p.output_unit} at the input: back in the 2 % band after "
        + (
            _fmt(r.disturbance_settling_s)
            if r.disturbance_settling_s is not None
            else f"more than {r.horizon_s:.3g} s (integral limited by the overshoot bound)"
        ),
        f"  bang-bang settling {_fmt(r.bangbang.settling_s)}, overshoot "
        f"{r.bangbang.overshoot_pct:.2f} %, limit cycle +/-{r.bangbang.limit_cycle_amplitude:.3g} {u}"
        f"   ({r.bangbang_spec.description})",
    ]
    return "\n".join(lines)


def gain_set(robot: str, results: list[AxisResult]) -> GainSet:
    from gh_bt.control.gains import AxisGains, GainSet, PlantRecord

    axes = {}
    for r in results:
        p = r.plant
        axes[p.axis] = AxisGains(
            p.axis,
            r.gains,
            p.error_unit,
            p.output_unit,
            p.speed_limit,
            p.accel_limit,
            PlantRecord(tuple(p.num), tuple(p.den), p.delay_s),
        )
    return GainSet(robot, axes)


def plot_axis(r: AxisResult, path: Path) -> None:
    """PID vs bang-bang step response (discrete-time simulation) as a PNG."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = r.plant
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    horizon = min(float(r.pid_run.t[-1]), 3.0 * (r.bangbang.settling_s or r.pid_run.t[-1] / 3))
    for run, label in ((r.pid_run, "PID"), (r.bangbang_run, "bang-bang (thesis)")):
        keep = run.t <= horizon
        ax1.plot(run.t[keep], run.error[keep], label=label)
        ax2.plot(run.t[keep], run.command[keep], label=label)
    band = 0.02 * p.step
    ax1.axhspan(-band, band, color="0.85", label="2 % band")
    ax1.axhline(0.0, color="k", lw=0.5)
    ax1.set_ylabel(f"error ({p.error_unit})")
    ax1.set_title(f"{p.axis}-correction from {p.step:.3g} {p.error_unit}")
    ax1.legend()
    ax2.set_ylabel(f"command ({p.output_unit})")
    ax2.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from gh_bt.control.gains import save_gains
    from gh_bt.control.plants import AXES, axis_plant
    from gh_bt.control.tuning import tune_axis
    from gh_bt.description import RobotDescription

    desc = RobotDescription.load(args.robot)
    axes = list(AXES) if args.axis == "all" else [args.axis]
    results = []
    for axis in axes:
        r = tune_axis(axis_plant(axis, desc))
        results.append(r)
        if args.json:
            print(json.dumps(result_json(r)), flush=True)
        else:
            print(result_text(r), flush=True)
    if args.out is not None:
        out = Path(args.out)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create output directory {out}: {exc.strerror}") from None
        path = save_gains(
            gain_set(desc.name, results),
            out / "gains.yaml",
            header=f"PID gains tuned by gh-bt tune for robot '{desc.name}'.\n"
            "Units: kp per error unit, ki per error unit per s, kd s per error unit, tf s.",
        )
        for r in results:
            plot_axis(r, out / f"control_step_{r.plant.axis}.png")
        if not args.json:
            print(f"wrote {path} and {len(results)} step-response plot(s) to {out}")
    elif not args.json:
        print("(use --out DIR to write gains.yaml and the step-response plots)", file=sys.stderr)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser(
        "tune",
        help="tune the PID gains of the Y, yaw and X corrections (python-control)",
        description=" ".join(__doc__.split("\n\n")[2].split()) if __doc__ else None,
    )
    parser.add_argument(
        "--axis",
        choices=("y", "yaw", "x", "all"),
        default="all",
        help="which correction: y (CXerror), yaw (VXerror), x (boundary) or all (default)",
    )
    parser.add_argument(
        "--robot", default="thesis", help="robot description: a built-in name or a YAML path"
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per axis and line")
    parser.add_argument("--out", metavar="DIR", help="write DIR/gains.yaml and step plots")
    parser.set_defaults(func=run)
