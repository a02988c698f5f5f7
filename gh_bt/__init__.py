"""gh-bt: behaviour-tree mission executive and control toolbox for pipe-rail greenhouse robots.

The public API, for scripts, notebooks and launch files (docs/api.md has a worked example)::

    import gh_bt

    mission = gh_bt.load_mission("missions/single_rail.yaml")      # MissionError on any fault
    robot = gh_bt.build_robot(gh_bt.RobotOptions("sim", mission=mission, seed=7))
    summary = gh_bt.run_mission(mission, robot, observers=gh_bt.RunTruth.of(robot))
    print(summary.status, summary.to_dict()["rails"])

================================  ==========================================================
name                              what it is
================================  ==========================================================
``load_mission``, ``loads_mission``  read and validate a mission file or text (``Mission``)
``RobotOptions``, ``build_robot``    build a robot: ``sim`` (the simulator) or ``hardware``
``run_mission``, ``Executive``       run a mission; ``RunSummary`` is what a run returns
``TickObserver``                     hook your own code onto every tick (logs, live views)
``RunTruth``                         adds the simulator's ground truth to a run's summary
``RailPerception``, ``RailGeometry`` depth perception, on the site's rail geometry
``CameraModel``, ``RobotDescription`` the camera and robot files
``axis_plants``, ``tune_axis``       python-control models of the correction loops; PID tuning
``testing``                          the tick-level test kit (``gh_bt.testing``)
``GhBtError``                        the base of every error gh-bt raises for bad input
================================  ==========================================================

Names are imported when first used, so ``import gh_bt`` is cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> the module that defines it
_API: dict[str, str] = {
    "GhBtError": "gh_bt.errors",
    "load_mission": "gh_bt.trees",
    "loads_mission": "gh_bt.trees",
    "Mission": "gh_bt.trees",
    "RobotOptions": "gh_bt.robots",
    "build_robot": "gh_bt.robots",
    "Executive": "gh_bt.executive",
    "run_mission": "gh_bt.executive",
    "RunSummary": "gh_bt.executive",
    "TickObserver": "gh_bt.executive",
    "RunTruth": "gh_bt.evaluation.observer",
    "RailPerception": "gh_bt.perception",
    "PerceptionParams": "gh_bt.perception",
    "RailGeometry": "gh_bt.geometry",
    "load_rail_geometry": "gh_bt.geometry",
    "CameraModel": "gh_bt.camera",
    "RobotDescription": "gh_bt.description",
    "axis_plants": "gh_bt.control.plants",
    "tune_axis": "gh_bt.control.tuning",
}

__all__ = [
    "__version__",
    "testing",
    "CameraModel",
    "Executive",
    "GhBtError",
    "Mission",
    "PerceptionParams",
    "RailGeometry",
    "RailPerception",
    "RobotDescription",
    "RobotOptions",
    "RunSummary",
    "RunTruth",
    "TickObserver",
    "axis_plants",
    "build_robot",
    "load_mission",
    "load_rail_geometry",
    "loads_mission",
    "run_mission",
    "tune_axis",
]

if TYPE_CHECKING:
    from gh_bt import testing
    from gh_bt.camera import CameraModel
    from gh_bt.control.plants import axis_plants
    from gh_bt.control.tuning import tune_axis
    from gh_bt.description import RobotDescription
    from gh_bt.errors import GhBtError
    from gh_bt.evaluation.observer import RunTruth
    from gh_bt.executive import Executive, RunSummary, TickObserver, run_mission
    from gh_bt.geometry import RailGeometry, load_rail_geometry
    from gh_bt.perception import PerceptionParams, RailPerception
    from gh_bt.robots import RobotOptions, build_robot
    from gh_bt.trees import Mission, load_mission, loads_mission


def __getattr__(name: str) -> Any:
    if name == "testing":
        return importlib.import_module("gh_bt.testing")
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'gh_bt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
