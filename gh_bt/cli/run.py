"""``gh-bt run``: run a mission, in the simulator by default.

::

    gh-bt run MISSION.yaml [--world W.yaml] [--condition day|night] [--seed N] [--log F.jsonl]
              [--plot F.png] [--json] [--controller pid|bangbang] [--robot sim|hardware|ros2]
              [--hardware HW.yaml] [--camera-bag FILE] [--time-limit S]
              [--record RUN.mcap [--record-overlay on|off]] [--foxglove [HOST:]PORT]
              [--ros-args ...]

``--robot ros2`` drives a ROS 2 robot as the node ``gh_bt_executive`` (docs/ros2.md); what
follows ``--ros-args`` goes to ROS 2 (``-r from:=to``, ``-p use_sim_time:=true``).

It exits 0 when the mission succeeded and 1 when it failed or was stopped (the summary says
where and why); bad input exits 2 with one line on stderr (the CLI's contract).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from gh_bt.errors import ConfigError, Location

__all__ = ["LiveView", "clip", "format_summary", "register"]


def register(subparsers: Any) -> None:
    run = subparsers.add_parser(
        "run",
        help="run a mission (in the simulator by default)",
        description="Run a mission. The simulator is the default robot; the summary lists every rail.",
    )
    run.add_argument("mission", help="mission YAML file")
    run.add_argument("--world", help="simulator world YAML (default: built from the layout)")
    run.add_argument(
        "--condition",
        choices=("day", "night"),
        default="night",
        help="lighting of the simulated camera (default: night)",
    )
    run.add_argument("--seed", type=int, default=0, help="simulator random seed (default: 0)")
    run.add_argument("--log", help="write a JSON-lines log of the run to this file")
    run.add_argument("--plot", help="draw the driven path over the greenhouse map (PNG)")
    run.add_argument("--json", action="store_true", help="print one final JSON summary")
    run.add_argument("--controller", choices=("pid", "bangbang"), help="override params.controller")
    run.add_argument(
        "--robot", choices=("sim", "hardware", "ros2"), default="sim", help="what to drive"
    )
    run.add_argument("--hardware", help="hardware YAML (with --robot hardware)")
    run.add_argument(
        "--camera-bag",
        metavar="FILE",
        help="with --robot hardware: play this RealSense recording instead of the live camera",
    )
    run.add_argument("--time-limit", type=float, help="stop after this many seconds (robot clock)")
    run.add_argument("--no-live", action="store_true", help="no live tree view on a terminal")
    run.add_argument(
        "--record",
        metavar="RUN.mcap",
        help="record the run as an MCAP file (ROS 2 messages: depth frames, commands, tree, tf)",
    )
    run.add_argument(
        "--record-overlay",
        choices=("on", "off"),
        default="on",
        help="with --record: also record the perception overlay image (default on)",
    )
    run.add_argument(
        "--foxglove",
        nargs="?",
        const="127.0.0.1:8765",
        metavar="[HOST:]PORT",
        help="serve the run live to the Foxglove app (default 127.0.0.1:8765)",
    )
    run.add_argument(
        "--ros-args",
        nargs=argparse.REMAINDER,
        default=[],
        metavar="ARGS",
        help="with --robot ros2: ROS 2 arguments, last on the line (-r FROM:=TO, "
        "-p use_sim_time:=true)",
    )
    run.set_defaults(func=cmd_run)


# -- run -----------------------------------------------------------------------------------------
class LiveView:
    """A tree view redrawn in place on a terminal, or a progress line every 30 s otherwise."""

    def __init__(self, stream: Any, tty: bool, every_s: float = 0.25):
        self.stream = stream
        self.tty = tty
        self.every_s = every_s
        self._next_wall = 0.0
        self._next_sim = 0.0
        self._lines = 0

    def __call__(self, ex: Any, force: bool = False) -> None:
        import py_trees

        if self.tty:
            wall = time.perf_counter()
            if wall < self._next_wall and not force:
                return
            self._next_wall = wall + self.every_s
            text = py_trees.display.unicode_tree(ex.root, show_status=True)
            text += "\n" + self.progress(ex)
            size = shutil.get_terminal_size()
            # one screen row per line: a line wider than the terminal would wrap and the
            # redraw (which moves up by lines) would leave the wrapped rows behind
            lines = [clip(line, size.columns - 1) for line in text.splitlines()]
            lines = lines[: max(5, size.lines - 2)]
            out = ("\x1b[F\x1b[2K" * self._lines) if self._lines else ""
            self.stream.write(out + "\n".join(lines) + "\n")
            self.stream.flush()
            self._lines = len(lines)
        else:
            now = ex.clock.now()
            if now < self._next_sim:
                return
            self._next_sim = now + 30.0
            self.stream.write(self.progress(ex) + "\n")
            self.stream.flush()

    @staticmethod
    def progress(ex: Any) -> str:
        tip = ex.root.tip()
        rail = (
            "-" if ex.current_rail is None else f"{ex.current_rail + 1}/{ex.mission.layout.rails}"
        )
        v = ex.last_command
        return (
            f"t={ex.clock.now() - ex.start_time:7.1f} s  rail {rail}  "
            f"{tip.name if tip else '-'}: {tip.feedback_message if tip else ''}  "
            f"cmd=({v.vx:+.2f}, {v.vy:+.2f}, {math.degrees(v.wz):+.1f} deg/s)"
        )


_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def clip(line: str, width: int) -> str:
    """``line`` cut to ``width`` visible characters; colour escapes are kept whole (and a cut
    line ends with a reset)."""

    out, seen, pos = [], 0, 0
    for m in _ANSI.finditer(line):
        text = line[pos : m.start()]
        if seen + len(text) > width:
            out.append(text[: max(0, width - seen)])
            return "".join(out) + "\x1b[0m"
        out.append(text + m.group())
        seen += len(text)
        pos = m.end()
    rest = line[pos:]
    if seen + len(rest) > width:
        return "".join(out) + rest[: max(0, width - seen)] + "\x1b[0m"
    return "".join(out) + rest


@contextlib.contextmanager
def _estop_on_sigterm(ex: Any) -> Any:
    """SIGTERM (a supervisor stopping the program) is an e-stop: zero at once, then a summary.
    Ctrl-C (SIGINT) ends the run the same way through KeyboardInterrupt."""

    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, lambda *_: ex.estop("terminated (SIGTERM)"))
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_info(args: argparse.Namespace, mission: Any) -> dict[str, Any]:
    """The simulator's condition, seed and world for the summary and the log (None on a real
    robot; world "layout" when the simulator builds it from the mission's layout)."""

    if args.robot != "sim":
        return {}
    world = args.world or (str(mission.world) if mission.world is not None else "layout")
    return {"condition": args.condition, "seed": args.seed, "world": world}


