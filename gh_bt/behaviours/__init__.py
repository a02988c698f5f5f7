"""Mission behaviours for every step of the thesis's full-path flowchart (Fig. 2-22).

Importing this package registers every built-in behaviour type in
:data:`gh_bt.behaviours.schema.REGISTRY`; :func:`registry` returns it (``gh-bt behaviours``
lists it). Modules:

* :mod:`gh_bt.behaviours.schema` -- :class:`~gh_bt.behaviours.schema.Param`,
  :func:`~gh_bt.behaviours.schema.register` and the registry of behaviour types.
* :mod:`gh_bt.behaviours.base` -- blackboard keys, :class:`MissionContext`, the Action and
  Condition bases and their terminate contract.
* :mod:`gh_bt.behaviours.corrections` -- align_y, align_yaw, approach_edge.
* :mod:`gh_bt.behaviours.rail` -- enter_rail (optionally guided), traverse_rail, escape_rail.
* :mod:`gh_bt.behaviours.motion` -- set_wheels, shift_to_next_rail, move, wait.
* :mod:`gh_bt.behaviours.conditions` -- on_rail, off_rail, rail_end_within, is_last_rail,
  wheels_are, aligned_within, rail_detected.

The control laws the corrections drive are :mod:`gh_bt.control.laws`.
"""

from gh_bt.behaviours import conditions, corrections, motion, rail  # noqa: F401  (registration)
from gh_bt.behaviours.base import (
    BLACKBOARD_KEYS,
    Action,
    Condition,
    CorrectionResult,
    MissionContext,
)
from gh_bt.behaviours.schema import REGISTRY, BehaviourType

__all__ = [
    "BLACKBOARD_KEYS",
    "Action",
    "Condition",
    "CorrectionResult",
    "MissionContext",
    "registry",
]


def registry() -> dict[str, BehaviourType]:
    """Every registered behaviour type by name: the built-in ones (registered when this package
    was imported) and any a user module registered with
    :func:`gh_bt.behaviours.schema.register`."""

    return REGISTRY
