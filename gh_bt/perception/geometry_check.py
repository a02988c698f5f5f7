"""Does a frame show the site's rail geometry? The check that keeps a wrong one from a result.

Perception is told the site's rail (gauge, pipe diameter, pipe-centre height). Told a wrong
one, its fit can still latch on: one pipe matched near, the other far, the pair twisted, and a
lateral offset centimetres off. Two checks stop that:

* every accepted pair says which geometry it points to: the first step of a fit with the
  geometry free, from the fit's last evaluation (:attr:`~.rails.PairFit.free_step`,
  :mod:`~.geometry_step`). Where that step is larger than the right geometry gives
  (:func:`suspect`), the pair is fitted again with its geometry free
  (:func:`~.geometry_fit.fit_pair_geometry`); when the frame's geometry differs from the
  site's by more than it can be measured to (:func:`disagreement`), the rail is not reported
  and the reason says what the frame shows;
* where the configured search finds nothing, the survey's search without a prior on the
  geometry looks once (:func:`gh_bt.perception.survey.find_pair`); a pair it finds gives the
  reason in the same words.
"""

from __future__ import annotations

from gh_bt.geometry import RailGeometry
from gh_bt.perception.geometry_fit import GeometryFit
from gh_bt.perception.params import PerceptionParams
from gh_bt.perception.rails import PairFit

__all__ = [
    "DIAMETER_TOLERANCE_M",
    "GAUGE_TOLERANCE_M",
    "HEIGHT_TOLERANCE_M",
    "FAILED_SEARCH_MARGIN",
    "FAILED_SEARCH_SUPPORT",
    "LATERAL_TOLERANCE_M",
    "SETTLE_FRACTION",
    "SURVEY_HINT",
    "describe",
    "differs",
    "disagreement",
    "suspect",
    "unsettled",
]

#: A frame's geometry differs from the site's when it is off by more than this and more than
#: three of its standard errors (m). Smaller errors of the site's geometry move the lateral
#: offset by less than 10 mm (simulator frames of the perception evaluation: gauge 3 mm off,
#: at most 8 mm; diameter 3 mm, 10 mm; height 10 mm, 9 mm).
GAUGE_TOLERANCE_M = 0.004
DIAMETER_TOLERANCE_M = 0.006
HEIGHT_TOLERANCE_M = 0.015
#: A pair is fitted again with its geometry free when the first free step from it
#: (:attr:`~.rails.PairFit.free_step`) moves the gauge, diameter or height by more than these
#: (m; the height counted with the fit's own correction), or any by more than ``_SUSPECT_Z``
#: standard errors. On the right geometry the step stays under 1.7 mm in gauge, its z under
#: 2.5 (simulator frames of four sites); a gauge 5 mm off moves it 3-4 mm, z 4.6 or more. The
#: thresholds lie well below those: a first step can fall short of where the frame's geometry
#: lies (a diameter 10 mm off on a frame that sees the rail far away moved it by under 2 mm),
#: and a pair fitted again that agrees costs a fit, while one reported on a wrong geometry
#: can be centimetres off.
_SUSPECT_GAUGE_M = 0.00125
_SUSPECT_DIAMETER_M = 0.00175
_SUSPECT_HEIGHT_M = 0.006
_SUSPECT_OFFSET_M = 0.004
_SUSPECT_Z = 1.75
_SUSPECT_Z_OFFSET = 2.5
#: A pair whose lateral offset moves by more than this (m) when fitted with its geometry free,
#: while that geometry is off by more than half the tolerances, is not reported: its position
#: depends on a geometry the frame does not quite show (on frames that see the rail only far
#: away a gauge 5 mm off moved the offset by 15 mm while the free fit's own offset moved 4 mm).
LATERAL_TOLERANCE_M = 0.004
#: Where the free fit's geometry is off by more than this fraction of the tolerances and yet
#: agrees, the pair is measured again until its geometry settles (the free fit starts from the
#: site's geometry and can stop short of the frame's), and that measurement is asked too.
SETTLE_FRACTION = 0.5
#: How every reason that blames the site's geometry ends.
SURVEY_HINT = "run gh-bt survey"


