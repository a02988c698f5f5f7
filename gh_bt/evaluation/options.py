"""The evaluation's command-line choices, in a module of their own without numpy, so that
building ``gh-bt``'s argument parser stays cheap."""

from __future__ import annotations

__all__ = ["CALIBRATION_CHOICES", "MOUNT_ERROR_SIGMA_DEG"]

#: which controllers' robots are calibrated before their missions (``--camera-calibration``)
CALIBRATION_CHOICES = ("pid", "all", "none")
#: the as-built camera mount yaw error's sigma (deg), ``--mount-error-deg``
MOUNT_ERROR_SIGMA_DEG = 1.0
