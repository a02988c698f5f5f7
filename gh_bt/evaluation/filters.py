"""Accuracy of the error filters on simulated camera sequences: ``python -m gh_bt.evaluation.filters``.

Two scenarios per filter (CXerror, VXerror, boundary distance) for the thesis robot, with the
measurement noise of the filter's own camera model:

* ``ramp``: the robot moving at a constant speed (0.1 m/s sideways, 3 deg/s turning, 0.1 m/s
  forward): the error is a ramp. Reports the lag (frames, from the mean tracking error divided
  by the slope) and the RMS against the truth, raw and filtered.
* ``correction``: a closed-loop correction as the camera sees it: a P controller on the noisy
  measurement, the command limited, and a robot whose real drive lag (+10 %) and slip (5 %)
  differ from the filter's model. Reports the RMS raw and filtered.

Each scenario runs with the command given to the filter (``update(z, t, command=...)``) and
without (pure constant-velocity model). Frames at 30 fps; the first third of a second after
the reset is left out (the filter starts from one noisy frame).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from gh_bt.description import RobotDescription
from gh_bt.estimation.error_filter import ErrorFilter, boundary_filter, cx_filter, vx_filter

__all__ = [
    "FRAME_S",
    "FilterScore",
    "SCENARIOS",
    "SKIP_FRAMES",
    "Sequence",
    "correction_sequence",
    "main",
    "make_filter",
    "ramp_sequence",
    "run_filter",
    "score",
]

FRAME_S = 1.0 / 30.0
SKIP_FRAMES = 10


@dataclass(frozen=True)
class Sequence:
    """A simulated measurement sequence: truth and measurements (error units) and commands."""

    t: np.ndarray
    truth: np.ndarray
    measured: np.ndarray
    commands: list[float]


@dataclass(frozen=True)
class FilterScore:
    filter: str
    scenario: str
    with_command: bool
    raw_rms: float
    filtered_rms: float
    ratio: float
    lag_frames: float | None


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def make_filter(name: str, desc: RobotDescription) -> ErrorFilter:
    makers: dict[str, Callable[..., ErrorFilter]] = {
        "cx": cx_filter,
        "vx": vx_filter,
        "boundary": boundary_filter,
    }
    return makers[name](desc.camera, desc)


#: Scenario constants per filter: (ramp command, initial error, P gain, command limit).
SCENARIOS = {
    "cx": (0.10, 0.15, 1.5, 0.2),  # m/s sideways; 0.15 m offset; 1/s; m/s
    "vx": (math.radians(3.0), math.radians(5.0), 1.8, math.radians(10.0)),
    "boundary": (0.10, 0.5, 0.5, 0.25),
}


def ramp_sequence(f: ErrorFilter, command: float, seconds: float, seed: int) -> Sequence:
    """The robot moving at a constant ``command``: the error falls at command_gain * command."""

    assert f.command_gain is not None
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds / FRAME_S)) * FRAME_S
    slope = f.command_gain * command
    truth = -slope * seconds / 2.0 + slope * t  # crosses zero half way
    measured = truth + rng.normal(0.0, f.measurement_std, t.size)
    return Sequence(t, truth, measured, [command] * t.size)


def correction_sequence(
    f: ErrorFilter,
    initial: float,
    p_gain: float,
    limit: float,
    seconds: float,
    seed: int,
    lag_s: float,
) -> Sequence:
    """A P-controlled correction from ``initial`` (m or rad) with model mismatch."""

    assert f.command_gain is not None
    rng = np.random.default_rng(seed)
    g = -f.command_gain  # error units per m (rad)
    true_lag, slip = 1.1 * lag_s, 0.05
    pos, vel = 0.0, 0.0
    truth, measured, commands = [], [], []
    n = int(seconds / FRAME_S)
    for _ in range(n):
        e = g * (initial - pos)
        truth.append(e)
        measured.append(e + rng.normal(0.0, f.measurement_std))
        cmd = float(np.clip(p_gain * measured[-1] / g, -limit, limit))
        commands.append(cmd)
        h = FRAME_S / 10
        for _ in range(10):
            vel += ((1.0 - slip) * cmd - vel) / true_lag * h
            pos += vel * h
    return Sequence(np.arange(n) * FRAME_S, np.array(truth), np.array(measured), commands)


def run_filter(f: ErrorFilter, seq: Sequence, with_command: bool) -> np.ndarray:
    """Filter ``seq``; the command in force between frames k-1 and k is ``commands[k-1]``."""

    f.reset(float(seq.measured[0]), float(seq.t[0]))
    out = [float(seq.measured[0])]
    for k in range(1, seq.t.size):
        cmd = seq.commands[k - 1] if with_command else None
        out.append(f.update(float(seq.measured[k]), float(seq.t[k]), command=cmd).value)
    return np.array(out)


def score(name: str, desc: RobotDescription, seeds: int = 5) -> list[FilterScore]:
    """Scores of one filter over ``seeds`` noise realisations (means)."""

    ramp_cmd, initial, p_gain, limit = SCENARIOS[name]
    results = []
    for scenario in ("ramp", "correction"):
        for with_command in (True, False):
            raws, fils, lags = [], [], []
            for seed in range(seeds):
                f = make_filter(name, desc)
                if scenario == "ramp":
                    seq = ramp_sequence(f, ramp_cmd, 5.0, seed)
                else:
                    seq = correction_sequence(
                        f, initial, p_gain, limit, 6.0, seed, desc.drive_lag_s
                    )
                est = run_filter(f, seq, with_command)
                tail = slice(SKIP_FRAMES, None)
                raws.append(_rms(seq.measured[tail] - seq.truth[tail]))
                fils.append(_rms(est[tail] - seq.truth[tail]))
                if scenario == "ramp":
                    slope = (seq.truth[-1] - seq.truth[0]) / (seq.t[-1] - seq.t[0])
                    lags.append(float(np.mean(seq.truth[30:] - est[30:]) / slope / FRAME_S))
            raw, fil = float(np.mean(raws)), float(np.mean(fils))
            results.append(
                FilterScore(
                    name,
                    scenario,
                    with_command,
                    raw,
                    fil,
                    raw / fil,
                    float(np.mean(lags)) if lags else None,
                )
            )
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m gh_bt.evaluation.filters", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--robot", default="thesis")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    desc = RobotDescription.load(args.robot)
    for name in SCENARIOS:
        for s in score(name, desc, args.seeds):
            if args.json:
                print(json.dumps(asdict(s)))
            else:
                lag = "" if s.lag_frames is None else f"  lag {s.lag_frames:+.2f} frames"
                mode = "with command" if s.with_command else "CV only     "
                print(
                    f"{s.filter:8s} {s.scenario:10s} {mode}  raw RMS {s.raw_rms:.4g}  "
                    f"filtered {s.filtered_rms:.4g}  ratio {s.ratio:.2f}{lag}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
