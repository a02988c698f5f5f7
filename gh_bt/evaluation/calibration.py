"""Calibration of the simulator against the thesis: what-if experiments with the bang-bang law.

With the thesis's bang-bang law, the simulated X stop error and the rotation
error after the Yaw-correction should land within a factor of two of the thesis's figures
(X 17-21 mm, yaw after 1.1-1.4 deg). When they do not, the question is *which* part of the model
makes the simulator too kind or too harsh. Each :class:`ModelChange` changes one thing of the
simulated robot, leaving the simulator's code alone:

* ``drive_lag_s`` / ``decel_m_s2``: the drive's response (stopping distance);
* ``frame_age_s``: depth frames reach perception this much later (the governor sees their age);
* ``command_latency_s``: velocity commands take effect this much later (the processing,
  transport and motor-controller delay of a real drive train; invisible to the governor);
* ``depth_noise``: depth noise times this factor (extra Gaussian noise with the D435 model);
* ``canopy_jitter_m``: how ragged the crop canopy's front (the ground boundary) is;
* ``slip``: floor wheel slip times this factor;
* ``mount_yaw_deg`` / ``mount_pitch_deg``: the camera's true mount differs from the one
  perception assumes by this much more than the trial's as-built error (an extrinsic
  calibration error; the simulator's own mount error, :mod:`gh_bt.sim.mount`).

The trials are the evaluation's (:func:`gh_bt.evaluation.trials.plan`): every robot has its
as-built camera mount yaw error (``--mount-error-deg``, default 1 deg; 0 turns it off, as the
simulator was before it modelled one), and ``--camera-calibration`` says whose robots are
calibrated on a rail first (default ``pid``; the bang-bang runs uncalibrated).

::

    python -m gh_bt.evaluation.calibration [--trials N] [--mission M] [--rails R]
        [--rail-length L] [--conditions night,day] [--controller bangbang]
        [--variants NAME,...] [--mount-error-deg SIGMA] [--camera-calibration pid|all|none]
        [--jobs J] [--json]

The default mission is ``missions/thesis.yaml`` cut down to one rail of 10 m (``--rails``,
``--rail-length``; 0 keeps the mission's layout): the same corrections, parameters and initial
square-up, a quarter of the cost.

prints, per variant, the bang-bang X and yaw RMSEs (and biases) beside the thesis's band, and
the ratio to the thesis's pooled figure. The experiments and what they showed are written up in
docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import json
import math
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gh_bt.evaluation.metrics import GroupResult, group_trials, summarise
from gh_bt.evaluation.parallel import Progress, default_jobs, run_trials
from gh_bt.evaluation.runner import TrialModel, run_trial
from gh_bt.evaluation.thesis import CALIBRATION_FACTOR, thesis_band, thesis_pooled
from gh_bt.evaluation.trials import CALIBRATION_CHOICES, MOUNT_ERROR_SIGMA_DEG, plan
from gh_bt.messages import DepthFrame
from gh_bt.sim.mount import MountError


@dataclass(frozen=True)
class ModelChange(TrialModel):
    """One what-if change of the simulated robot (None / 1.0 / 0.0 = as built)."""

    name: str = "as built"
    drive_lag_s: float | None = None
    decel_m_s2: float | None = None
    frame_age_s: float = 0.0
    command_latency_s: float = 0.0
    depth_noise: float = 1.0
    canopy_jitter_m: float | None = None
    slip: float = 1.0
    mount_yaw_deg: float = 0.0
    mount_pitch_deg: float = 0.0

    @property
    def has_mount_error(self) -> bool:
        return self.mount_yaw_deg != 0.0 or self.mount_pitch_deg != 0.0

    def world(self, world: Any) -> Any:
        if self.canopy_jitter_m is None:
            return world
        return dataclasses.replace(world, canopy_face_jitter_m=self.canopy_jitter_m)

    def description(self, description: Any) -> Any:
        d = description
        if self.drive_lag_s is not None:
            d = dataclasses.replace(d, drive_lag_s=self.drive_lag_s)
        if self.decel_m_s2 is not None:
            d = dataclasses.replace(
                d, limits=dataclasses.replace(d.limits, decel_m_s2=self.decel_m_s2)
            )
        return d

    def mount_error(self, error: MountError) -> MountError:
        """The trial's as-built error plus this change's extra yaw and pitch."""

        if not self.has_mount_error:
            return error
        return error + MountError(yaw_deg=self.mount_yaw_deg, pitch_deg=self.mount_pitch_deg)

    def wrap(self, robot: Any) -> Any:
        if self.frame_age_s > 0.0 or self.depth_noise != 1.0:
            robot = CameraChange(robot, self.frame_age_s, self.depth_noise)
        if self.command_latency_s > 0.0:
            robot = DelayedCommands(robot, self.command_latency_s)
        return robot

    def patch(self) -> contextlib.AbstractContextManager[Any]:
        stack = contextlib.ExitStack()
        stack.enter_context(_slip_scaled(self.slip))
        return stack


@contextlib.contextmanager
def _slip_scaled(factor: float) -> Iterator[None]:
    """Scale the simulator's floor slip model for the duration (module constant of the sim)."""

    if factor == 1.0:
        yield
        return
    import gh_bt.sim.robot as simrobot

    saved = simrobot.FLOOR_SLIP
    simrobot.FLOOR_SLIP = dataclasses.replace(
        saved,
        longitudinal=saved.longitudinal * factor,
        lateral=saved.lateral * factor,
        yaw_rad_per_m=saved.yaw_rad_per_m * factor,
    )
    try:
        yield
    finally:
        simrobot.FLOOR_SLIP = saved


