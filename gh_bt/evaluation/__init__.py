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

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> the module that defines it (imported when first used, so that importing one
#: evaluation module, such as the command line's options, does not import them all)
_API: dict[str, str] = {
    **dict.fromkeys(
        (
            "GroupResult",
            "RailSample",
            "TrialResult",
            "group_trials",
            "max_abs",
            "rmse",
            "summarise",
        ),
        "gh_bt.evaluation.metrics",
    ),
    **dict.fromkeys(("checks", "format_tables", "to_json"), "gh_bt.evaluation.report"),
    **dict.fromkeys(("TrialSpec", "plan", "sim_seed", "start_pose"), "gh_bt.evaluation.trials"),
}

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'gh_bt.evaluation' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
