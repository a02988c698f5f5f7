"""A module-level trial function for runner tests (worker processes must be able to import it)."""

from __future__ import annotations

from gh_bt.evaluation.metrics import RailSample, TrialResult
from gh_bt.evaluation.runner import trial_result
from gh_bt.evaluation.trials import TrialSpec


def echo_trial(spec: TrialSpec) -> TrialResult:
    """A 'trial' whose numbers are a pure function of the spec."""

    t = trial_result(spec, status="success")
    t.rails = [RailSample(0, y_entry_mm=spec.start_offset_m * 100.0, x_error_mm=spec.seed % 97)]
    return t


def broken_trial(spec: TrialSpec) -> TrialResult:
    """A trial that cannot even start for odd indices."""

    if spec.index % 2:
        raise RuntimeError(f"no robot for trial {spec.index}")
    return echo_trial(spec)