class CameraChange:
    """A robot whose depth frames arrive ``latency_s`` later and/or carry more noise.

    Latency: every depth read captures a frame (the simulator's), and the newest captured frame
    at least ``latency_s`` old is handed on, with its true capture stamp. Noise: valid pixels get
    extra Gaussian noise so that the total is ``depth_noise`` times the simulator's D435 model
    (``sigma_z = z^2 * subpixel / (fx * baseline)``); the noise is seeded per frame, so runs
    stay repeatable. Everything else is the wrapped robot's.
    """

    def __init__(self, robot: Any, latency_s: float, depth_noise: float) -> None:
        from gh_bt.sim.depth_sensor import BASELINE_M, condition_named

        self._robot = robot
        self.camera = robot.camera
        self.latency_s = float(latency_s)
        self.depth_noise = float(depth_noise)
        self._frames: list[DepthFrame] = []
        cond = condition_named(robot.condition)
        fx = float(robot.camera.intrinsics.fx)
        extra = math.sqrt(max(self.depth_noise**2 - 1.0, 0.0))
        self._k_mm = 1000.0 * extra * cond.subpixel / (fx * BASELINE_M)  # mm per m^2 of z^2

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)

    def read(self, depth: bool = False) -> Any:
        snap = self._robot.read(depth=depth)
        if not depth or snap.depth is None:
            return snap
        frame = snap.depth
        if not self._frames or self._frames[-1].seq != frame.seq:
            self._frames.append(self._noisy(frame))
        cutoff = snap.stamp - self.latency_s
        old = [f for f in self._frames if f.stamp <= cutoff + 1e-9]
        self._frames = self._frames[-64:]
        return dataclasses.replace(snap, depth=old[-1] if old else None)

    def _noisy(self, frame: DepthFrame) -> DepthFrame:
        if self._k_mm <= 0.0:
            return frame
        rng = np.random.default_rng([self._robot.seed, 11, frame.seq])
        z = frame.depth.astype(np.float32)
        valid = z > 0
        zm = z * np.float32(0.001)
        z += valid * (np.float32(self._k_mm) * zm * zm) * rng.standard_normal(z.shape, np.float32)
        np.clip(z, 1.0, 65535.0, out=z)
        depth = np.where(valid, np.rint(z), 0).astype(np.uint16)
        return dataclasses.replace(frame, depth=depth)

    # the Robot protocol's calls, explicitly (not through __getattr__)
    def command(self, velocity: Any) -> None:
        self._robot.command(velocity)

    def set_wheel_set(self, wheel_set: Any) -> None:
        self._robot.set_wheel_set(wheel_set)

    def stop(self) -> None:
        self._robot.stop()

    def close(self) -> None:
        self._robot.close()


def with_layout(
    mission: str,
    rails: int,
    rail_length_m: float,
    directory: str,
    params: dict[str, Any] | None = None,
) -> str:
    """A copy of ``mission`` with ``layout.rails`` / ``layout.rail_length_m`` replaced (0 keeps
    the value) and ``params`` set, written into ``directory``; returns its path (the copy is
    validated like any mission)."""

    from gh_bt.trees import load_mission

    load_mission(mission)  # refuse a bad file with its own message
    with open(mission, encoding="utf-8") as fh:
        doc = yaml.safe_load(fh)
    layout = dict(doc.get("layout") or {})
    if rails:
        layout["rails"] = int(rails)
    if rail_length_m:
        layout["rail_length_m"] = float(rail_length_m)
    doc["layout"] = layout
    if params:
        doc["params"] = {**(doc.get("params") or {}), **params}
    # files the mission names relative to itself stay the same files
    here = Path(mission).resolve().parent
    if isinstance(doc.get("world"), str) and not Path(doc["world"]).is_absolute():
        doc["world"] = str(here / doc["world"])
    for key in ("robot",):
        if isinstance(doc.get(key), str) and (here / doc[key]).is_file():
            doc[key] = str(here / doc[key])
    p = doc.get("params") or {}
    if isinstance(p.get("gains"), str) and (here / p["gains"]).is_file():
        p["gains"] = str(here / p["gains"])
    out = Path(directory) / Path(mission).name
    out.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    load_mission(str(out))
    return str(out)


