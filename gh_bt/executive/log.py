"""The run's JSON-lines log: one object per line, written by a tick observer.

Records, in the order they happen: ``start``, then per tick ``frame_rejected`` (a depth frame not
used), ``correction`` (every perception result), ``wheels`` (a wheel-set change), ``status`` (every
status change of every node), ``command`` (requested and sent velocity), ``governor`` (every
intervention with its reasons), ``event`` (rail started, entered, done, aligned, recovery, ...);
and ``end`` with the summary. Every record but ``event`` carries ``t``, the robot clock (s).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import IO, Any

from gh_bt.behaviours.events import Event
from gh_bt.executive.observer import Tick, TickObserver
from gh_bt.messages import BodyVelocity, RailMeasurement

__all__ = ["JsonLog", "LogObserver", "measurement_dict"]


class JsonLog:
    """JSON-lines writer (one object per line) to a path or an open text stream."""

    def __init__(self, target: str | Path | IO[str]):
        if isinstance(target, str | Path):
            self._fh: IO[str] = open(target, "w", encoding="utf-8")  # noqa: SIM115
            self._own = True
        else:
            self._fh = target
            self._own = False

    def write(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(record, default=_json_default, separators=(",", ":")) + "\n")

    def close(self) -> None:
        if self._own:
            self._fh.close()
        else:
            self._fh.flush()


def _json_default(value: Any) -> Any:
    if hasattr(value, "value"):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


def _vel(v: BodyVelocity) -> list[float]:
    return [round(v.vx, 4), round(v.vy, 4), round(v.wz, 4)]


def measurement_dict(m: RailMeasurement) -> dict[str, Any]:
    """A measurement's set fields, floats rounded to 0.1 mm / 0.1 mpx (for logs)."""

    out = {k: v for k, v in asdict(m).items() if v is not None and v != ""}
    for k, v in out.items():
        if isinstance(v, float):
            out[k] = round(v, 4)
    return out


class LogObserver(TickObserver):
    """Writes the run's JSON-lines log (see the module docstring) to ``target``."""

    def __init__(self, target: str | Path | IO[str]):
        self.log = JsonLog(target)

    def on_start(self, ex: Any) -> None:
        mission = ex.mission
        self.log.write(
            {
                "t": round(ex.start_time, 4),
                "type": "start",
                "mission": mission.name,
                **getattr(ex, "run_info", {}),
                "layout": asdict(mission.layout),
                "params": mission.params.as_dict(),
            }
        )

    def on_tick(self, ex: Any, tick: Tick) -> None:
        write, t = self.log.write, round(tick.t, 4)
        if tick.frame_rejected is not None:
            write({"t": t, "type": "frame_rejected", "reason": tick.frame_rejected})
        if tick.correction is not None:
            want, m = tick.correction
            write({"t": t, "type": "correction", "want": want.value, **measurement_dict(m)})
        if tick.wheels is not None:
            w = tick.wheels
            write(
                {
                    "t": t,
                    "type": "wheels",
                    "from": w.from_set.value,
                    "to": w.to_set.value,
                    "outcome": w.outcome,
                }
            )
        for c in tick.status_changes:
            write(
                {"t": t, "type": "status", "node": c.node, "status": c.status, "message": c.message}
            )
        requested = _vel(tick.requested) if isinstance(tick.requested, BodyVelocity) else None
        write({"t": t, "type": "command", "requested": requested, "sent": _vel(tick.sent)})
        if tick.reasons:
            write({"t": t, "type": "governor", "reasons": list(tick.reasons)})

    def on_event(self, ex: Any, event: Event) -> None:
        self.log.write({"type": "event", **event.to_dict()})

    def on_end(self, ex: Any, summary: Any) -> None:
        self.log.write({"t": round(ex.clock.now(), 4), "type": "end", **summary.to_dict()})
        self.log.close()
