"""Control toolbox: PID and bang-bang laws, plant models, gain tuning, wheel kinematics.

Modules (one concept each; import the one you need, this package imports nothing heavy):

* :mod:`gh_bt.control.pid` -- discrete PID (:class:`~gh_bt.control.pid.PID`, ``PIDGains``).
* :mod:`gh_bt.control.bangbang` -- the thesis's bang-bang law (eq. 2.9) with its slow zone.
* :mod:`gh_bt.control.kinematics` -- mecanum and rail wheel kinematics, RPM, saturation.
* :mod:`gh_bt.control.gains` -- the tuned-gains YAML that missions load.
* :mod:`gh_bt.control.laws` -- the correction laws (PID + Kalman, bang-bang) and
  :func:`~gh_bt.control.laws.load_gains` for a mission's ``params.gains``.
* :mod:`gh_bt.control.plants` -- python-control models of the Y, yaw and X axes.
* :mod:`gh_bt.control.simulate` -- discrete-time closed-loop simulation with delay and lag.
* :mod:`gh_bt.control.tuning` -- gain optimisation per axis (``gh-bt tune``).
"""
