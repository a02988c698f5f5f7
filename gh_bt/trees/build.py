"""Turn a validated :class:`~gh_bt.trees.kinds.NodeSpec` into a py_trees tree.

Behaviour parameters are resolved here: the node's own value, else the mission parameter it
inherits, else the schema default; then converted to SI (degrees -> radians). Control nodes are
built by their entry in :data:`gh_bt.trees.kinds.KINDS`. Every build makes fresh behaviour
objects, so a mission can run many times in one process.
"""

from __future__ import annotations

from typing import Any

import py_trees

from gh_bt.behaviours import registry
from gh_bt.behaviours.schema import BehaviourType
from gh_bt.trees.kinds import KINDS, NodeSpec

__all__ = ["build_tree", "resolve_params"]


def resolve_params(
    bt: BehaviourType, options: dict[str, Any], mission_params: Any
) -> dict[str, Any]:
    """The SI keyword arguments for ``bt.cls`` from a node's options and the mission params."""

    out: dict[str, Any] = {}
    for p in bt.params:
        if p.name in options:
            value = options[p.name]
        elif p.inherit is not None:
            value = getattr(mission_params, p.inherit)
        else:
            value = p.default
        if value is not None and p.type == "number":
            value = float(value) * p.si_scale
        out[p.name] = value
    return out


def build_tree(spec: NodeSpec, ctx: Any) -> py_trees.behaviour.Behaviour:
    """Build the py_trees node for ``spec`` and its children, bound to the mission context."""

    children = [build_tree(c, ctx) for c in spec.children]
    if spec.kind == "behaviour":
        bt = registry()[spec.type]
        return bt.cls(spec.name, ctx, **resolve_params(bt, spec.options, ctx.params))
    kind = KINDS.get(spec.kind)
    if kind is None or kind.build is None:  # the loader never produces one
        raise ValueError(f"unknown node kind {spec.kind!r}")
    return kind.build(spec.name, spec.options, children, ctx)
