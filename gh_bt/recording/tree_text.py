"""The mission tree as text, in two steps: a cheap capture on the tick and the text later.

``py_trees.display.unicode_tree`` takes about 1 ms for the thesis's 38 nodes, too much for the
tick. :class:`TreeShape` walks the tree once (names, kinds, depths); :meth:`TreeShape.capture`
copies every node's status and feedback message (some microseconds); :meth:`TreeShape.text`
draws the lines as py_trees draws them, without terminal colours::

    {-} one rail [*]
        --> align_yaw [✓] -- aligned: error 0.0193 px for 0.4 s
        --> align_y [*] -- aligning: error 3.1 px
"""

from __future__ import annotations

from typing import Any

__all__ = ["TreeShape"]

_STATUS = {"SUCCESS": "✓", "FAILURE": "✕", "RUNNING": "*", "INVALID": "-"}


def _kind(node: Any) -> str:
    import py_trees

    if isinstance(node, py_trees.composites.Parallel):
        return "/_/"
    if isinstance(node, py_trees.decorators.Decorator):
        return "-^-"
    if isinstance(node, py_trees.composites.Sequence):
        return "{-}" if node.memory else "[-]"
    if isinstance(node, py_trees.composites.Selector):
        return "{o}" if node.memory else "[o]"
    return "-->"


class TreeShape:
    """The fixed part of a tree's text: every node in drawing order with its indent and kind.

    Args:
        root: the root behaviour (its children and decorated children are walked).
    """

    def __init__(self, root: Any) -> None:
        self.nodes: list[Any] = []
        self.prefix: list[str] = []
        self._walk(root, 0)

    def _walk(self, node: Any, depth: int) -> None:
        self.nodes.append(node)
        name = str(node.name).replace("\n", " ")
        self.prefix.append(f"{'    ' * depth}{_kind(node)} {name} [")
        for child in getattr(node, "children", ()):
            self._walk(child, depth + 1)

    def capture(self) -> tuple[tuple[str, str], ...]:
        """Every node's status (its value, e.g. ``RUNNING``) and feedback message, now."""

        return tuple((n.status.value, n.feedback_message) for n in self.nodes)

    def text(self, captured: tuple[tuple[str, str], ...]) -> str:
        """The tree's text for a :meth:`capture`."""

        lines = []
        for prefix, (status, message) in zip(self.prefix, captured, strict=True):
            tail = f"] -- {message}" if message else "]"
            lines.append(f"{prefix}{_STATUS.get(status, status)}{tail}")
        return "\n".join(lines)
