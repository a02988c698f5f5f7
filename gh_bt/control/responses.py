"""Step responses of linear state-space systems for the tuner (:mod:`gh_bt.control.tuning`).

The optimiser evaluates thousands of closed loops; ``control.step_response`` per call costs
more than the response itself. With the modal decomposition ``A = V diag(lambda) V^-1`` a unit
step response is ``C V ((e^(lambda t) - 1) / lambda . V^-1 B) + D`` for all ``t`` at once; the
tests check it against ``control.step_response``. Badly conditioned (near-defective) systems
fall back to the exact zero-order-hold recursion with ``expm``.
"""

from __future__ import annotations

import control
import numpy as np
from scipy import linalg

__all__ = ["Modes", "modal_pair_steps", "modes", "step"]


def step(sys: control.StateSpace, t: np.ndarray) -> np.ndarray:
    """Unit-step response of a SISO state-space system at the times ``t`` (from rest).

    The same numbers as ``control.step_response(sys, t)`` (checked in the tests) without its
    per-call overhead, which matters inside the optimiser: with the modal decomposition
    ``A = V diag(lambda) V^-1`` the response is ``C V ((e^(lambda t) - 1) / lambda . V^-1 B) + D``
    for all ``t`` at once. Badly conditioned (near-defective) systems fall back to the exact
    zero-order-hold recursion with ``expm``.
    """

    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    if n == 0:
        return np.full(t.shape, float(d[0, 0]))
    lam, v = np.linalg.eig(a)
    if np.linalg.cond(v) < 1e8:
        w = np.linalg.solve(v, b[:, 0].astype(complex))
        cv = c[0] @ v
        return np.real(_modal_phi(t, lam) @ (cv * w)) + d[0, 0]
    dt = float(t[1] - t[0])
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = a
    big[:n, n:] = b
    ph = linalg.expm(big * dt)
    ad, bd = ph[:n, :n], ph[:n, n]
    x = np.zeros(n)
    states = np.empty((t.size, n))
    for k in range(t.size):
        states[k] = x
        x = ad @ x + bd
    return states @ c[0] + d[0, 0]


Modes = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def modes(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Modes:
    """``(A, B, C, lambda, V)`` of the balanced system: ``A = V diag(lambda) V^-1``.

    The eigenvalues are the system's poles (of a diagonal similarity of A).
    """

    # balance first (a diagonal similarity): companion-form Pade states are badly scaled
    a, scale = linalg.matrix_balance(a, permute=False)
    b = np.linalg.solve(scale, b)
    c = c @ scale
    lam, v = np.linalg.eig(a)
    return a, b, c, lam, v


def _modal_phi(t: np.ndarray, lam: np.ndarray) -> np.ndarray:
    # (e^(lambda t) - 1) / lambda, and t for lambda = 0
    small = np.abs(lam) < 1e-12
    safe = np.where(small, 1.0, lam)
    return np.where(small[None, :], t[:, None], np.expm1(np.outer(t, lam)) / safe[None, :])


def modal_pair_steps(
    modes: Modes, d: np.ndarray, t: np.ndarray, pairs: list[tuple[int, int]]
) -> list[np.ndarray]:
    """Unit-step responses from input ``j`` to output ``i`` for each ``(i, j)`` of ``pairs``
    (arrays of ``len(t)``), of the system with the ``modes`` of :func:`modes` and feedthrough
    ``d``; :func:`step` per pair for a badly conditioned eigenbasis.

    The columns of the eigenvalues of a conjugate pair are conjugates (the eigenvalues are
    exact conjugates and so are ``expm1`` and the division), so only one of each pair is
    computed.
    """

    a, b, c, lam, v = modes
    if np.linalg.cond(v) >= 1e8:
        return [step(control.ss(a, b[:, [j]], c[[i]], d[i, j]), t) for i, j in pairs]
    w = np.linalg.solve(v, b.astype(complex))  # (n, m)
    cv = c @ v  # (p, n)
    lower = np.nonzero(lam.imag < 0.0)[0]
    if lower.size and lower[0] > 0 and np.array_equal(lam[lower - 1], np.conj(lam[lower])):
        # LAPACK's order: each conjugate pair as (upper, lower), next to each other
        keep = np.ones(lam.size, dtype=bool)
        keep[lower] = False
        phi = np.empty((t.size, lam.size), dtype=complex)
        phi[:, keep] = _modal_phi(t, lam[keep])
        phi[:, lower] = np.conj(phi[:, lower - 1])
    else:
        phi = _modal_phi(t, lam)
    return [np.real(np.einsum("tn,n,n->t", phi, cv[i], w[:, j])) + d[i, j] for i, j in pairs]
