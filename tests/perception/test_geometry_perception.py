"""Perception on other sites' rails: told the right geometry it finds them; told a wrong one
it reports no rail and says what it saw."""

from __future__ import annotations

import dataclasses
import math

import pytest

from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry
from gh_bt.perception import PerceptionParams, RailPerception
from gh_bt.perception.geometry_check import describe
from tests.perception import scenes

CAM = scenes.CAMERA


def test_params_read_the_site_geometry() -> None:
    p = PerceptionParams()
    assert p.geometry == THESIS_RAIL_GEOMETRY
    assert (p.gauge_m, p.pipe_diameter_m, p.pipe_height_m) == (0.55, 0.051, 0.10)
    site = RailGeometry(0.62, 0.045, 0.18)
    q = PerceptionParams.for_site(site, max_lateral_m=0.5)
    assert (q.gauge_m, q.pipe_radius_m, q.pipe_height_m, q.max_lateral_m) == (
        0.62,
        0.0225,
        0.18,
        0.5,
    )
    assert p.with_geometry(THESIS_RAIL_GEOMETRY) is p
    # the canopy band and the open-floor check keep clear of wide, thick pipes only
    assert (p.canopy_inner_m, p.floor_check_lat_m) == (0.32, 0.45)
    wide = PerceptionParams.for_site(RailGeometry(0.70, 0.080, 0.10))
    assert wide.canopy_inner_m == pytest.approx(0.35 + 0.04 + 0.015)
    assert wide.floor_check_lat_m == pytest.approx(0.35 + 0.04 + 0.145)


def test_rail_perception_takes_one_geometry() -> None:
    site = RailGeometry(0.60, 0.05, 0.12)
    rp = RailPerception(CAM, PerceptionParams(max_lateral_m=0.5), geometry=site)
    assert rp.params.geometry == site and rp.params.max_lateral_m == 0.5
    assert RailPerception(CAM).params.geometry == THESIS_RAIL_GEOMETRY


@pytest.mark.parametrize(
    ("site", "lateral", "yaw", "condition"),
    [
        (RailGeometry(0.40, 0.051, 0.10), 0.06, 2.0, "night"),
        (RailGeometry(0.70, 0.051, 0.10), -0.08, -2.5, "day"),
        (RailGeometry(0.55, 0.051, 0.05), 0.04, -1.5, "day"),
        (RailGeometry(0.55, 0.051, 0.30), -0.05, 3.0, "night"),
        (RailGeometry(0.40, 0.030, 0.30), 0.02, 1.0, "night"),
        (RailGeometry(0.70, 0.080, 0.05), -0.03, -1.0, "night"),
    ],
)  # fmt: skip
def test_extreme_geometries_are_measured(site, lateral, yaw, condition) -> None:
    f, gt = scenes.site_frame(site, lateral, yaw, 0.8, condition, seed=2)
    m = RailPerception(CAM, geometry=site).measure(f)
    assert m.rail_found, m.reason
    assert abs(m.lateral_offset_m - gt.lateral_offset_m) < 0.006
    assert abs(math.degrees(m.yaw_rad - gt.yaw_rad)) < 0.15
    assert m.boundary_distance_m is not None, m.reason
    assert abs(m.boundary_distance_m - gt.boundary_distance_m) < 0.02


def test_wrong_gauge_is_no_rail_with_what_was_seen() -> None:
    """0.60 m pipes, the site file says 0.55 m (the thesis's)."""

    f, gt = scenes.site_frame(RailGeometry(0.60, 0.051, 0.10), 0.04, 1.5, 0.8, "night", seed=1)
    m = RailPerception(CAM).measure(f)
    assert not m.rail_found and m.lateral_offset_m is None
    assert "a pipe pair 0.60 m apart, the site file says 0.55 m: run gh-bt survey" in m.reason


def test_wrong_height_is_no_rail_with_what_was_seen() -> None:
    f, _ = scenes.site_frame(RailGeometry(0.55, 0.051, 0.16), -0.03, -1.0, 0.8, "night", seed=1)
    m = RailPerception(CAM).measure(f)
    assert not m.rail_found
    assert "pipe centres 0.16 m above the floor, the site file says 0.10 m" in m.reason
    assert m.reason.endswith("run gh-bt survey")


@pytest.mark.parametrize("dg", [-0.02, 0.02])
def test_a_wrong_gauge_never_gives_a_confident_wrong_offset(dg) -> None:
    site = RailGeometry(0.55 + dg, 0.051, 0.10)
    for seed, (lat, yaw) in enumerate([(0.05, 2.0), (-0.06, -3.0)]):
        f, gt = scenes.site_frame(site, lat, yaw, 1.0, "day", seed=seed)
        m = RailPerception(CAM).measure(f)
        assert not m.rail_found or abs(m.lateral_offset_m - gt.lateral_offset_m) < 0.010
        assert not m.rail_found, "a rail 2 cm wider or narrower than the site's is not reported"