def cmd_run(args: argparse.Namespace) -> int:
    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import Executive
    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.trees import load_mission

    if args.robot == "ros2":  # one line saying what to install, before anything is read
        from gh_bt.ros2 import require_rclpy

        require_rclpy("--robot ros2")
    mission = load_mission(args.mission).with_controller(args.controller)
    if args.time_limit is not None and not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise ConfigError(
            f"--time-limit must be a positive number of seconds, got {args.time_limit}",
            Location("<command line>"),
        )
    if args.world is not None and not Path(args.world).exists():
        raise ConfigError("world file not found", Location(args.world))
    if args.ros_args and args.robot != "ros2":
        raise ConfigError("--ros-args is for --robot ros2", Location("<command line>"))
    address = _foxglove_address(args)  # a bad address is refused before anything moves
    robot = build_robot(
        RobotOptions(
            args.robot,
            mission=mission,
            world=args.world,
            condition=args.condition,
            seed=args.seed,
            hardware=args.hardware,
            camera_bag=args.camera_bag,
            ros_args=tuple(args.ros_args),
        )
    )
    live = None
    if not args.json:
        tty = sys.stdout.isatty() and not args.no_live
        live = LiveView(sys.stdout if tty else sys.stderr, tty)
    recorder = None
    try:
        recorder = _recorder(args, robot, address)
        ex = Executive(
            mission,
            robot,
            log=args.log,
            on_tick=live,
            observers=RunTruth.of(robot, path=bool(args.plot))
            + _observers(recorder)
            + _ros2_observers(args, robot),
            perception=_timed_perception(recorder, robot, mission),
            run_info=_run_info(args, mission),
        )
        with _estop_on_sigterm(ex):
            summary = ex.run(args.time_limit)
        if live is not None and live.tty:
            live(ex, force=True)  # the final state of the tree
    finally:
        if recorder is not None:
            recorder.close()  # the file ends valid on every way out
        with contextlib.suppress(Exception):  # closing must not hide the run's result
            robot.close()
    if args.plot:
        from gh_bt.evaluation.plots import plot_run

        plot_run(summary, mission, getattr(robot, "world", None), args.plot)
    if args.json:
        print(json.dumps(summary.to_dict()))
    else:
        print(format_summary(summary))
    return 0 if summary.ok else 1


