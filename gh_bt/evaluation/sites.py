"""Perception and the survey on many sites' rails: simulator frames with ground truth.

For each site (a :class:`~gh_bt.geometry.RailGeometry`), worlds are built on its rail
(:meth:`gh_bt.sim.World.with_geometry`) and rendered from the perception benchmark's four camera
mounts, by night and by day in turn:

* **survey frames**, per mount: the robot standing in front of a rail as after an X-correction
  (lateral offset within +/-3 cm, yaw within +/-2 deg, the aisle edge 1.3-1.7 m ahead of the
  robot origin). :func:`gh_bt.perception.survey.survey` measures the site's geometry from them;
  its error against the site's is the survey error.
* **perception frames**, as the perception benchmark draws them
  (:func:`gh_bt.evaluation.perception.make_samples`: lateral within +/-0.15 m, yaw +/-5 deg,
  the edge between the nearest floor in view and 2 m ahead of the camera, and frames beside the
  outermost rails that show none). Each mount's frames are measured by
  :class:`~gh_bt.perception.RailPerception` told that mount's *surveyed* geometry, and scored
  as the benchmark scores (found where both rails are in view, RMSE lateral, yaw and boundary,
  false reports on frames without rails).

``benchmarks/eval_sites.py`` prints the table; docs/perception.md has it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from gh_bt.camera import CameraModel
from gh_bt.evaluation.perception import (
    CONDITIONS,
    DEFAULT_MOUNTS,
    Sample,
    Score,
    make_samples,
    mount_camera,
    score,
)
from gh_bt.geometry import THESIS_RAIL_GEOMETRY, RailGeometry
from gh_bt.messages import DepthFrame, RailMeasurement
from gh_bt.perception.geometry_check import SURVEY_HINT
from gh_bt.perception.rail_perception import RailPerception
from gh_bt.perception.survey import QUANTITIES, SurveyResult, survey
from gh_bt.sim import DepthRenderer, Pose2D, World

__all__ = [
    "DEFAULT_SITES",
    "WRONG_GEOMETRY_ERRORS",
    "SiteResult",
    "SitesReport",
    "WrongGeometryRow",
    "evaluate_site",
    "evaluate_sites",
    "evaluate_wrong_geometry",
    "format_table",
    "format_wrong_geometry",
    "site_samples",
    "survey_frames",
]

#: The sites of the evaluation: every corner of the accepted ranges (gauge 0.40 / 0.70 m,
#: pipes 30 / 80 mm, centres 0.05 / 0.30 m), the thesis's rail and one in between.
DEFAULT_SITES: tuple[RailGeometry, ...] = (
    THESIS_RAIL_GEOMETRY,
    RailGeometry(0.50, 0.045, 0.20),
    *(RailGeometry(g, d, h) for g in (0.40, 0.70) for d in (0.030, 0.080) for h in (0.05, 0.30)),
)


def _worlds(site: RailGeometry, n_worlds: int, seed: int) -> list[World]:
    return [
        World.from_layout(4, 1.6, 30.0, "left", geometry=site, seed=seed + i)
        for i in range(n_worlds)
    ]


def survey_frames(
    site: RailGeometry,
    camera: CameraModel,
    n_frames: int = 8,
    seed: int = 7,
    n_worlds: int = 3,
) -> list[DepthFrame]:
    """Frames of the robot standing in front of a rail of ``site`` (deterministic for a seed):
    lateral offset within +/-3 cm, yaw within +/-2 deg, the aisle edge 1.3-1.7 m ahead of the
    robot origin, a random rail of a random world, night and day in turn."""

    rng = np.random.default_rng(seed)
    worlds = _worlds(site, n_worlds, 2000 + seed)
    renderers: dict[int, DepthRenderer] = {}
    out = []
    for i in range(n_frames):
        wi = int(rng.integers(n_worlds))
        world = worlds[wi]
        yaw = math.radians(float(rng.uniform(-2.0, 2.0)))
        edge = float(rng.uniform(1.3, 1.7))
        k = int(rng.integers(world.rails))
        lateral = float(rng.uniform(-0.03, 0.03))
        pose = Pose2D(
            world.edge_x_m - edge * math.cos(yaw),
            world.rail_centre_y(k) - lateral * math.cos(yaw),
            yaw,
        )
        rend = renderers.setdefault(wi, DepthRenderer(world, camera))
        depth = rend.render(pose, CONDITIONS[i % 2], rng)
        out.append(DepthFrame(depth, camera, stamp=float(i), seq=i))
    return out


def site_samples(
    site: RailGeometry,
    n_frames: int = 40,
    n_no_rail: int = 8,
    seed: int = 7,
    mounts: Sequence[tuple[float, float]] = DEFAULT_MOUNTS,
    base_camera: CameraModel | None = None,
    n_worlds: int = 3,
) -> list[Sample]:
    """Perception frames of ``site`` drawn as the perception benchmark draws them
    (:func:`gh_bt.evaluation.perception.make_samples`), on worlds built on the site's rail."""

    return make_samples(n_frames, n_no_rail, seed, mounts, base_camera, n_worlds, geometry=site)


