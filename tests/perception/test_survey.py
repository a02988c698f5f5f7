"""The survey: a site's rail geometry from depth frames, with no prior on it."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from gh_bt.geometry import RailGeometry
from gh_bt.messages import DepthFrame
from gh_bt.perception import RailPerception
from gh_bt.perception.survey import MAX_SPREAD_MM, survey, survey_frame, survey_frame_why
from tests.perception import scenes

CAM = scenes.CAMERA
SITE = RailGeometry(0.47, 0.040, 0.17)
OTHER = RailGeometry(0.53, 0.040, 0.17)
#: where the robot stands to survey: in front of a rail, the edge about 0.6 m ahead of the camera
POSES = [(0.02, 1.0, 0.55, "night"), (-0.025, -1.5, 0.65, "day"), (0.0, 0.5, 0.6, "night")]


@lru_cache(maxsize=8)
def frames(site: RailGeometry) -> tuple[DepthFrame, ...]:
    return tuple(
        scenes.site_frame(site, lat, yaw, ahead, cond, seed=i)[0]
        for i, (lat, yaw, ahead, cond) in enumerate(POSES)
    )


@lru_cache(maxsize=1)
def no_rail_frame() -> DepthFrame:
    """Beside the outermost rail, looking at the canopy: no pipe in view."""

    world = scenes.site_world(SITE)
    pose = scenes.pose_for(2.5, 0.0, 0.8, rail=3, world=world)
    return scenes.frame(pose, "night", 5, CAM, world)[0]


def test_survey_measures_the_site_within_3_mm() -> None:
    res = survey(frames(SITE), CAM)
    assert res.ok, res.reason
    assert (res.frames_used, res.frames_total) == (3, 3)
    g = res.geometry
    assert abs(g.gauge_m - SITE.gauge_m) < 0.003
    assert abs(g.pipe_diameter_m - SITE.pipe_diameter_m) < 0.003
    assert abs(g.pipe_height_m - SITE.pipe_height_m) < 0.003
    assert all(0.0 <= v <= MAX_SPREAD_MM for v in res.spread_mm.values())
    doc = res.to_dict()
    assert set(doc) >= {
        "gauge_m", "pipe_diameter_m", "pipe_height_m", "frames_used", "frames_total", "spread_mm"
    }  # fmt: skip
    assert set(doc["spread_mm"]) == {"gauge_m", "pipe_diameter_m", "pipe_height_m"}


def test_one_frame_and_where_the_rail_is() -> None:
    f = frames(SITE)[0]
    sf = survey_frame(f, CAM, RailPerception(CAM))
    assert sf is not None
    lat, yaw = POSES[0][0], POSES[0][1]
    assert abs(sf.lateral_offset_m - lat) < 0.01
    assert abs(np.degrees(sf.yaw_rad) - yaw) < 0.3
    assert survey_frame(f) is not None  # builds its own perception


def test_refuses_when_fewer_than_half_the_frames_show_a_rail() -> None:
    res = survey([frames(SITE)[0], no_rail_frame(), no_rail_frame()], CAM)
    assert not res.ok
    assert (res.frames_used, res.frames_total) == (1, 3)
    assert res.reason.startswith("only 1 of 3 frames show a rail pair")
    assert res.geometry is not None  # what was seen is still reported
    _, why = survey_frame_why(no_rail_frame(), CAM)
    assert why


def test_refuses_when_the_frames_disagree_by_more_than_5_mm() -> None:
    res = survey(list(frames(SITE)[:2]) + list(frames(OTHER)[:2]), CAM)
    assert not res.ok
    assert res.frames_used == 4
    assert res.reason.startswith("the frames disagree: gauge spread")
    assert res.spread_mm["gauge_m"] > MAX_SPREAD_MM


def test_no_frames_and_bad_frames() -> None:
    assert not survey([], CAM).ok
    blank = DepthFrame(np.zeros((CAM.height, CAM.width), np.uint16), CAM, 0.0, 0)
    res = survey([blank], CAM)
    assert not res.ok and res.frames_used == 0 and res.geometry is None
    from gh_bt.errors import ImageError

    with pytest.raises(ImageError):
        survey_frame(DepthFrame(np.zeros((10, 10), np.uint16), CAM, 0.0, 0), CAM)
