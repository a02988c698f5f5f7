"""State estimation: Kalman filters for the correction errors (CXerror, VXerror, boundary).

* :mod:`gh_bt.estimation.error_filter` -- :class:`~gh_bt.estimation.error_filter.ErrorFilter`,
  a filterpy constant-velocity Kalman filter with outlier gating and missed-detection prediction,
  and the constructors ``cx_filter``, ``vx_filter``, ``boundary_filter``.
* :mod:`gh_bt.estimation.sensitivity` -- small-signal gains of the image errors (px per metre of
  lateral offset, px per radian of rail yaw) computed from the camera model.
"""
