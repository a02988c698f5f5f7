"""Turn a validated :class:`~gh_bt.trees.mission.NodeSpec` into a py_trees tree.

Behaviour parameters are resolved here: the node's own value, else the mission parameter it
inherits, else the schema default; then converted to SI (degrees -> radians). Every build makes
fresh behaviour objects, so a mission can run many times in one process.
"""

from __future__ import annotations

from typing import Any

import py_trees

from gh_bt.behaviours import registry
from gh_bt.behaviours.schema import BehaviourType
from gh_bt.trees.mission import NodeSpec
from gh_bt.trees.nodes import ClockTimeout, ForEachRail, Recovery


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
    o = spec.options
    if spec.kind == "behaviour":
        bt = registry()[spec.type]
        return bt.cls(spec.name, ctx, **resolve_params(bt, o, ctx.params))
    if spec.kind == "sequence":
        return py_trees.composites.Sequence(spec.name, memory=o["memory"], children=children)
    if spec.kind == "selector":
        return py_trees.composites.Selector(spec.name, memory=o["memory"], children=children)
    if spec.kind == "parallel":
        policy = (
            py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=o["synchronise"])
            if o["policy"] == "all"
            else py_trees.common.ParallelPolicy.SuccessOnOne()
        )
        return py_trees.composites.Parallel(spec.name, policy=policy, children=children)
    if spec.kind == "retry":
        return py_trees.decorators.Retry(spec.name, children[0], num_failures=o["attempts"])
    if spec.kind == "repeat":
        return py_trees.decorators.Repeat(spec.name, children[0], num_success=o["times"])
    if spec.kind == "timeout":
        return ClockTimeout(spec.name, children[0], o["seconds"], ctx.clock)
    if spec.kind == "inverter":
        return py_trees.decorators.Inverter(spec.name, children[0])
    if spec.kind == "for_each_rail":
        return ForEachRail(spec.name, children[0], ctx.layout.rails, ctx.emit, o["first"])
    if spec.kind == "guard":
        # py_trees' documented eternal guard: a sequence without memory re-checks the
        # condition on every tick and halts the guarded child as soon as it fails.
        return py_trees.composites.Sequence(spec.name, memory=False, children=children)
    if spec.kind == "recovery":
        return Recovery(spec.name, children[0], children[1], o["retries"], ctx.emit)
    raise ValueError(f"unknown node kind {spec.kind!r}")  # the loader never produces one