@dataclass
class SiteResult:
    """One site: its surveys (one per mount), their errors and perception on the surveyed
    geometry (and, for reference, on the site's true geometry)."""

    site: RailGeometry
    surveys: list[SurveyResult]
    survey_error_mm: list[dict[str, float]]
    surveyed: Score
    told_truth: Score

    def worst_survey_error_mm(self) -> dict[str, float]:
        """Per quantity the largest |error| over the mounts' surveys (mm; inf if one refused)."""

        out = {}
        for q in QUANTITIES:
            errs = [abs(e[q]) for e in self.survey_error_mm]
            out[q] = max(errs) if errs else math.inf
        return out


@dataclass
class SitesReport:
    """All sites' results and the pooled scores."""

    sites: list[SiteResult] = field(default_factory=list)
    pooled: Score = field(default_factory=lambda: Score("pooled"))
    pooled_truth: Score = field(default_factory=lambda: Score("pooled, told the truth"))


def _per_camera(geometries: dict[int, RailGeometry]) -> Callable[[DepthFrame], RailMeasurement]:
    """``frame -> measurement`` with one RailPerception per camera, told that camera's
    geometry (keyed by the camera's mount height and pitch)."""

    cache: dict[int, RailPerception] = {}

    def run(frame: DepthFrame) -> RailMeasurement:
        key = id(frame.camera)
        if key not in cache:
            cache[key] = RailPerception(frame.camera, geometry=geometries[_mount_key(frame.camera)])
        return cache[key].measure(frame)

    return run


def _mount_key(camera: CameraModel) -> int:
    return hash((round(float(camera.mount.z), 4), round(float(camera.mount.pitch), 6)))


def _merge(into: Score, part: Score) -> None:
    for name in ("in_view", "found_in_view", "no_rail", "false_found", "boundary_asked"):
        setattr(into, name, getattr(into, name) + getattr(part, name))
    into.lateral_mm += part.lateral_mm
    into.yaw_deg += part.yaw_deg
    into.boundary_mm += part.boundary_mm
    into.times_s += part.times_s


def evaluate_site(
    site: RailGeometry,
    n_frames: int = 40,
    n_no_rail: int = 8,
    n_survey: int = 8,
    seed: int = 7,
    mounts: Sequence[tuple[float, float]] = DEFAULT_MOUNTS,
) -> SiteResult:
    """Survey ``site`` from each mount, then score perception on the surveyed geometry."""

    base = CameraModel()
    surveys, errors = [], []
    told: dict[int, RailGeometry] = {}
    for mi, (h, pd) in enumerate(mounts):
        cam = mount_camera(base, h, pd)
        res = survey(survey_frames(site, cam, n_survey, seed + 100 * mi), cam)
        surveys.append(res)
        got = res.geometry if res.geometry is not None else THESIS_RAIL_GEOMETRY
        errors.append({q: 1e3 * (getattr(got, q) - getattr(site, q)) for q in QUANTITIES})
        told[_mount_key(cam)] = got
    samples = site_samples(site, n_frames, n_no_rail, seed, mounts, base)
    truth = {k: site for k in told}
    return SiteResult(
        site,
        surveys,
        errors,
        score("surveyed", _per_camera(told), samples),
        score("true geometry", _per_camera(truth), samples),
    )


