"""filterpy's :class:`~filterpy.kalman.KalmanFilter` and
:func:`~filterpy.common.Q_discrete_white_noise`, imported without scipy.stats or scipy.ndimage.

Importing any part of filterpy runs its package's ``__init__``, which imports every subpackage.
Two of them cost more than the rest of filterpy together and gh-bt uses neither:

* ``filterpy.stats`` imports ``scipy.stats``, which builds the docstrings of all its
  distributions at import: 1.5-2 s of CPU. Every module of ``filterpy.kalman`` runs
  ``from filterpy.stats import logpdf``, which only a filter's ``log_likelihood`` and
  ``likelihood`` read;
* ``filterpy.discrete_bayes`` imports ``scipy.ndimage``: about 0.2 s.

So, unless filterpy is already loaded, :func:`kalman_filter_classes` registers stand-ins for
the two for the length of filterpy's import. The ``logpdf`` of the ``filterpy.stats`` stand-in
imports the real module on its first call and hands over to it. The stand-ins leave
``sys.modules`` and the package once filterpy is imported, so ``import filterpy.stats`` (or
``filterpy.discrete_bayes``) elsewhere gets the real module.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Callable
from typing import Any

__all__ = ["kalman_filter_classes"]


def _real_logpdf(*args: Any, **kwargs: Any) -> Any:
    """``filterpy.stats.logpdf``, importing filterpy.stats (and scipy.stats) on first use."""

    return importlib.import_module("filterpy.stats").logpdf(*args, **kwargs)


#: the subpackages of filterpy that get a stand-in while filterpy is imported
_STAND_INS = ("filterpy.stats", "filterpy.discrete_bayes")


def kalman_filter_classes() -> tuple[type, Callable[..., Any]]:
    """``(KalmanFilter, Q_discrete_white_noise)`` from filterpy (imported on the first call)."""

    stand_ins: dict[str, types.ModuleType] = {}
    if "filterpy.kalman" not in sys.modules:
        for name in _STAND_INS:
            if name not in sys.modules:
                stand_ins[name] = types.ModuleType(name, "stand-in while filterpy is imported")
        if "filterpy.stats" in stand_ins:
            stand_ins["filterpy.stats"].logpdf = _real_logpdf  # type: ignore[attr-defined]
        sys.modules.update(stand_ins)
    try:
        from filterpy.common import Q_discrete_white_noise
        from filterpy.kalman import KalmanFilter
    finally:
        package = sys.modules.get("filterpy")
        for name, stand_in in stand_ins.items():
            if sys.modules.get(name) is stand_in:
                del sys.modules[name]
            attribute = name.rpartition(".")[2]
            if package is not None and getattr(package, attribute, None) is stand_in:
                delattr(package, attribute)
    return KalmanFilter, Q_discrete_white_noise
