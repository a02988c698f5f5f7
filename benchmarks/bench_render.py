"""Depth render speed: median / p90 time of one 848x480 frame over many poses.

Run: ``python benchmarks/bench_render.py [--frames 200] [--condition all|night|day]``

Compared in the same run against baselines: the renderer's numpy path (``kernel=False``,
the reference the compiled loops of ``gh_bt.sim.render_kernel`` reproduce to the bit), one
full-frame pass (``np.multiply(frame, 0.001, dtype=np.float32)`` of each rendered frame), and
a straightforward full-image float64 ray caster of the same scene's main surfaces (floor,
every pipe, end wall, plain canopy faces; no texture, no noise), i.e. what the scene costs
without the renderer's blocking, culling and float32 work. Prints the machine, the load average (other jobs on a shared machine slow every
figure down), wall-clock and on-CPU times, and the ratios. On-CPU time is the process's
(``time.process_time``: every thread, in case OpenCV uses more than one), which other jobs on
the machine disturb much less than the wall clock. By default both conditions (night, day)
are measured on the same poses.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time

import numpy as np

from gh_bt.description import RobotDescription
from gh_bt.sim import DepthRenderer, Pose2D, World


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def poses(world: World, n: int, seed: int) -> list[Pose2D]:
    """Views the evaluation renders: lining up in the aisle, entering, running on the rail."""

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k = int(rng.integers(0, world.rails))
        x = float(rng.uniform(-2.0, 8.0))
        y = world.rail_centre_y(k) + float(rng.uniform(-0.3, 0.3))
        out.append(Pose2D(x, y, math.radians(float(rng.uniform(-10.0, 10.0)))))
    return out


class NaiveRenderer:
    """Baseline: every surface intersected over the whole image in float64, one after another."""

    def __init__(self, world: World, renderer: DepthRenderer) -> None:
        self.world = world
        rays = renderer.camera.robot_rays.astype(np.float64)
        self.rx, self.ry, self.rz = rays[..., 0], rays[..., 1], rays[..., 2]
        m = renderer.camera.mount
        self.m = (m.x, m.y, m.z)

    def depth_m(self, pose: Pose2D) -> np.ndarray:
        w = self.world
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        ox, oy = pose.to_world(self.m[0], self.m[1])
        oz = self.m[2]
        dx = c * self.rx - s * self.ry
        dy = s * self.rx + c * self.ry
        dz = self.rz
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(dz < 0, -oz / dz, np.inf)
            t = (w.wall_x_m - ox) / dx
            z = np.where((t > 0) & (oz + t * dz <= w.wall_height_m), np.minimum(z, t), z)
            r = w.pipe_radius_m
            for yp in w.all_pipe_centres_y():
                a = dy * dy + dz * dz
                b = (oy - yp) * dy + (oz - w.pipe_height_m) * dz
                cc = (oy - yp) ** 2 + (oz - w.pipe_height_m) ** 2 - r * r
                disc = b * b - a * cc
                t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
                x = ox + t * dx
                hit = (disc >= 0) & (t > 0) & (x >= 0) & (x <= w.rail_length_m)
                z = np.where(hit, np.minimum(z, t), z)
            for k in range(w.rails):
                for side in (-1.0, 1.0):
                    yf = w.rail_centre_y(k) + side * w.canopy_offset_m
                    t = (yf - oy) / dy
                    x, h = ox + t * dx, oz + t * dz
                    hit = (t > 0) & (x >= w.edge_x_m) & (x <= w.wall_x_m) & (h >= 0)
                    hit &= h <= w.canopy_height_m
                    z = np.where(hit, np.minimum(z, t), z)
        return z

    def render(self, pose: Pose2D) -> np.ndarray:
        z = self.depth_m(pose)
        valid = (z >= 0.1) & (z <= 10.0)
        return np.rint(np.where(valid, z, 0.0) * 1000.0).astype(np.uint16)


def timed(fn, items: list[Pose2D]) -> tuple[list[float], list[float]]:  # type: ignore[no-untyped-def]
    """Wall-clock and on-CPU (this process, all threads) seconds per call."""

    wall, cpu = [], []
    for p in items:
        t0, c0 = time.perf_counter(), time.process_time()
        fn(p)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def summary(times: list[float]) -> tuple[float, float]:
    ms = sorted(t * 1000.0 for t in times)
    return statistics.median(ms), ms[min(len(ms) - 1, int(0.9 * len(ms)))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--condition", choices=("all", "night", "day"), default="all")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    conditions = ("night", "day") if args.condition == "all" else (args.condition,)

    description = RobotDescription.load("thesis")
    world = World()
    renderer = DepthRenderer(world, description.camera)
    reference = DepthRenderer(world, description.camera, kernel=False)
    naive = NaiveRenderer(world, renderer)
    items = poses(world, args.frames, args.seed)
    rng = np.random.default_rng(args.seed)
    for p in items[:5]:  # warm up caches and allocator
        for cond in conditions:
            renderer.render(p, cond, rng)
            reference.render(p, cond, rng)
        naive.render(p)

    rows = []
    for cond in conditions:
        rows.append((f"render ({cond}, noise + dropout)", timed(
            lambda p, c=cond: renderer.render(p, c, rng), items)))  # fmt: skip
    rows.append(("render_clean (geometry only)", timed(renderer.render_clean, items)))
    ref_rows = [
        (f"numpy path ({cond})", timed(lambda p, c=cond: reference.render(p, c, rng), items))
        for cond in conditions
    ]
    frame = renderer.render(items[0], conditions[0], rng)
    one_pass = timed(lambda p: np.multiply(frame, 0.001, dtype=np.float32), items)
    rows += ref_rows
    rows.append(("one full-frame pass (uint16 -> float32)", one_pass))
    base = timed(naive.render, items[: max(20, args.frames // 4)])
    rows.append(("baseline: naive full-image float64", base))
    k = description.camera.intrinsics
    print(f"machine: {platform.platform()}, {cpu_name()}, {os.cpu_count()} CPUs")
    if hasattr(os, "getloadavg"):
        print("load average (1/5/15 min): {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    print(f"frames: {len(items)} poses, {k.width}x{k.height}, conditions {', '.join(conditions)}")
    for name, (wall, cpu) in rows:
        med, p90 = summary(wall)
        cmed, cp90 = summary(cpu)
        print(
            f"{name:40s} wall median {med:7.2f} ms  p90 {p90:7.2f} ms | "
            f"cpu median {cmed:7.2f} ms  p90 {cp90:7.2f} ms  ({len(wall)} frames)"
        )
    for (_name, full), cond in zip(rows, conditions, strict=False):
        ratio = summary(base[0])[0] / summary(full[0])[0]
        cratio = summary(base[1])[0] / summary(full[1])[0]
        print(
            f"speed-up of render ({cond}) over the baseline (median): "
            f"wall {ratio:.2f}x, cpu {cratio:.2f}x"
        )
    for (_name, full), (_n, ref), cond in zip(rows, ref_rows, conditions, strict=False):
        print(
            f"render ({cond}): {summary(ref[1])[0] / summary(full[1])[0]:.2f}x faster than the "
            f"numpy path, {summary(full[1])[0] / summary(one_pass[1])[0]:.1f} full-frame passes "
            f"(cpu medians; target <= 10 passes; wall: "
            f"{summary(full[0])[0] / summary(one_pass[0])[0]:.1f})"
        )
    for (_name, full), cond in zip(rows, conditions, strict=False):
        verdict = "met" if summary(full[0])[0] <= 20.0 else "NOT met"
        print(f"target ({cond}): wall median <= 20 ms per frame: {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