def suspect(fit: PairFit) -> bool:
    """The fixed-geometry fit points to another geometry (cheap: from the fit itself)."""

    st = fit.free_step()
    return (
        abs(st.gauge) > _SUSPECT_GAUGE_M
        or abs(st.diameter) > _SUSPECT_DIAMETER_M
        or abs(fit.dh + st.height) > _SUSPECT_HEIGHT_M
        or abs(st.offset) > _SUSPECT_OFFSET_M
        or abs(st.offset) > _SUSPECT_Z_OFFSET * st.sd_offset
        or abs(st.gauge) > _SUSPECT_Z * st.sd_gauge
        or abs(st.diameter) > _SUSPECT_Z * st.sd_diameter
        or abs(st.height) > _SUSPECT_Z * st.sd_height
    )


def _worst(seen: GeometryFit, site: RailGeometry) -> tuple[str, float]:
    """The quantity in which ``seen`` differs most from ``site``, in units of its tolerance
    (the larger of the fixed tolerance and three standard errors)."""

    got = seen.geometry
    sd_g, sd_d, sd_h = seen.std_m
    off = {
        "gauge": abs(got.gauge_m - site.gauge_m) / max(GAUGE_TOLERANCE_M, 3.0 * sd_g),
        "height": abs(got.pipe_height_m - site.pipe_height_m) / max(HEIGHT_TOLERANCE_M, 3.0 * sd_h),
        "diameter": abs(got.pipe_diameter_m - site.pipe_diameter_m)
        / max(DIAMETER_TOLERANCE_M, 3.0 * sd_d),
    }
    worst = max(off, key=off.__getitem__)
    return worst, off[worst]


def differs(seen: GeometryFit, params: PerceptionParams, margin: float = 1.0) -> str:
    """The reason when ``seen`` (a pair fitted with its geometry free) differs from the site's
    geometry by more than ``margin`` times the tolerances (and three of its standard
    errors); else ""."""

    what, off = _worst(seen, params.geometry)
    return describe(seen.geometry, params.geometry, what) if off > margin else ""


#: Where the configured search found nothing, a pair of another geometry is only claimed when
#: each of its pipes has this many times the supporting pixels a pipe needs and its geometry
#: is off by twice the tolerances: a frame that shows too little for the site's geometry shows
#: too little to name another one.
FAILED_SEARCH_SUPPORT = 2.5
FAILED_SEARCH_MARGIN = 2.0


def disagreement(seen: GeometryFit, fit: PairFit, params: PerceptionParams) -> str:
    """The reason not to report the rail of ``fit`` when ``seen`` (the same pair fitted with
    its geometry free) differs from the site's geometry (:func:`differs`), or by more than
    half of that and puts the pair more than :data:`LATERAL_TOLERANCE_M` elsewhere; "" when
    they agree."""

    what, off = _worst(seen, params.geometry)
    moved = abs(seen.c - fit.c) > LATERAL_TOLERANCE_M
    if off > 1.0 or (moved and off > SETTLE_FRACTION):
        return describe(seen.geometry, params.geometry, what)
    return ""


def unsettled(seen: GeometryFit, params: PerceptionParams) -> bool:
    """``seen`` agrees with the site's geometry only so far (off by more than
    :data:`SETTLE_FRACTION` of the tolerances): worth measuring again until it settles."""

    return _worst(seen, params.geometry)[1] > SETTLE_FRACTION


def _metres(a: float, b: float) -> tuple[str, str]:
    """Both values in metres, to the centimetre when they differ by 15 mm or more, else to
    the millimetre."""

    nd = 2 if abs(a - b) >= 0.015 else 3
    return f"{a:.{nd}f}", f"{b:.{nd}f}"


def describe(seen: RailGeometry, site: RailGeometry, what: str) -> str:
    """What the frame shows against what the site file says, for ``what`` in gauge, height,
    diameter: e.g. "a pipe pair 0.60 m apart, the site file says 0.55 m: run gh-bt survey"."""

    if what == "gauge":
        a, b = _metres(seen.gauge_m, site.gauge_m)
        text = f"a pipe pair {a} m apart, the site file says {b} m"
    elif what == "height":
        a, b = _metres(seen.pipe_height_m, site.pipe_height_m)
        text = f"pipe centres {a} m above the floor, the site file says {b} m"
    elif what == "diameter":
        text = (
            f"pipes {1e3 * seen.pipe_diameter_m:.0f} mm across, the site file says "
            f"{1e3 * site.pipe_diameter_m:.0f} mm"
        )
    else:
        raise ValueError(f"unknown geometry quantity {what!r}")
    return f"{text}: {SURVEY_HINT}"
