"""Trial plans: seeds from SeedSequence, paired arrivals, independence of the plan's size."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gh_bt.evaluation.parallel import run_trials
from gh_bt.evaluation.trials import (
    MAX_OFFSET_M,
    MAX_YAW_DEG,
    calibrates,
    calibration_seed,
    mount_yaw_error,
    plan,
    sim_seed,
    start_pose,
)
from tests.evaluation.spec_echo import broken_trial, echo_trial


def test_seeds_differ_by_condition_controller_and_index_and_are_stable():
    seeds = {
        sim_seed(0, c, k, i)
        for c in ("day", "night")
        for k in ("pid", "bangbang")
        for i in range(5)
    }
    assert len(seeds) == 20
    assert sim_seed(0, "day", "pid", 3) == sim_seed(0, "day", "pid", 3)
    assert sim_seed(1, "day", "pid", 3) != sim_seed(0, "day", "pid", 3)
    # a given seed means the same trials on every machine and in every release
    assert sim_seed(0, "night", "pid", 0) == 3279621623075517175
    assert start_pose(0, 0) == (-0.07040926829609517, -2.392946543145884)


def test_the_same_index_starts_from_the_same_pose_for_every_controller_and_condition():
    specs = plan("m.yaml", 4, ["day", "night"], ["pid", "bangbang"], seed=11)
    assert len(specs) == 16
    by_index: dict[int, set[tuple[float, float]]] = {}
    for s in specs:
        by_index.setdefault(s.index, set()).add((s.start_offset_m, s.start_yaw_deg))
    assert all(len(v) == 1 for v in by_index.values())
    assert len({next(iter(v)) for v in by_index.values()}) == 4


def test_a_trial_does_not_depend_on_how_many_trials_are_planned():
    small = plan("m.yaml", 3, ["night"], ["pid"], seed=5)
    large = plan("m.yaml", 10, ["day", "night"], ["bangbang", "pid"], seed=5)
    match = {(s.condition, s.controller, s.index): s for s in large}
    for s in small:
        assert match[(s.condition, s.controller, s.index)] == s


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10_000))
def test_arrivals_stay_within_the_real_arrival_envelope(seed, index):
    offset, yaw = start_pose(seed, index)
    assert abs(offset) <= MAX_OFFSET_M
    assert abs(yaw) <= MAX_YAW_DEG


def test_results_come_back_in_plan_order_whatever_the_number_of_jobs():
    specs = plan("m.yaml", 3, ["day", "night"], ["pid", "bangbang"], seed=2)
    one = run_trials(specs, 1, trial_fn=echo_trial)
    two = run_trials(specs, 2, trial_fn=echo_trial)
    assert [(t.condition, t.controller, t.index, t.seed) for t in one] == [
        (s.condition, s.controller, s.index, s.seed) for s in specs
    ]
    assert [t.to_rows() for t in one] == [t.to_rows() for t in two]


def test_a_trial_that_raises_is_reported_as_an_error_and_the_others_still_run():
    specs = plan("m.yaml", 4, ["night"], ["pid"], seed=2)
    out = run_trials(specs, 2, trial_fn=broken_trial)
    assert [t.status for t in out] == ["success", "error", "success", "error"]
    assert out[1].reason == "RuntimeError: no robot for trial 1"


def test_the_same_index_is_the_same_robot_for_every_controller_and_condition():
    specs = plan("m.yaml", 5, ["day", "night"], ["pid", "bangbang"], seed=11)
    by_index: dict[int, set[float]] = {}
    for s in specs:
        by_index.setdefault(s.index, set()).add(s.mount_yaw_error_deg)
    assert all(len(v) == 1 for v in by_index.values())
    errors = [next(iter(by_index[i])) for i in range(5)]
    assert len(set(errors)) == 5 and all(abs(e) < 5.0 for e in errors)
    assert errors[0] == mount_yaw_error(11, 0)
    # its own stream: neither the arrival nor the simulator seed
    assert mount_yaw_error(11, 0) != mount_yaw_error(12, 0)
    assert mount_yaw_error(11, 0, 2.0) == pytest.approx(2 * mount_yaw_error(11, 0))
    off = plan("m.yaml", 5, ["day"], ["pid"], seed=11, mount_error_deg=0.0)
    assert {s.mount_yaw_error_deg for s in off} == {0.0}
    same = plan("m.yaml", 5, ["day"], ["pid"], seed=11)
    assert [(s.start_offset_m, s.seed) for s in off] == [(s.start_offset_m, s.seed) for s in same]


def test_the_as_built_mount_error_has_the_given_sigma():
    import numpy as np

    errors = np.array([mount_yaw_error(3, i) for i in range(2000)])
    assert errors.std() == pytest.approx(1.0, rel=0.06)


def test_only_the_named_controllers_are_calibrated_with_a_shared_calibration_seed():
    default = plan("m.yaml", 2, ["day", "night"], ["pid", "bangbang"], seed=4)
    assert {(s.controller, s.calibrate_camera) for s in default} == {
        ("pid", True),
        ("bangbang", False),
    }
    every = plan("m.yaml", 2, ["day"], ["pid", "bangbang"], seed=4, camera_calibration="all")
    assert all(s.calibrate_camera for s in every)
    none = plan("m.yaml", 2, ["day"], ["pid", "bangbang"], seed=4, camera_calibration="none")
    assert not any(s.calibrate_camera for s in none)
    # the calibration of trial i is the same for both controllers, different per condition
    assert {s.calibration_seed for s in every if s.index == 0} == {calibration_seed(4, "day", 0)}
    assert calibration_seed(4, "day", 0) != calibration_seed(4, "night", 0)
    assert calibration_seed(4, "day", 0) != sim_seed(4, "day", "pid", 0)
    assert calibrates("bangbang", "all") and not calibrates("bangbang", "pid")
    with pytest.raises(ValueError):
        plan("m.yaml", 1, ["day"], ["pid"], seed=4, camera_calibration="some")
