"""The thesis's three corrections as behaviours, one module each:

* :mod:`~gh_bt.behaviours.corrections.align_y` -- Y (``align_y``): sideways until the rail pair
  is centred.
* :mod:`~gh_bt.behaviours.corrections.align_yaw` -- Yaw (``align_yaw``): rotate until the
  vanishing point is centred.
* :mod:`~gh_bt.behaviours.corrections.approach_edge` -- X (``approach_edge``): along x until
  the aisle edge is at the target distance.
* :mod:`~gh_bt.behaviours.corrections.base` -- what they share (:class:`CorrectionAction`).

Terminate contract (all three): on SUCCESS, FAILURE or halt the robot is told to stop (zero
``/velocity_command``) and the correction request is withdrawn.
"""

from gh_bt.behaviours.corrections import align_y, align_yaw, approach_edge  # noqa: F401

__all__ = ["align_y", "align_yaw", "approach_edge"]
