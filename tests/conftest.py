"""Test-wide settings.

OpenBLAS's threads make the small matrix products of perception and the filters about ten times
slower on this project's 2-core machines (see gh_bt/cli.py); tests run single-threaded like the
CLI does. Set before any test module imports numpy.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
