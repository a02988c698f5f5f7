"""The one table of node kinds: every control node a mission can use besides the behaviours.

Each :class:`NodeKind` says what a mission may write for it (its options, typed as
:class:`~gh_bt.behaviours.schema.Param`, and its child fields), how it is built into py_trees,
and what it does. The loader validates control nodes from :data:`KINDS`, the builder builds them
from it, and docs/missions.md documents it; adding a node kind is adding one entry here.

:class:`NodeSpec` is one validated node of a mission tree: a behaviour or one of these kinds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import py_trees

from gh_bt.behaviours.schema import Param
from gh_bt.errors import Location
from gh_bt.trees.nodes import ClockTimeout, ForEachRail, Recovery

__all__ = ["COMPOSITE", "DECORATOR", "KINDS", "SUBTREE", "NodeKind", "NodeSpec"]

#: families of node kinds: a list of children, named child fields, or a subtree use
COMPOSITE, DECORATOR, SUBTREE = "composite", "decorator", "subtree"

Behaviour = py_trees.behaviour.Behaviour
#: builds the py_trees node from (display name, validated options, built children, context)
Builder = Callable[[str, dict[str, Any], list[Behaviour], Any], Behaviour]


@dataclass(frozen=True)
class NodeKind:
    """One kind of control node.

    Attributes:
        name: the keyword missions use (``retry``).
        family: :data:`COMPOSITE` (``children:`` is a list, and a plain list is shorthand for
            it), :data:`DECORATOR` (one node per field in ``slots``) or :data:`SUBTREE` (expanded
            by the loader, never built).
        summary: what it does, for the docs.
        options: its options besides ``name`` (read in this order).
        slots: the fields that hold its children, in the order the builder gets them.
        build: makes the py_trees node; None for a subtree use.
        usage: how to write it, for the docs, when that is not its options and slots.
    """

    name: str
    family: str
    summary: str
    options: tuple[Param, ...] = ()
    slots: tuple[str, ...] = ("child",)
    build: Builder | None = None
    usage: str = ""

    def usage_text(self) -> str:
        """Its options and child fields as docs/missions.md lists them."""

        if self.usage:
            return self.usage
        return ", ".join(
            [*(_option_text(p) for p in self.options), *(f"`{s}`" for s in self.slots)]
        )


def _option_text(p: Param) -> str:
    if p.required:
        return f"`{p.name}: {'N' if p.type == 'integer' else p.unit.upper() or 'X'}`"
    if p.choices:
        return f"`{p.name}: {'|'.join(p.choices)}` (default {p.default_text()})"
    return f"`{p.name}` (default {p.default_text()})"


def _sequence(name: str, o: dict[str, Any], children: list[Behaviour], ctx: Any) -> Behaviour:
    return py_trees.composites.Sequence(name, memory=o["memory"], children=children)


def _selector(name: str, o: dict[str, Any], children: list[Behaviour], ctx: Any) -> Behaviour:
    return py_trees.composites.Selector(name, memory=o["memory"], children=children)


def _parallel(name: str, o: dict[str, Any], children: list[Behaviour], ctx: Any) -> Behaviour:
    policy = (
        py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=o["synchronise"])
        if o["policy"] == "all"
        else py_trees.common.ParallelPolicy.SuccessOnOne()
    )
    return py_trees.composites.Parallel(name, policy=policy, children=children)


def _guard(name: str, o: dict[str, Any], children: list[Behaviour], ctx: Any) -> Behaviour:
    # py_trees' documented eternal guard: a sequence without memory re-checks the condition on
    # every tick and halts the guarded child as soon as it fails.
    return py_trees.composites.Sequence(name, memory=False, children=children)


MEMORY = Param("memory", "boolean", True, description="resume at the running child")

#: Every node kind, in the order of the docs.
KINDS: dict[str, NodeKind] = {
    k.name: k
    for k in (
        NodeKind(
            "sequence", COMPOSITE,
            "Runs its children in order; fails at the first that fails. A plain list is shorthand for `children`.",
            (MEMORY,), ("children",), _sequence,
        ),
        NodeKind(
            "selector", COMPOSITE,
            "Tries its children in order; succeeds at the first that succeeds.",
            (MEMORY,), ("children",), _selector,
        ),
        NodeKind(
            "parallel", COMPOSITE, "Ticks all children every tick.",
            (
                Param("policy", "choice", "all", choices=("all", "one"), description="succeed when all or one child succeeded"),
                Param("synchronise", "boolean", True, description="with all: a child that succeeded is not ticked again"),
            ),
            ("children",), _parallel,
        ),
        NodeKind(
            "retry", DECORATOR,
            "Runs the child again after a failure, up to N attempts in all (py_trees Retry).",
            (Param("attempts", "integer", min=1, max=1000, description="attempts in all"),),
            build=lambda name, o, c, ctx: py_trees.decorators.Retry(name, c[0], num_failures=o["attempts"]),
        ),
        NodeKind(
            "repeat", DECORATOR,
            "Runs the child N times in a row; fails when it fails (py_trees Repeat).",
            (Param("times", "integer", min=1, max=100000, description="successes in a row"),),
            build=lambda name, o, c, ctx: py_trees.decorators.Repeat(name, c[0], num_success=o["times"]),
        ),
        NodeKind(
            "timeout", DECORATOR,
            "Fails (halting the child) when it runs longer than S on the executive's clock.",
            (Param("seconds", "number", unit="s", min=0.0, exclusive_min=True, description="the time limit"),),
            build=lambda name, o, c, ctx: ClockTimeout(name, c[0], o["seconds"], ctx.clock),
        ),
        NodeKind(
            "for_each_rail", DECORATOR,
            "Runs the child once per rail of the layout, publishing `/rail_index`.",
            (Param("first", "integer", 0, min=0, description="0-based index of the first rail"),),
            build=lambda name, o, c, ctx: ForEachRail(name, c[0], ctx, o["first"]),
        ),
        NodeKind(
            "inverter", DECORATOR, "Swaps SUCCESS and FAILURE.",
            build=lambda name, o, c, ctx: py_trees.decorators.Inverter(name, c[0]),
        ),
        NodeKind(
            "guard", DECORATOR,
            "Re-checks the condition every tick and halts the child as soon as it fails (py_trees' eternal guard: a sequence without memory).",
            slots=("condition", "child"), build=_guard,
        ),
        NodeKind(
            "recovery", DECORATOR,
            "Nav2's RecoveryNode: when the child fails, runs `recover` and, if that succeeds, tries the child again.",
            (Param("retries", "integer", 1, min=1, max=1000, description="recoveries in all"),),
            ("child", "recover"),
            lambda name, o, c, ctx: Recovery(name, c[0], c[1], o["retries"], ctx.emit),
        ),
        NodeKind(
            "subtree", SUBTREE,
            "Expands a named subtree from `subtrees:`, with its arguments (`$arg` in the subtree).",
            slots=(), usage="a name, or `{name, params}`",
        ),
    )
}  # fmt: skip


@dataclass(frozen=True)
class NodeSpec:
    """One validated node of a mission tree.

    Attributes:
        kind: "behaviour" or the name of a node kind in :data:`KINDS`.
        type: the behaviour type name for behaviours, else the same as ``kind``.
        name: display name (unique enough for logs: defaults to the type).
        options: validated YAML values (behaviour parameters in YAML units, or the node's
            options such as ``memory`` or ``times``).
        children: child specs in order (the kind's ``slots``: guard: condition, child;
            recovery: child, recover).
        location: where the node stands in the mission file.
        subtree: name of the subtree this node was expanded from, "" when none.
    """

    kind: str
    type: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)
    children: tuple[NodeSpec, ...] = ()
    location: Location | None = None
    subtree: str = ""

    def iterate(self) -> Iterator[NodeSpec]:
        yield self
        for child in self.children:
            yield from child.iterate()

    def count(self) -> int:
        return sum(1 for _ in self.iterate())
