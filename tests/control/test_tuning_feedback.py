"""``closed_loops()`` (state space assembled by hand) against python-control's ``feedback``.

For every axis, with the committed thesis gains and with gains the tuner might try, the
frequency response of each input-output pair of the two closed loops must equal the one
python-control builds from the plant ``P`` (delay as the same Pade) and the controller:

* 1-DOF, r -> y: ``feedback(C P, 1)``;
* implemented (derivative on the measurement), r -> y: ``C_pi feedback(P, C)``; d -> y:
  ``feedback(P, C)``; r -> u: ``C_pi feedback(1, C P)``; d -> u: ``-feedback(C P, 1)``,

with ``C = kp + ki/s + kd s/(tf s + 1)`` (:func:`~gh_bt.control.tuning.pid_tf`) and
``C_pi = kp + ki/s``.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from gh_bt.control.gains import load_gains
from gh_bt.control.pid import PIDGains
from gh_bt.control.plants import AXES, axis_plant
from gh_bt.control.tuning import PADE_ORDER, closed_loops, pid_tf
from gh_bt.description import RobotDescription

OMEGA = np.logspace(-3.0, 3.0, 400)  # rad/s, well past the Pade's and the filter's corners
GAINS = load_gains("thesis")
DESC = RobotDescription.load("thesis")


def response(sys: control.LTI) -> np.ndarray:
    """Complex frequency response on OMEGA, shape (outputs, inputs, len(OMEGA))."""

    return np.asarray(control.frequency_response(sys, OMEGA).complex).reshape(
        sys.noutputs, sys.ninputs, OMEGA.size
    )


def reference(axis: str, g: PIDGains) -> dict[str, np.ndarray]:
    p = axis_plant(axis, DESC).delayed(PADE_ORDER)
    c = pid_tf(g)
    c_pi = control.tf([g.kp, g.ki], [1.0, 0.0])
    one = control.tf([1.0], [1.0])
    return {
        "one r->y": response(control.feedback(c * p, 1))[0, 0],
        "r->y": response(c_pi * control.feedback(p, c))[0, 0],
        "d->y": response(control.feedback(p, c))[0, 0],
        "r->u": response(c_pi * control.feedback(one, c * p))[0, 0],
        "d->u": response(-control.feedback(c * p, 1))[0, 0],
    }


def ours(axis: str, g: PIDGains) -> dict[str, np.ndarray]:
    impl, one = closed_loops(axis_plant(axis, DESC), g)
    h, h1 = response(impl), response(one)
    return {
        "one r->y": h1[0, 0],
        "r->y": h[0, 0],
        "d->y": h[0, 1],
        "r->u": h[1, 0],
        "d->u": h[1, 1],
    }


def worst_mismatch(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| relative to the size of the response (its peak over OMEGA)."""

    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def variants(g: PIDGains) -> list[PIDGains]:
    return [
        g,
        PIDGains(2.0 * g.kp, 0.5 * g.ki, 3.0 * g.kd, 0.5 * g.tf),
        PIDGains(0.5 * g.kp, 2.0 * g.ki, 0.2 * g.kd, 2.0 * g.tf),
    ]


@pytest.mark.parametrize("axis", AXES)
def test_closed_loops_match_python_control_feedback(axis):
    for g in variants(GAINS.axis(axis).gains):
        want, got = reference(axis, g), ours(axis, g)
        for pair in want:
            assert worst_mismatch(got[pair], want[pair]) < 1e-7, (axis, g, pair)


@pytest.mark.parametrize("axis", AXES)
def test_the_comparison_tells_the_two_structures_apart(axis):
    """Derivative on the error (1-DOF) and on the measurement differ by far more than the
    tolerance above, so a sign or a term in the wrong place cannot pass unseen."""

    got = ours(axis, GAINS.axis(axis).gains)
    assert worst_mismatch(got["one r->y"], got["r->y"]) > 1e-3
    assert worst_mismatch(got["r->y"], -got["d->u"]) > 1e-3