class _DelayClock:
    """The wrapped robot's clock, applying queued commands when their time comes."""

    def __init__(self, owner: DelayedCommands) -> None:
        self._owner = owner

    def now(self) -> float:
        return self._owner._robot.clock.now()

    def sleep_until(self, t: float) -> None:
        o = self._owner
        clock = o._robot.clock
        while o._queue and o._queue[0][0] <= t:
            due, velocity = o._queue.pop(0)
            clock.sleep_until(due)
            o._robot.command(velocity)
        clock.sleep_until(t)

    def advance(self, dt: float) -> None:
        self.sleep_until(self.now() + dt)


class DelayedCommands:
    """A robot whose velocity commands take effect ``latency_s`` after they are sent.

    ``stop()`` still acts at once and drops the queued commands (the drive's own stop), so the
    delay never holds back a safety stop. Everything else is the wrapped robot's.
    """

    def __init__(self, robot: Any, latency_s: float) -> None:
        self._robot = robot
        self.latency_s = float(latency_s)
        self._queue: list[tuple[float, Any]] = []
        self.clock = _DelayClock(self)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)

    def read(self, depth: bool = False) -> Any:
        return self._robot.read(depth=depth)

    def command(self, velocity: Any) -> None:
        self._queue.append((self._robot.clock.now() + self.latency_s, velocity))

    def set_wheel_set(self, wheel_set: Any) -> None:
        self._robot.set_wheel_set(wheel_set)

    def stop(self) -> None:
        self._queue.clear()
        self._robot.stop()

    def close(self) -> None:
        self._queue.clear()
        self._robot.close()


#: The experiments of docs/evaluation.md, one factor at a time.
VARIANTS: tuple[ModelChange, ...] = (
    ModelChange("as built"),
    ModelChange("drive lag 0.4 s", drive_lag_s=0.4),
    ModelChange("decel 0.3 m/s2", decel_m_s2=0.3),
    ModelChange("frame age +0.2 s", frame_age_s=0.2),
    ModelChange("command latency 0.1 s", command_latency_s=0.1),
    ModelChange("command latency 0.2 s", command_latency_s=0.2),
    ModelChange("command latency 0.3 s", command_latency_s=0.3),
    ModelChange("depth noise x3", depth_noise=3.0),
    ModelChange("canopy front jitter 0.10 m", canopy_jitter_m=0.10),
    ModelChange("slip x3", slip=3.0),
    ModelChange("camera mount yaw +0.5 deg", mount_yaw_deg=0.5),
    ModelChange("camera mount yaw +1 deg", mount_yaw_deg=1.0),
    ModelChange("camera mount yaw +1.5 deg", mount_yaw_deg=1.5),
    ModelChange("camera mount pitch +1 deg", mount_pitch_deg=1.0),
    ModelChange(
        "proposed: latency 0.2 s + mount yaw 1 deg",
        command_latency_s=0.2,
        mount_yaw_deg=1.0,
    ),
)


def run_variants(
    variants: Sequence[ModelChange],
    mission: str,
    trials: int,
    conditions: Sequence[str],
    seed: int,
    jobs: int,
    controller: str = "bangbang",
    progress_stream: Any = None,
    *,
    mount_error_deg: float = MOUNT_ERROR_SIGMA_DEG,
    camera_calibration: str = "pid",
) -> list[tuple[ModelChange, list[GroupResult]]]:
    """Run ``trials`` paired trials of ``controller`` per condition under every variant
    (robots as built with ``mount_error_deg``, calibrated per ``camera_calibration``)."""

    specs = plan(
        mission,
        trials,
        conditions,
        [controller],
        seed,
        mount_error_deg=mount_error_deg,
        camera_calibration=camera_calibration,
    )
    out = []
    for v in variants:
        prog = Progress(progress_stream, len(specs)) if progress_stream is not None else None
        results = run_trials(
            specs, jobs, progress=prog, trial_fn=functools.partial(run_trial, model=v)
        )
        out.append((v, [summarise(ts) for ts in group_trials(results).values()]))
        if progress_stream is not None:  # each variant's rows as soon as they are known
            progress_stream.write(format_variants(out[-1:]) + "\n")
            progress_stream.flush()
    return out


