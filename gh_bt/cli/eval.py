"""``gh-bt eval``: randomized trials of a mission in the simulator, measured like the thesis.

::

    gh-bt eval [--trials N] [--conditions day,night] [--controllers pid,bangbang] [--seed S]
               [--mission M] [--rails R] [--rail-length L] [--jobs J] [--out DIR] [--json]
               [--camera-calibration pid|all|none] [--mount-error-deg SIGMA]
               [--sites mission|random]

Prints the thesis's tables with its figures beside this project's (RMSE and max per condition
and controller) and the target checks; ``--json`` prints one JSON object instead. ``--out DIR``
writes ``trials.csv`` (every rail of every trial), ``results.json``, ``eval_<measure>.png``
(bar charts like the thesis's Fig. 3-6) and ``eval_paths.png``. ``--rails`` / ``--rail-length``
run the mission on a smaller layout (the same tree and parameters). A progress bar goes to
stderr. Every trial's robot has an as-built camera mount yaw error (N(0, ``--mount-error-deg``),
from the seed and the trial index); the robots of the controllers named by
``--camera-calibration`` (default: pid) are calibrated on a rail before their missions.
``--sites random`` runs every trial in a greenhouse of its own rail geometry (gauge, pipe
diameter and pipe-centre height uniform over the accepted ranges, from the seed and the trial
index; the robot's rail wheels built for that gauge), surveyed at commissioning as ``gh-bt
survey`` does before the mission runs on the surveyed geometry; the report adds the figures per
site range and pooled (``--json``: ``site_ranges``).
Exit status 0 when every trial ran (whatever the numbers), 2 on bad arguments.

``gh-bt eval --faults all|KIND[,KIND...]`` runs fault-injection trials instead
(:mod:`gh_bt.evaluation.faults`, docs/faults.md): one fault per trial, on
the packaged ``fault_trial`` mission unless ``--mission`` names another; it prints the safety counts per
fault kind (``--json``: one JSON object; ``--out DIR`` writes ``faults.json``) and exits 0 when
every trial survived (completed or stopped safely), 1 otherwise.

``--cluster ray`` runs the trials as Ray tasks (:mod:`gh_bt.evaluation.cluster`, ``pip install
'gh-bt[cluster]'``): on a local Ray of ``--jobs`` CPUs (default all cores) that listens on
127.0.0.1 only, or, with ``--ray-address ADDR``, on that running cluster (``--jobs``: how many
trials at a time, default its CPUs). The same results as the process pools for the same seed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from gh_bt.errors import ConfigError, Location
from gh_bt.evaluation.options import CALIBRATION_CHOICES, MOUNT_ERROR_SIGMA_DEG

__all__ = [
    "CONDITION_CHOICES",
    "CONTROLLER_CHOICES",
    "DEFAULT_MISSION",
    "cmd_eval",
    "cmd_eval_faults",
    "parse_list",
    "register",
]

CONDITION_CHOICES = ("day", "night")
CONTROLLER_CHOICES = ("pid", "bangbang")
#: a packaged mission (gh-bt missions), so that eval runs from any directory
DEFAULT_MISSION = "thesis"
#: the mission of --faults unless --mission names another (packaged)
FAULT_MISSION_NAME = "fault_trial"
_CLI = Location("<command line>")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate the corrections against the thesis (randomized simulator trials)",
        description="Randomized trials of a mission in the simulator, measured from ground truth "
        "like the thesis (Tables 3-1 to 3-3): PID + Kalman vs bang-bang, day and night. "
        "See docs/evaluation.md.",
    )
    p.add_argument(
        "--trials", type=int, default=30, help="trials per condition and controller (default 30)"
    )
    p.add_argument("--conditions", default="day,night", help="comma list of day, night")
    p.add_argument("--controllers", default="pid,bangbang", help="comma list of pid, bangbang")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument(
        "--mission", default=DEFAULT_MISSION, help=f"mission file (default {DEFAULT_MISSION})"
    )
    p.add_argument(
        "--rails", type=int, default=0, help="run on this many rails (default: the mission's)"
    )
    p.add_argument(
        "--rail-length", type=float, default=0.0, help="rail length in m (default: the mission's)"
    )
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument(
        "--cluster",
        choices=("ray",),
        help="run the trials as Ray tasks (pip install 'gh-bt[cluster]'): a local Ray of "
        "--jobs CPUs, or the cluster at --ray-address",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="with --cluster ray: join this running Ray cluster (HOST:PORT of its head, "
        "ray://HOST:10001, or auto) instead of starting a local one",
    )
    p.add_argument(
        "--camera-calibration",
        choices=CALIBRATION_CHOICES,
        default="pid",
        help="whose robots get the commissioning camera calibration before the mission "
        "(default pid: the project's stack; the thesis's bang-bang runs uncalibrated)",
    )
    p.add_argument(
        "--mount-error-deg",
        type=float,
        default=MOUNT_ERROR_SIGMA_DEG,
        metavar="SIGMA",
        help=f"sigma of the as-built camera mount yaw error (deg, default "
        f"{MOUNT_ERROR_SIGMA_DEG:g}; 0: the camera sits exactly as described)",
    )
    p.add_argument(
        "--sites",
        choices=("mission", "random"),
        default="mission",
        help="the rail of every trial: the mission's (default), or a random site per trial "
        "(surveyed at commissioning)",
    )
    p.add_argument("--out", help="directory for trials.csv, results.json and the PNG plots")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(  # fault injection: gh_bt/evaluation/faults.py, docs/faults.md
        "--faults",
        help="inject one fault per trial: all or a comma list of kinds (docs/faults.md); "
        f"the mission defaults to the packaged {FAULT_MISSION_NAME}",
    )
    p.add_argument(
        "--faults-per-trial",
        type=int,
        default=1,
        metavar="N",
        help="with --faults: N different kinds in every trial, their windows overlapping "
        "(default 1)",
    )
    p.set_defaults(func=cmd_eval)


def parse_list(text: str, choices: tuple[str, ...], option: str) -> list[str]:
    """``"day,night"`` -> ["day", "night"]; ConfigError naming the option on a bad entry."""

    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ConfigError(f"{option} needs at least one of {', '.join(choices)}", _CLI)
    bad = [t for t in items if t not in choices]
    if bad:
        raise ConfigError(
            f"{option}: unknown value {bad[0]!r}, expected a comma list of {', '.join(choices)}",
            _CLI,
        )
    return list(dict.fromkeys(items))


def _groups_and_counts(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """``--conditions`` and ``--controllers`` parsed, ``--trials`` and ``--jobs`` checked."""

    conditions = parse_list(args.conditions, CONDITION_CHOICES, "--conditions")
    controllers = parse_list(args.controllers, CONTROLLER_CHOICES, "--controllers")
    if args.trials < 1:
        raise ConfigError(f"--trials must be at least 1, got {args.trials}", _CLI)
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, got {args.jobs}", _CLI)
    _check_cluster(args)
    return conditions, controllers


def _check_cluster(args: argparse.Namespace) -> None:
    """``--cluster`` and ``--ray-address`` checked, and that Ray is installed: a missing Ray
    is said before any work."""

    cluster = getattr(args, "cluster", None)
    if getattr(args, "ray_address", None) and cluster != "ray":
        raise ConfigError("--ray-address needs --cluster ray", _CLI)
    if cluster == "ray":
        from gh_bt.evaluation.cluster import check_ray

        check_ray()


def _cluster(args: argparse.Namespace, jobs: int) -> Any:
    """A context giving the backend the trials run on: a started
    :class:`~gh_bt.evaluation.cluster.RayCluster` with ``--cluster ray``, else None (this
    machine's process pools)."""

    import contextlib

    if getattr(args, "cluster", None) != "ray":
        return contextlib.nullcontext()
    from gh_bt.evaluation.cluster import RayCluster

    address = getattr(args, "ray_address", None)
    return RayCluster(address, cpus=args.jobs if address else jobs)


def _check_mission_file(path: str) -> str:
    """The mission file ``--mission`` means (a path or a packaged mission's name)."""

    from gh_bt.trees.packaged import resolve_mission

    resolved = resolve_mission(path)
    if not resolved.is_file():
        raise ConfigError("mission file not found", Location(path), field="--mission")
    return str(resolved)


def _output_dir(out: str) -> Path:
    """``--out``'s directory, made if needed (a located error when it cannot be)."""

    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"cannot create the output directory: {exc.strerror}", Location(out)
        ) from None
    return path