# frames of the site evaluation (benchmarks/eval_sites.py --wrong) that see the rail far away,
# turned: their offset moves centimetres with a geometry a few millimetres off, while the first
# free step from the wrong fit hardly moves (the geometry check measures those until settled)
HARD_WRONG = [
    (THESIS_RAIL_GEOMETRY, 7, 6, "gauge_m", -0.005),  # was reported 16.4 mm off
    (THESIS_RAIL_GEOMETRY, 7, 6, "gauge_m", +0.005),  # 10.8 mm
    (RailGeometry(0.50, 0.045, 0.20), 1007, 0, "gauge_m", +0.010),  # 10.5 mm
    (RailGeometry(0.50, 0.045, 0.20), 1007, 0, "pipe_diameter_m", -0.010),  # 10.7 mm
]


@pytest.mark.parametrize(("site", "seed", "index", "field", "error"), HARD_WRONG)
def test_a_wrong_geometry_on_a_far_view_is_never_reported_10_mm_off(
    site, seed, index, field, error
) -> None:
    from gh_bt.evaluation.sites import site_samples

    sample = site_samples(site, index + 1, 0, seed)[index]
    told = dataclasses.replace(site, **{field: getattr(site, field) + error})
    right = RailPerception(sample.frame.camera, geometry=site).measure(sample.frame)
    assert right.rail_found  # told the right geometry it finds the rail
    m = RailPerception(sample.frame.camera, geometry=told).measure(sample.frame)
    if m.rail_found:
        assert abs(m.lateral_offset_m - sample.truth.lateral_offset_m) <= 0.010
    else:
        assert m.reason


def test_reason_wording() -> None:
    site = THESIS_RAIL_GEOMETRY
    wide = dataclasses.replace(site, gauge_m=0.6012)
    assert describe(wide, site, "gauge") == (
        "a pipe pair 0.60 m apart, the site file says 0.55 m: run gh-bt survey"
    )
    near = dataclasses.replace(site, gauge_m=0.5561)
    assert describe(near, site, "gauge").startswith(
        "a pipe pair 0.556 m apart, the site file says 0.550 m"
    )
    thin = dataclasses.replace(site, pipe_diameter_m=0.0448)
    assert describe(thin, site, "diameter").startswith(
        "pipes 45 mm across, the site file says 51 mm"
    )
    with pytest.raises(ValueError):
        describe(site, site, "colour")


def _fitted(rp: RailPerception, f):
    """The accepted pair's pixels and fit (as perception made them)."""

    import gh_bt.perception.rail_perception as rpm

    seen = []
    orig = rpm.fit_pair_rays

    def spy(pix, guess, p, **kw):
        fit = orig(pix, guess, p, **kw)
        seen.append((pix, fit))
        return fit

    rpm.fit_pair_rays = spy
    try:
        rp.measure(f)
    finally:
        rpm.fit_pair_rays = orig
    return seen[0]


def test_free_geometry_fit_measures_the_frame_from_a_near_start() -> None:
    from gh_bt.perception.geometry_fit import fit_pair_geometry

    truth = RailGeometry(0.562, 0.048, 0.11)
    f, _ = scenes.site_frame(truth, 0.02, 1.0, 0.6, "night", seed=3)
    rp = RailPerception(CAM)  # told the thesis's rail: 12 mm narrower, 3 mm thicker, 1 cm low
    pix, fit = _fitted(rp, f)
    step = fit.free_step()
    assert step.gauge > 0.004  # the fit's last evaluation already points the right way
    seen = fit_pair_geometry(pix, fit, rp.params)
    g = seen.geometry
    assert abs(g.gauge_m - truth.gauge_m) < 0.002
    assert abs(g.pipe_diameter_m - truth.pipe_diameter_m) < 0.003
    assert abs(g.pipe_height_m - truth.pipe_height_m) < 0.003
    assert all(0.0 < sd < 0.003 for sd in seen.std_m)


def test_free_step_is_small_on_the_right_geometry_and_the_free_fit_agrees() -> None:
    from gh_bt.perception.geometry_check import disagreement
    from gh_bt.perception.geometry_fit import fit_pair_geometry

    f, gt = scenes.site_frame(THESIS_RAIL_GEOMETRY, -0.03, -1.0, 0.6, "night", seed=4)
    rp = RailPerception(CAM)
    pix, fit = _fitted(rp, f)
    st = fit.free_step()
    assert abs(st.gauge) < 0.0015 and abs(st.diameter) < 0.002 and abs(st.height) < 0.002
    # the cheap check may ask again (its thresholds lie low); the free fit then agrees
    assert disagreement(fit_pair_geometry(pix, fit, rp.params), fit, rp.params) == ""
    m = rp.measure(f)
    assert m.rail_found and abs(m.lateral_offset_m - gt.lateral_offset_m) < 0.005