def format_variants(rows: Sequence[tuple[ModelChange, list[GroupResult]]]) -> str:
    xb, yb = thesis_band("x"), thesis_band("yaw_after")
    assert xb is not None and yb is not None
    lines = [
        f"{rows[0][1][0].controller if rows and rows[0][1] else ''} under what-if changes of the "
        "simulator (RMSE / mean; ratio to thesis pooled)",
        f"  thesis: X {xb[0]:.1f}-{xb[1]:.1f} mm, yaw after {yb[0]:.2f}-{yb[1]:.2f} deg; "
        f"calibrated within x/{CALIBRATION_FACTOR:g}..x{CALIBRATION_FACTOR:g}",
        f"  {'variant':<28} {'cond':<6} {'X rmse':>7} {'X mean':>7} {'ratio':>6}  "
        f"{'yaw rmse':>8} {'yaw mean':>8} {'ratio':>6}  {'yaw before':>10}  {'Y rmse':>6}  "
        f"{'change s':>8}  {'n':>3}  done",
    ]
    for v, groups in rows:
        for g in groups:
            x, ya, yb4 = g.stats["x"], g.stats["yaw_after"], g.stats["yaw_before"]
            px, py = thesis_pooled("x", g.condition), thesis_pooled("yaw_after", g.condition)

            def f(a: float | None, d: int = 1) -> str:
                return "-" if a is None else f"{a:.{d}f}"

            rx = None if x.rmse is None or not px else x.rmse / px
            ry = None if ya.rmse is None or not py else ya.rmse / py
            lines.append(
                f"  {v.name:<28} {g.condition:<6} {f(x.rmse):>7} {f(x.mean):>7} {f(rx, 2):>6}  "
                f"{f(ya.rmse, 2):>8} {f(ya.mean, 2):>8} {f(ry, 2):>6}  {f(yb4.rmse, 2):>10}  "
                f"{f(g.stats['y'].rmse):>6}  {f(g.rail_change_time_s):>8}  "
                f"{x.n:>3}  {g.completed}/{g.trials}"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gh_bt.evaluation.calibration", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--mission", default="missions/thesis.yaml")
    ap.add_argument("--rails", type=int, default=1, help="rails of the layout (0: keep)")
    ap.add_argument("--rail-length", type=float, default=10.0, help="rail length m (0: keep)")
    ap.add_argument("--conditions", default="night,day")
    ap.add_argument("--controller", default="bangbang", choices=("bangbang", "pid"))
    ap.add_argument("--variants", default="", help="comma list of variant names (default all)")
    ap.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a mission parameter (what-if on the mission, e.g. x_tolerance_m=0.005)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--mount-error-deg",
        type=float,
        default=MOUNT_ERROR_SIGMA_DEG,
        help="sigma of the as-built camera mount yaw error (deg; 0: exact mount)",
    )
    ap.add_argument("--camera-calibration", choices=CALIBRATION_CHOICES, default="pid")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    wanted = [w.strip() for w in args.variants.split(",") if w.strip()]
    by_name = {v.name: v for v in VARIANTS}
    unknown = [w for w in wanted if w not in by_name]
    if unknown:
        ap.error(f"unknown variant {unknown[0]!r}; known: {', '.join(by_name)}")
    variants = [by_name[w] for w in wanted] if wanted else list(VARIANTS)
    conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
    tmp = tempfile.TemporaryDirectory(prefix="gh-bt-calibration-")
    params: dict[str, Any] = {}
    for item in args.param:
        key, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--param needs KEY=VALUE, got {item!r}")
        params[key.strip()] = yaml.safe_load(value)
    mission = with_layout(args.mission, args.rails, args.rail_length, tmp.name, params)
    rows = run_variants(
        variants,
        mission,
        args.trials,
        conditions,
        args.seed,
        args.jobs or default_jobs(),
        args.controller,
        progress_stream=sys.stderr,
        mount_error_deg=args.mount_error_deg,
        camera_calibration=args.camera_calibration,
    )
    if args.json:
        print(
            json.dumps(
                {
                    "trials": args.trials,
                    "controller": args.controller,
                    "mount_error_deg": args.mount_error_deg,
                    "camera_calibration": args.camera_calibration,
                    "variants": [
                        {
                            "variant": v.name,
                            **dataclasses.asdict(v),
                            "results": [g.to_json() for g in gs],
                        }
                        for v, gs in rows
                    ],
                }
            )
        )
    else:
        print(
            f"mission {args.mission} with {args.rails or 'its'} rail(s) of {args.rail_length or 'its'} m"
            f"; mount yaw error as built N(0, {args.mount_error_deg:g} deg), calibrated: "
            f"{args.camera_calibration}"
        )
        print(format_variants(rows))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
