"""The mission executive: the tick loop, the safety governor, frame checks, the run's records.

* :mod:`gh_bt.executive.loop` -- :class:`Executive` (one tick, the run) and :func:`run_mission`;
* :mod:`gh_bt.executive.governor` -- the safety governor and the one staleness rule;
* :mod:`gh_bt.executive.corrector` -- the thesis's X-Y-Yaw Correction node: correction requests
  answered from depth frames;
* :mod:`gh_bt.executive.frames` -- which depth frames perception may use;
* :mod:`gh_bt.executive.record` -- the rail records and the run summary;
* :mod:`gh_bt.executive.observer` -- the tick observers' hooks and the :class:`Tick` they get;
* :mod:`gh_bt.executive.log` -- the JSON-lines log, a tick observer.
"""

from gh_bt.executive.corrector import Perception
from gh_bt.executive.governor import Decision, Governor, GovernorLimits, stale_inputs
from gh_bt.executive.log import JsonLog, LogObserver
from gh_bt.executive.loop import Executive, run_mission
from gh_bt.executive.observer import Tick, TickObserver
from gh_bt.executive.record import RailRecord, RunSummary

__all__ = [
    "Decision",
    "Executive",
    "Governor",
    "GovernorLimits",
    "JsonLog",
    "LogObserver",
    "Perception",
    "RailRecord",
    "RunSummary",
    "Tick",
    "TickObserver",
    "run_mission",
    "stale_inputs",
]