def _foxglove_address(args: argparse.Namespace) -> tuple[str, int] | None:
    if args.foxglove is None:
        return None
    from gh_bt.recording.live import parse_address

    return parse_address(args.foxglove)


def _recorder(args: argparse.Namespace, robot: Any, address: tuple[str, int] | None) -> Any:
    """The recorder of ``--record`` / ``--foxglove`` (None without them); the simulator's true
    pose goes to it for ``world -> base_link_true``."""

    if args.record is None and address is None:
        return None
    from gh_bt.recording.recorder import build_recorder

    truth = getattr(robot, "truth", None)
    return build_recorder(
        args.record,
        overlay=args.record_overlay == "on",
        foxglove=address,
        true_pose=None if truth is None else (lambda: truth.pose),
        simulated=args.robot == "sim",
    )


def _observers(recorder: Any) -> list[Any]:
    return [] if recorder is None else [recorder]


def _ros2_observers(args: argparse.Namespace, robot: Any) -> list[Any]:
    """With ``--robot ros2``: the node's own topics about the run (docs/ros2.md)."""

    if args.robot != "ros2":
        return []
    from gh_bt.ros2.observer import ExecutiveTopics

    return [ExecutiveTopics(robot)]


def _timed_perception(recorder: Any, robot: Any, mission: Any) -> Any:
    """The executive's default perception (on the mission's rail), timed for the recorded
    ``latency_ms``."""

    if recorder is None:
        return None
    from gh_bt.perception.rail_perception import RailPerception
    from gh_bt.recording.recorder import TimedPerception

    return TimedPerception(RailPerception(robot.camera, geometry=mission.layout.rail_geometry))


def format_summary(s: Any) -> str:
    lines = [
        f"{s.mission}: {s.status.upper()} ({s.reason})",
        f"rails {s.rails_done}/{s.rails_total}, {s.sim_time_s:.1f} s robot time in "
        f"{s.wall_time_s:.1f} s ({s.speedup:.0f}x real time; CPU {s.cpu_time_s:.1f} s), "
        f"controller {s.controller}, "
        f"{s.ticks} ticks, {s.corrections} corrections",
    ]
    if s.interventions:
        lines.append(
            "governor: " + ", ".join(f"{k} x{v}" for k, v in sorted(s.interventions.items()))
        )
    lines.append(" rail  result        time_s  entry_offset_mm  recoveries  reason")
    for r in s.rails:
        off = "-" if r.entry_offset_m is None else f"{1000 * r.entry_offset_m:+.1f}"
        t = "-" if r.time_s is None else f"{r.time_s:.1f}"
        lines.append(
            f" {r.index + 1:>4}  {r.result:<12}  {t:>6}  {off:>15}  {r.recoveries:>10}  {r.reason}"
        )
    if s.truth:
        lines.append("simulator truth: " + json.dumps(s.truth))
    return "\n".join(lines)
