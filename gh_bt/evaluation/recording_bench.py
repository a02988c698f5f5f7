"""The recording benchmark of ``gh-bt bench``: the cost of ``--record`` and of ``--foxglove``
with no client on the executive step and the real-time factor, the recorder's own time on the
tick and the recording's size (what is measured: :mod:`gh_bt.evaluation.bench`)."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from gh_bt.evaluation.bench_tools import _entry, _load, _sim_robot

__all__ = ["bench_recording"]


def _timed_run(mission: Any, recorder: Any) -> tuple[Any, list[float]]:
    """One simulated run of ``mission`` (the real-time factor's robot) with ``recorder`` (or
    none): the summary and every executive step's wall time (s)."""

    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import Executive
    from gh_bt.perception.rail_perception import RailPerception
    from gh_bt.recording.recorder import Recorder, TimedPerception

    robot = _sim_robot(mission, "night", 2)
    try:
        rec = None
        if recorder is not None:
            rec = Recorder(recorder(), true_pose=lambda: robot.truth.pose)
        ex = Executive(
            mission,
            robot,
            observers=[*RunTruth.of(robot), *([rec] if rec else [])],
            perception=(
                TimedPerception(RailPerception(robot.camera, geometry=mission.layout.rail_geometry))
                if rec
                else None
            ),
        )
        steps: list[float] = []
        step = ex.step

        def timed_step() -> Any:
            t = time.perf_counter()
            status = step()
            steps.append(time.perf_counter() - t)
            return status

        ex.step = timed_step  # type: ignore[method-assign]
        summary = ex.run()
        if rec is not None:
            rec.close()
            summary.recorder_tick_s = statistics.median(rec.tick_times)  # type: ignore[attr-defined]
            summary.writer_cpu_s = rec.writer_cpu_s  # type: ignore[attr-defined]
    finally:
        robot.close()
    return summary, steps


def bench_recording(mission_path: str) -> list[dict[str, Any]]:
    """The cost of ``--record`` and of ``--foxglove`` with no client, in the same run: the
    executive step and the real-time factor of the same simulated mission without either,
    with a recording (overlay on) and with the live server; the recorder's own time on the tick
    (median; its budget is 0.2 ms); and the recording's size per minute of robot time."""

    import tempfile

    from gh_bt.recording.live import FoxgloveServer
    from gh_bt.recording.mcap_file import McapFile

    mission = _load(mission_path)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        plain, plain_steps = _timed_run(mission, None)
        rec, rec_steps = _timed_run(mission, lambda: [McapFile(path)])
        size_mb = path.stat().st_size / 1e6
    fox, fox_steps = _timed_run(mission, lambda: [FoxgloveServer("127.0.0.1", 0)])
    base = statistics.median(plain_steps)
    out = [
        _entry("executive step, --record", statistics.median(rec_steps), "executive step, plain", base),
        _entry("executive step, --foxglove, no client", statistics.median(fox_steps), "executive step, plain", base),
        _entry("recorder on the tick (budget 0.2 ms)", rec.recorder_tick_s, None, None),
    ]  # fmt: skip
    for label, s in (("plain", plain), ("--record", rec), ("--foxglove, no client", fox)):
        out.append(
            {
                "name": f"real-time factor, {label}",
                "status": s.status,
                "sim_time_s": round(s.sim_time_s, 2),
                "wall_time_s": round(s.wall_time_s, 2),
                "realtime_factor": round(s.speedup, 2),
                "cpu_time_s": round(s.cpu_time_s, 2),
                "corrections": s.corrections,
                **(
                    {"writer_cpu_s": round(s.writer_cpu_s, 2)} if hasattr(s, "writer_cpu_s") else {}
                ),
            }
        )
    minutes = rec.sim_time_s / 60.0
    out.append(
        {
            "name": f"recording size, mission {mission.name}",
            "file_mb": round(size_mb, 2),
            "sim_time_s": round(rec.sim_time_s, 2),
            "depth_frames": rec.corrections,
            "mb_per_min": round(size_mb / minutes, 2) if minutes > 0 else None,
        }
    )
    return out