def evaluate_sites(
    sites: Sequence[RailGeometry] = DEFAULT_SITES,
    n_frames: int = 40,
    n_no_rail: int = 8,
    n_survey: int = 8,
    seed: int = 7,
    mounts: Sequence[tuple[float, float]] = DEFAULT_MOUNTS,
    progress: Callable[[SiteResult], None] | None = None,
) -> SitesReport:
    """:func:`evaluate_site` for every site, and the scores pooled over all of them."""

    report = SitesReport()
    for i, site in enumerate(sites):
        res = evaluate_site(site, n_frames, n_no_rail, n_survey, seed + 1000 * i, mounts)
        report.sites.append(res)
        _merge(report.pooled, res.surveyed)
        _merge(report.pooled_truth, res.told_truth)
        if progress is not None:
            progress(res)
    return report


def _fmt(v: float, spec: str) -> str:
    return "n/a" if isinstance(v, float) and not math.isfinite(v) else format(v, spec)


def format_table(report: SitesReport) -> str:
    """The report as a Markdown table: per site the worst survey error over the mounts and the
    surveys that refused, then perception on the surveyed geometry; the pooled row last."""

    head = (
        "| site: gauge / diameter / height | survey error gauge / diameter / height (worst of "
        "4 mounts) | surveys refused | in view | found | RMSE lateral | RMSE yaw | "
        "RMSE boundary | false rail reports |"
    )
    lines = [head, "|" + "---|" * 9]

    def perception_cells(sc: Score) -> str:
        s = sc.summary()
        return (
            f"{s['frames_in_view']} | {_fmt(s['found_rate'], '.3f')} | "
            f"{_fmt(s['rmse_lateral_mm'], '.2f')} mm | {_fmt(s['rmse_yaw_deg'], '.3f')} deg | "
            f"{_fmt(s['rmse_boundary_mm'], '.1f')} mm | "
            f"{s['false_rail_reports']} / {s['no_rail_frames']} |"
        )

    for r in report.sites:
        g = r.site
        w = r.worst_survey_error_mm()
        refused = sum(not s.ok for s in r.surveys)
        lines.append(
            f"| {g.gauge_m:.2f} m / {1e3 * g.pipe_diameter_m:.0f} mm / {g.pipe_height_m:.2f} m | "
            f"{w['gauge_m']:.1f} / {w['pipe_diameter_m']:.1f} / {w['pipe_height_m']:.1f} mm | "
            f"{refused} / {len(r.surveys)} | " + perception_cells(r.surveyed)
        )
    worst = {
        q: max((r.worst_survey_error_mm()[q] for r in report.sites), default=math.inf)
        for q in QUANTITIES
    }
    refused = sum(not s.ok for r in report.sites for s in r.surveys)
    total = sum(len(r.surveys) for r in report.sites)
    lines.append(
        f"| **all sites** | **{worst['gauge_m']:.1f} / {worst['pipe_diameter_m']:.1f} / "
        f"{worst['pipe_height_m']:.1f} mm** | {refused} / {total} | "
        + perception_cells(report.pooled)
    )
    t = report.pooled_truth.summary()
    lines.append(
        f"\nTold each site's true geometry instead of the surveyed one (all sites): found "
        f"{_fmt(t['found_rate'], '.3f')}, RMSE lateral {_fmt(t['rmse_lateral_mm'], '.2f')} mm, "
        f"yaw {_fmt(t['rmse_yaw_deg'], '.3f')} deg, boundary "
        f"{_fmt(t['rmse_boundary_mm'], '.1f')} mm, false reports "
        f"{t['false_rail_reports']} / {t['no_rail_frames']}."
    )
    return "\n".join(lines)


