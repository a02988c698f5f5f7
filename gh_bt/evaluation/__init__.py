"""Evaluation against the thesis: randomized simulator trials measured from ground truth.

Public API::

    from gh_bt.evaluation import plan, run_trials, summarise, group_trials, to_json
    specs = plan("missions/thesis.yaml", trials=30, conditions=["day", "night"],
                 controllers=["pid", "bangbang"], seed=0)
    results = run_trials(specs, jobs=None)              # all cores; same numbers for any jobs
    groups = [summarise(ts) for ts in group_trials(results).values()]
    doc = to_json(30, groups)                           # the ``gh-bt eval --json`` object

See docs/evaluation.md for what is measured and how.
"""

from gh_bt.evaluation.metrics import (
    GroupResult,
    RailSample,
    TrialResult,
    group_trials,
    max_abs,
    rmse,
    summarise,
)
from gh_bt.evaluation.report import checks, format_tables, to_json
from gh_bt.evaluation.trials import TrialSpec, plan, sim_seed, start_pose

__all__ = [
    "GroupResult",
    "RailSample",
    "TrialResult",
    "TrialSpec",
    "checks",
    "format_tables",
    "group_trials",
    "max_abs",
    "plan",
    "rmse",
    "sim_seed",
    "start_pose",
    "summarise",
    "to_json",
]
