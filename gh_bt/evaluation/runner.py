"""Runs trials: one mission from one randomized arrival in the simulator, measured from truth.

``run_trial(spec)`` is a pure function of its :class:`~gh_bt.evaluation.trials.TrialSpec`: the
simulator is seeded from the spec, so a trial gives the same numbers in any process, in any
order. A trial whose spec says ``calibrate_camera`` is *commissioned* first: its camera is
calibrated on rail 0 (:func:`commission_camera`, a separate simulated robot with the same mount
error) and the mission's robot believes the calibrated camera. Every kind of trial (these, the
fault trials of :mod:`gh_bt.evaluation.faults`) runs through one pipeline, :func:`run_in_sim`,
and starts its result with :func:`trial_result`.

:func:`gh_bt.evaluation.parallel.run_trials` runs many trials in worker processes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable
from typing import Any, TypeVar

from gh_bt.evaluation.metrics import TrialResult, rail_change_time
from gh_bt.evaluation.observer import RunTruth, TruthObserver
from gh_bt.evaluation.trials import TrialSpec
from gh_bt.sim.mount import MountError
from gh_bt.sim.pose import Pose2D

__all__ = [
    "CALIBRATION_FRAMES",
    "CALIBRATION_MIN_RAIL_M",
    "CALIBRATION_RAIL_X_M",
    "TrialModel",
    "arrival_pose",
    "commission_camera",
    "make_robot",
    "run_in_sim",
    "run_trial",
    "site_mission",
    "survey_site",
    "trial_result",
]


R = TypeVar("R", bound=TrialResult)


def arrival_pose(world: Any, standoff_m: float, offset_m: float, yaw_deg: float) -> Pose2D:
    """The start pose in front of rail 0: origin ``standoff_m`` before the aisle edge, rail 0's
    centreline ``offset_m`` to the left of the robot origin (along the robot's y axis), turned
    ``yaw_deg`` (deg, +CCW)."""

    yaw = math.radians(yaw_deg)
    y = world.rail_centre_y(0) - offset_m * math.cos(yaw)
    return Pose2D(world.edge_x_m - standoff_m, y, yaw)


class TrialModel:
    """Changes to the simulated robot for one trial; the default changes nothing.

    What-if experiments (:mod:`gh_bt.evaluation.calibration`) and fault injection subclass it:
    ``world`` and ``description`` may return changed copies, ``mount_error`` the camera's true
    mount error (relative to the description's camera; it is given the trial's as-built one),
    ``wrap`` may put a layer between the executive and the simulator (it must keep ``world``, ``truth``, ``description``,
    ``camera`` and ``clock``), and ``patch`` is a context manager held for the whole run.
    Subclasses must be picklable (they travel to the worker processes).
    """

    name = "as built"

    def world(self, world: Any) -> Any:
        return world

    def description(self, description: Any) -> Any:
        return description

    def mount_error(self, error: MountError) -> MountError:
        return error

    def wrap(self, robot: Any) -> Any:
        return robot

    def patch(self) -> contextlib.AbstractContextManager[Any]:
        return contextlib.nullcontext()


def make_robot(
    mission: Any,
    condition: str,
    seed: int,
    start: Callable[[Any], Pose2D] | None,
    model: TrialModel | None = None,
    *,
    mount_error: MountError | None = None,
    believed: Any = None,
    min_rail_length_m: float = 0.0,
    site: Any = None,
) -> Any:
    """The simulator robot for ``mission`` (world from the mission, else from its layout),
    placed at ``start(world)`` (None: the simulator's default), with ``model``'s changes.

    ``mount_error``: the camera's true mount relative to the description's (passed through
    ``model.mount_error``); ``believed``: the camera the robot believes in (default the
    description's, e.g. a calibrated one). The simulator renders through the true camera.
    ``min_rail_length_m``: rails shorter than this are lengthened (the calibration's stand).
    ``site``: the true rail geometry (a :class:`~gh_bt.geometry.RailGeometry`) of the world,
    whatever the mission believes; the robot is built for it
    (:meth:`~gh_bt.description.RobotDescription.built_for`).
    """

    from gh_bt.description import RobotDescription
    from gh_bt.robots import RobotOptions, build_robot, sim_world

    model = model or TrialModel()
    description = RobotDescription.load(mission.robot)
    if site is not None:  # the robot bought for that greenhouse, in a world on its rail
        description = description.built_for(site)
        mission = site_mission(mission, site)
    description = model.description(description)
    world = model.world(sim_world(mission))
    if world.rail_length_m < min_rail_length_m:
        world = dataclasses.replace(world, rail_length_m=float(min_rail_length_m))
    error = model.mount_error(mount_error or MountError())
    true_mount = error.apply(description.camera.mount)
    camera = believed if believed is not None else description.camera
    robot = build_robot(
        RobotOptions(
            "sim",
            world=world,
            description=description,
            condition=condition,
            seed=seed,
            start=start(world) if start is not None else None,
            camera=camera,
            mount_error=MountError.between(camera.mount, true_mount),
        )
    )
    return model.wrap(robot)


def site_mission(mission: Any, geometry: Any, source: str = "survey") -> Any:
    """``mission`` with ``layout.rail_geometry`` replaced (``source`` says where it came from)."""

    layout = dataclasses.replace(mission.layout, rail_geometry=geometry, rail_geometry_from=source)
    return dataclasses.replace(mission, layout=layout)


#: depth frames the commissioning survey of a trial's site measures
SURVEY_FRAMES = 10


def _commissioning_robot(mission: Any, spec: TrialSpec, model: TrialModel | None) -> Any:
    """The simulated robot of trial ``spec``'s commissioning (survey, camera calibration): the
    trial's robot with its as-built mount error, ``model``'s changes and its site, on the
    calibration's simulator seed, at the simulator's start (1.5 m before rail 0, square to
    it), rails shorter than :data:`CALIBRATION_MIN_RAIL_M` lengthened (a technician picks a
    long straight rail)."""

    return make_robot(
        mission,
        spec.condition,
        spec.calibration_seed,
        None,
        model,
        mount_error=MountError(yaw_deg=spec.mount_yaw_error_deg),
        min_rail_length_m=CALIBRATION_MIN_RAIL_M,
        site=spec.site,
    )


def survey_site(mission: Any, spec: TrialSpec, model: TrialModel | None = None) -> Any:
    """Survey trial ``spec``'s site the way a technician commissions the robot in a new
    greenhouse: the commissioning robot (:func:`_commissioning_robot`, its camera not yet
    calibrated) stands 1.5 m before rail 0, square to it, and
    :func:`gh_bt.perception.survey.survey` measures :data:`SURVEY_FRAMES` of its frames;
    returns the :class:`~gh_bt.perception.survey.SurveyResult`."""

    from gh_bt.errors import DriverError
    from gh_bt.perception.capture import capture_frames
    from gh_bt.perception.survey import survey

    robot = _commissioning_robot(mission, spec, model)
    try:
        frames = capture_frames(robot, SURVEY_FRAMES, DriverError)
    finally:
        robot.close()
    return survey(frames, robot.camera)


#: depth frames measured by the commissioning calibration of a trial's camera
CALIBRATION_FRAMES = 30
#: where the commissioning calibration stands the robot: rail 0, this far in (m)
CALIBRATION_RAIL_X_M = 3.0
#: the calibration needs this much straight rail (m); a shorter test layout is lengthened for it
CALIBRATION_MIN_RAIL_M = 10.0


def commission_camera(mission: Any, spec: TrialSpec, model: TrialModel | None = None) -> Any:
    """Calibrate trial ``spec``'s camera the way a technician commissions the robot: a
    simulated robot with the trial's mount error (and ``model``'s changes) stands on rail 0,
    :data:`CALIBRATION_RAIL_X_M` in (rails shorter than :data:`CALIBRATION_MIN_RAIL_M`
    lengthened: a technician picks a long straight rail), and :func:`gh_bt.perception.extrinsics.calibrate_on_rail`
    measures :data:`CALIBRATION_FRAMES` frames; returns its
    :class:`~gh_bt.perception.extrinsics.ExtrinsicCalibration` (raises ``CalibrationError``
    when it refuses)."""

    from gh_bt.perception.extrinsics import calibrate_on_rail
    from gh_bt.perception.rail_perception import RailPerception

    robot = _commissioning_robot(mission, spec, model)
    try:
        robot.place_on_rail(0, CALIBRATION_RAIL_X_M)
        perception = RailPerception(robot.camera, geometry=mission.layout.rail_geometry)
        return calibrate_on_rail(robot, CALIBRATION_FRAMES, perception=perception)
    finally:
        robot.close()


def trial_result(
    spec: TrialSpec,
    cls: type[R] = TrialResult,  # type: ignore[assignment]
    **fields: Any,
) -> R:
    """A ``cls`` result of trial ``spec``: its identity and arrival from the spec, then
    ``fields``."""

    return cls(
        condition=spec.condition,
        controller=spec.controller,
        index=spec.index,
        seed=spec.seed,
        start_offset_m=spec.start_offset_m,
        start_yaw_deg=spec.start_yaw_deg,
        **fields,
    )


def run_in_sim(
    spec: TrialSpec,
    mission: Any,
    model: TrialModel,
    result: TrialResult,
    *,
    mount_error: MountError | None = None,
    believed: Any = None,
    log: Any = None,
    settle_s: float = 0.0,
) -> tuple[Any, Any, TruthObserver]:
    """The pipeline of every trial: ``mission`` run on trial ``spec``'s simulated robot (from the
    spec's arrival, with ``model``'s changes, :func:`make_robot`'s ``mount_error`` and
    ``believed`` camera), watched by the truth observer; then the robot left alone ``settle_s``
    more seconds and closed. Fills ``result``'s status, reason, times, rails, rail change time
    and path; returns (the closed robot, the executive's summary, the observer) for the rest.

    ``log``: the executive's JSON-lines log (a path), for looking into one trial.
    """

    from gh_bt.executive import run_mission

    standoff = mission.params.edge_distance_m
    robot = make_robot(
        mission,
        spec.condition,
        spec.seed,
        lambda world: arrival_pose(world, standoff, spec.start_offset_m, spec.start_yaw_deg),
        model,
        mount_error=mount_error,
        believed=believed,
        site=spec.site,
    )
    observer = TruthObserver.for_robot(robot, path_every_s=spec.path_every_s)
    try:
        with model.patch():
            summary = run_mission(
                mission, robot, on_tick=observer, log=log, observers=RunTruth.of(robot)
            )
            if settle_s > 0.0:
                robot.clock.sleep_until(robot.clock.now() + settle_s)
    finally:
        robot.close()
    observer.read_events()  # events of the last tick (a run can end in the middle of one)
    result.status, result.reason = summary.status, summary.reason
    result.sim_time_s, result.wall_time_s = summary.sim_time_s, summary.wall_time_s
    result.rails = observer.samples()
    if summary.status == "success" and observer.t_start is not None:
        t0 = observer.t_start
        result.rail_change_time_s = rail_change_time(result.rails, t0, t0 + summary.sim_time_s)
    result.path = observer.path
    return robot, summary, observer


def run_trial(spec: TrialSpec, model: TrialModel | None = None) -> TrialResult:
    """Run one trial to the end and measure it (never raises for a fault in the run itself).

    ``model`` changes the simulated robot (what-if experiments); None runs it as built.
    """

    from gh_bt.trees import load_mission

    model = model or TrialModel()
    mission = load_mission(spec.mission).with_controller(spec.controller)
    as_built = MountError(yaw_deg=spec.mount_yaw_error_deg)
    site_fields: dict[str, Any] = {}
    if spec.site is not None:  # a new greenhouse: survey its rail first
        surveyed = survey_site(mission, spec, model)
        site_fields = {"site": spec.site.as_dict(), "survey": surveyed.to_dict()}
        if not surveyed.ok:
            result = trial_result(spec, mount_yaw_error_deg=as_built.yaw_deg, **site_fields)
            result.status, result.reason = "failure", f"survey refused: {surveyed.reason}"
            return result
        mission = site_mission(mission, surveyed.geometry)
    believed = None
    if spec.calibrate_camera:
        believed = commission_camera(mission, spec, model).calibrated
    result = trial_result(
        spec,
        mount_yaw_error_deg=model.mount_error(as_built).yaw_deg,
        camera_calibrated=believed is not None,
        **site_fields,
    )
    robot, summary, observer = run_in_sim(
        spec, mission, model, result, mount_error=as_built, believed=believed
    )
    residual = robot.truth.mount_error  # what the mission's robot did not know
    result.mount_yaw_residual_deg = residual.yaw_deg
    result.mount_y_residual_mm = 1000.0 * residual.y_m
    truth = summary.truth or {}
    result.derailments = int(truth.get("derailments", observer.derailments))
    result.rail_end_contacts = int(truth.get("rail_end_contacts", observer.rail_end_contacts))
    return result
