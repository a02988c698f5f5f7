"""``gh-bt eval --sites random``: each trial's site drawn from its seed over the accepted
ranges, the robot built for it, the site surveyed at commissioning, and the figures per range."""

from __future__ import annotations

import json

import pytest

from gh_bt.cli import main
from gh_bt.evaluation.metrics import RailSample, TrialResult
from gh_bt.evaluation.runner import run_trial
from gh_bt.evaluation.site_report import format_site_ranges, site_ranges
from gh_bt.evaluation.trials import plan, random_site
from gh_bt.geometry import DIAMETER_RANGE_M, GAUGE_RANGE_M, HEIGHT_MAX_M
from tests.evaluation.test_sim_trials import SHORT_MISSION as SIM_TRIALS_MISSION

#: the one-rail mission of the simulator trials, driven by the PID
SHORT_MISSION = SIM_TRIALS_MISSION.replace("controller: bangbang", "controller: pid")


def test_random_sites_cover_the_ranges_and_depend_only_on_seed_and_index() -> None:
    sites = [random_site(11, i) for i in range(200)]
    for s in sites:
        assert GAUGE_RANGE_M[0] <= s.gauge_m <= GAUGE_RANGE_M[1]
        assert DIAMETER_RANGE_M[0] <= s.pipe_diameter_m <= DIAMETER_RANGE_M[1]
        assert s.pipe_diameter_m / 2 <= s.pipe_height_m <= HEIGHT_MAX_M
    gauges = sorted(s.gauge_m for s in sites)
    assert gauges[0] < 0.43 and gauges[-1] > 0.67  # spread over the whole range
    assert random_site(11, 5) == sites[5] and random_site(12, 5) != sites[5]
    specs = plan("m.yaml", 3, ["day", "night"], ["pid", "bangbang"], 11, sites="random")
    assert {s.site for s in specs if s.index == 2} == {sites[2]}  # paired across groups
    assert all(s.site is None for s in plan("m.yaml", 2, ["day"], ["pid"], 11))
    with pytest.raises(ValueError, match="sites must be one of"):
        plan("m.yaml", 1, ["day"], ["pid"], 1, sites="everywhere")


def _trial(gauge: float, diameter: float, height: float, y: float, ok: bool = True):
    t = TrialResult("day", "pid", 0, 0, 0.0, 0.0, status="success" if ok else "failure")
    t.site = {"gauge_m": gauge, "pipe_diameter_m": diameter, "pipe_height_m": height}
    t.survey = {**t.site, "gauge_m": gauge + 0.002, "ok": ok}
    t.rails = [RailSample(rail=0, y_entry_mm=y, entered=True, entry_attempts=1)]
    return t


def test_site_ranges_split_by_thirds_and_pool() -> None:
    trials = [
        _trial(0.45, 0.035, 0.05, 3.0),
        _trial(0.55, 0.050, 0.15, 4.0),
        _trial(0.70, 0.080, 0.30, 0.0, ok=False),
    ]
    rows = {r["sites"]: r for r in site_ranges(trials)}
    assert rows["gauge 0.40-0.50 m"]["trials"] == 1
    assert rows["gauge 0.60-0.70 m"]["trials"] == 1  # the upper bound belongs to the last third
    assert rows["centres 0.20-0.30 m"]["surveys_refused"] == 1
    pooled = rows["all sites"]
    assert (pooled["trials"], pooled["missions_completed"], pooled["entries"]) == (3, 2, 3)
    assert pooled["y_rmse_mm"] == pytest.approx(((9 + 16 + 0) / 3) ** 0.5, abs=1e-4)
    assert pooled["survey_max_error_mm"] == pytest.approx(2.0)
    text = format_site_ranges(site_ranges(trials))
    assert "all sites" in text and "pipes 63-80 mm" in text


def test_a_trial_on_a_random_site_is_surveyed_and_runs_on_it(tmp_path) -> None:
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_MISSION)
    (spec,) = plan(str(path), 1, ["night"], ["pid"], 3, sites="random")
    result = run_trial(spec)
    assert result.status == "success", result.reason
    assert result.site == spec.site.as_dict()
    assert result.survey["ok"] is True
    for key, true in result.site.items():
        assert abs(result.survey[key] - true) <= 0.003, key
    assert result.entries == 1 and result.derailments == 0 and result.rail_end_contacts == 0
    assert abs(result.rails[0].y_entry_mm) <= 10.0
    row = result.to_rows()[0]
    assert row["site_gauge_m"] == spec.site.gauge_m and "surveyed_gauge_m" in row


def test_eval_json_has_the_site_ranges(tmp_path, capsys) -> None:
    path = tmp_path / "short.yaml"
    path.write_text(SHORT_MISSION)
    rc = main(["eval", "--mission", str(path), "--sites", "random", "--trials", "1",
               "--conditions", "day", "--controllers", "pid", "--jobs", "1", "--seed", "5",
               "--json"])  # fmt: skip
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["sites"] == "random"
    pooled = [r for r in doc["site_ranges"] if r["sites"] == "all sites"]
    assert len(pooled) == 1 and pooled[0]["trials"] == 1