def _runs_line(args: argparse.Namespace, runs: int, jobs: int, wall: float) -> str:
    return (
        f"{args.trials} trials per condition and controller, seed {args.seed}, "
        f"{runs} runs on {jobs} jobs in {wall:.1f} s"
    )


def cmd_eval(args: argparse.Namespace) -> int:
    if getattr(args, "faults", None):
        return cmd_eval_faults(args)
    from gh_bt.evaluation.metrics import group_trials, summarise
    from gh_bt.evaluation.parallel import Progress, default_jobs, run_trials
    from gh_bt.evaluation.report import format_checks, format_tables, to_json
    from gh_bt.evaluation.trials import plan
    from gh_bt.trees import load_mission

    conditions, controllers = _groups_and_counts(args)
    args.mission = _check_mission_file(args.mission)
    if args.rails < 0 or args.rail_length < 0:
        raise ConfigError("--rails and --rail-length must not be negative", _CLI)
    sigma = args.mount_error_deg
    if not (math.isfinite(sigma) and 0.0 <= sigma <= 5.0):
        raise ConfigError(f"--mount-error-deg must be within 0..5, got {sigma}", _CLI)
    mission_file = args.mission
    tmp = None
    if args.rails or args.rail_length:
        import tempfile

        from gh_bt.evaluation.calibration import with_layout

        load_mission(args.mission)
        tmp = tempfile.TemporaryDirectory(prefix="gh-bt-eval-")
        try:
            mission_file = with_layout(args.mission, args.rails, args.rail_length, tmp.name)
        except BaseException:
            tmp.cleanup()
            raise
    mission = load_mission(mission_file)  # refuse a bad mission before any worker starts
    out_dir = _output_dir(args.out) if args.out else None
    jobs = args.jobs or default_jobs()
    specs = plan(
        mission_file,
        args.trials,
        conditions,
        controllers,
        args.seed,
        path_every_s=0.5 if out_dir is not None else 0.0,
        mount_error_deg=sigma,
        camera_calibration=args.camera_calibration,
        sites=args.sites,
    )
    try:
        with _cluster(args, jobs) as cluster:  # a Ray cluster's start-up is not timed
            jobs = cluster.workers if cluster is not None else jobs
            progress = Progress(sys.stderr, len(specs))
            t0 = time.perf_counter()
            trials = run_trials(specs, jobs, progress=progress, backend=cluster)
    finally:
        if tmp is not None:
            tmp.cleanup()
    wall = time.perf_counter() - t0
    groups = [summarise(ts) for ts in group_trials(trials).values()]
    doc = to_json(
        args.trials,
        groups,
        mission=mission.name,
        mission_file=str(args.mission),
        layout={
            "rails": mission.layout.rails,
            "rail_length_m": mission.layout.rail_length_m,
        },
        seed=args.seed,
        conditions=conditions,
        controllers=controllers,
        jobs=jobs,
        wall_time_s=round(wall, 2),
        camera_calibration=args.camera_calibration,
        mount_error_deg=sigma,
        sites=args.sites,
    )
    site_rows = None
    if args.sites == "random":
        from gh_bt.evaluation.site_report import site_ranges

        site_rows = site_ranges(trials)
        doc["site_ranges"] = site_rows
    if out_dir is not None:
        _write_outputs(out_dir, trials, groups, doc, mission)
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"gh-bt eval: {mission.summary_line()}")
        print(_runs_line(args, len(specs), jobs, wall))
        print(
            f"camera mount yaw error as built: N(0, {sigma:g} deg); calibrated on a rail before "
            f"the mission: {args.camera_calibration}"
        )
        print()
        print(format_tables(groups))
        print()
        print(format_checks(doc["checks"]))
        if site_rows is not None:
            from gh_bt.evaluation.site_report import format_site_ranges

            print()
            print(format_site_ranges(site_rows))
        failed = [t for t in trials if t.status != "success"]
        if failed:
            print()
            print(f"{len(failed)} run(s) did not complete:")
            for t in failed[:20]:
                print(f"  {t.condition}/{t.controller} #{t.index}: {t.status}: {t.reason}")
        if out_dir is not None:
            print(f"\nwrote {out_dir}/trials.csv, results.json and eval_*.png")
    return 0