#: Errors of the site file the wrong-geometry evaluation tells perception: (what, by how
#: much, m) with what in gauge, diameter, height.
WRONG_GEOMETRY_ERRORS: tuple[tuple[str, float], ...] = (
    ("gauge", -0.05), ("gauge", -0.01), ("gauge", -0.005), ("gauge", 0.005), ("gauge", 0.01),
    ("gauge", 0.05), ("diameter", -0.01), ("diameter", 0.01), ("height", -0.03),
    ("height", 0.03), ("height", 0.06),
)  # fmt: skip


@dataclass
class WrongGeometryRow:
    """Perception told a wrong geometry on one site's rail frames.

    Attributes:
        what, error_m: which quantity of the site file is wrong and by how much (m).
        frames: rail frames; found: how many reported a rail; in_view_found: of those, the
            frames with both rails in view; worst_mm: the largest |lateral error| of a reported
            rail (mm); over_10mm: reported rails more than 10 mm off; named: frames whose reason
            names the geometry the frame shows.
    """

    what: str
    error_m: float
    frames: int = 0
    found: int = 0
    worst_mm: float = 0.0
    over_10mm: int = 0
    named: int = 0


def evaluate_wrong_geometry(
    site: RailGeometry,
    samples: Sequence[Sample],
    errors: Sequence[tuple[str, float]] = WRONG_GEOMETRY_ERRORS,
) -> list[WrongGeometryRow]:
    """Tell perception ``site`` with one quantity wrong, per entry of ``errors``, on the rail
    frames of ``samples`` (frames of ``site``), and count what it reports."""

    fields = {"gauge": "gauge_m", "diameter": "pipe_diameter_m", "height": "pipe_height_m"}
    rows = []
    for what, err in errors:
        told = dataclasses.replace(site, **{fields[what]: getattr(site, fields[what]) + err})
        run = _per_camera_all(told)
        row = WrongGeometryRow(what, err)
        for smp in samples:
            if smp.truth is None:
                continue
            m = run(smp.frame)
            row.frames += 1
            if m.rail_found and m.lateral_offset_m is not None:
                row.found += 1
                e = 1e3 * abs(m.lateral_offset_m - smp.truth.lateral_offset_m)
                row.worst_mm = max(row.worst_mm, e)
                row.over_10mm += int(e > 10.0)
            elif m.reason.endswith(SURVEY_HINT):
                row.named += 1
        rows.append(row)
    return rows


def _per_camera_all(geometry: RailGeometry) -> Callable[[DepthFrame], RailMeasurement]:
    cache: dict[int, RailPerception] = {}

    def run(frame: DepthFrame) -> RailMeasurement:
        key = id(frame.camera)
        if key not in cache:
            cache[key] = RailPerception(frame.camera, geometry=geometry)
        return cache[key].measure(frame)

    return run


def format_wrong_geometry(site: RailGeometry, rows: Sequence[WrongGeometryRow]) -> str:
    """One site's wrong-geometry rows as a Markdown table."""

    head = (
        f"| site {site.gauge_m:.2f} m / {1e3 * site.pipe_diameter_m:.0f} mm / "
        f"{site.pipe_height_m:.2f} m, told | rail frames | rail reported | worst lateral error "
        "of a reported rail | reported > 10 mm off | no rail, reason names the geometry seen |"
    )
    lines = [head, "|" + "---|" * 6]
    for r in rows:
        lines.append(
            f"| {r.what} {1e3 * r.error_m:+.0f} mm | {r.frames} | {r.found} | "
            f"{r.worst_mm:.1f} mm | {r.over_10mm} | {r.named} |"
        )
    return "\n".join(lines)
