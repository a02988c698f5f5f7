"""The Kalman filters come from filterpy without scipy.stats or scipy.ndimage, and filterpy stays
whole."""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
import json, sys
from gh_bt.estimation.error_filter import ErrorFilter
f = ErrorFilter(0.5, 1.0)
f.update(0.2, 0.0)
f.update(0.3, 0.1)
after_filter = "scipy.stats" in sys.modules
ndimage = "scipy.ndimage" in sys.modules
stand_in_left = "filterpy.stats" in sys.modules or "filterpy.discrete_bayes" in sys.modules
ll = float(f.kf.log_likelihood)  # the one use of filterpy.stats: loads it now
import filterpy, filterpy.stats, filterpy.discrete_bayes
from scipy.stats import multivariate_normal
kf = f.kf
want = float(multivariate_normal.logpdf(kf.y.ravel(), cov=kf.S))
print(json.dumps({
    "after_filter": after_filter, "stand_in_left": stand_in_left, "ll": ll, "want": want,
    "real": filterpy.stats.__file__.endswith("stats/__init__.py"),
    "same": filterpy.stats is sys.modules["filterpy.stats"],
    "norm": hasattr(filterpy.stats, "norm_cdf"),
    "ndimage": ndimage,
    "bayes": hasattr(filterpy.discrete_bayes, "predict"),
    "bayes_same": filterpy.discrete_bayes is sys.modules["filterpy.discrete_bayes"],
}))
"""


def test_a_filter_is_made_without_scipy_stats_and_filterpy_is_whole_afterwards() -> None:
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True, timeout=120
    )
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    assert doc["after_filter"] is False  # 1.5-2 s of start-up not paid
    assert doc["ndimage"] is False  # 0.2 s
    assert doc["stand_in_left"] is False
    assert abs(doc["ll"] - doc["want"]) < 1e-12
    assert doc["real"] and doc["same"] and doc["norm"]
    assert doc["bayes"] and doc["bayes_same"]