def cmd_eval_faults(args: argparse.Namespace) -> int:
    """``gh-bt eval --faults ...``: fault-injection trials (:mod:`gh_bt.evaluation.faults`)."""

    from gh_bt.evaluation.faults import (
        fault_report,
        format_fault_report,
        plan_fault_trials,
        run_fault_trial,
    )
    from gh_bt.evaluation.metrics import group_trials, summarise
    from gh_bt.evaluation.parallel import Progress, default_jobs, run_trials
    from gh_bt.evaluation.report import to_json
    from gh_bt.sim.faults import parse_kinds
    from gh_bt.trees import load_mission

    kinds = parse_kinds(args.faults)
    conditions, controllers = _groups_and_counts(args)
    if getattr(args, "rails", 0) or getattr(args, "rail_length", 0.0):
        raise ConfigError("--rails/--rail-length do not apply with --faults", _CLI)
    mission_file = FAULT_MISSION_NAME if args.mission == DEFAULT_MISSION else args.mission
    mission_file = _check_mission_file(mission_file)
    mission = load_mission(mission_file)
    jobs = args.jobs or default_jobs()
    per_trial = getattr(args, "faults_per_trial", 1)
    if not 1 <= per_trial <= len(kinds):
        raise ConfigError(
            f"--faults-per-trial must be within 1..{len(kinds)} (the kinds --faults gives), "
            f"got {per_trial}",
            _CLI,
        )
    specs = plan_fault_trials(
        mission_file, args.trials, conditions, controllers, args.seed, kinds, per_trial
    )
    with _cluster(args, jobs) as cluster:  # a Ray cluster's start-up is not timed
        jobs = cluster.workers if cluster is not None else jobs
        t0 = time.perf_counter()
        trials = run_trials(
            specs,
            jobs,
            progress=Progress(sys.stderr, len(specs)),
            trial_fn=run_fault_trial,
            backend=cluster,
        )
    wall = time.perf_counter() - t0
    groups = [summarise(ts) for ts in group_trials(trials).values()]
    rep = fault_report(trials, kinds)  # type: ignore[arg-type]
    doc = to_json(
        args.trials,
        groups,
        mission=mission.name,
        mission_file=mission_file,
        seed=args.seed,
        conditions=conditions,
        controllers=controllers,
        jobs=jobs,
        wall_time_s=round(wall, 2),
        **rep,
    )
    if args.out:
        out = _output_dir(args.out)
        (out / "faults.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"gh-bt eval --faults: {mission.summary_line()}")
        print(_runs_line(args, len(specs), jobs, wall))
        print()
        print(format_fault_report(rep))
        if rep["not_survived"]:
            print("\nnot survived:")
            for t in rep["not_survived"][:20]:
                print(f"  {t['group']} #{t['trial']} {t['fault']}: {t['status']}: {t['reason']}")
    return 0 if rep["every_fault_survived"] else 1


def _write_outputs(out: Path, trials: Any, groups: Any, doc: dict[str, Any], mission: Any) -> None:
    from gh_bt.evaluation.plots import bar_chart, path_plot
    from gh_bt.evaluation.report import write_csv
    from gh_bt.evaluation.thesis import MEASURES
    from gh_bt.robots import sim_world

    write_csv(out / "trials.csv", trials)
    (out / "results.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    for m in MEASURES:
        bar_chart(m.key, groups, out / f"eval_{m.key}.png")
    path_plot(trials, sim_world(mission), out / "eval_paths.png")
