"""The ``subtrees:`` block of a mission: named subtrees with their own arguments.

Each definition is checked on its own: a wrong one is reported and its name kept as broken,
so that the loader does not report its uses again (:mod:`gh_bt.trees.loader` expands the uses).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

from gh_bt.behaviours import registry
from gh_bt.config import Section, type_name
from gh_bt.errors import Location, MissionError
from gh_bt.trees.collect import attempt
from gh_bt.trees.collect import mission_error as _err
from gh_bt.trees.kinds import KINDS
from gh_bt.yamlio import LocDict, location_of

__all__ = ["SubtreeDef", "subtree_defs"]


@dataclass
class SubtreeDef:
    """A definition of the ``subtrees:`` block: its arguments with their defaults and its tree."""

    name: str
    args: LocDict
    tree: Any
    location: Location
    tree_location: Location


def subtree_defs(
    sec: Section, errors: list[MissionError], broken: set[str]
) -> dict[str, SubtreeDef]:
    """The ``subtrees:`` block; a wrong definition is reported (``errors``) and its name
    kept in ``broken``, so that its uses are not reported again."""

    if not sec.has("subtrees"):
        sec.raw("subtrees", None)
        return {}
    block = sec.section("subtrees")
    defs: dict[str, SubtreeDef] = {}
    for name in list(block.data):
        found = attempt(errors, partial(_subtree_def, block, name), None)
        if found is None:
            broken.add(str(name))
        else:
            defs[name] = found
    attempt(errors, block.finish, None)
    return defs


def _subtree_def(block: Section, name: Any) -> SubtreeDef:
    """One definition of the ``subtrees:`` block."""

    types = registry()
    block.raw(name)  # known, even when it is wrong (no "unknown field" for it)
    where = block.where(name, of_key=True)
    if not isinstance(name, str) or not name.isidentifier():
        raise _err(
            "a subtree name must be an identifier (letters, digits, _)",
            where,
            f"subtrees.{name}",
        )
    if name in KINDS or name in types:
        raise _err(
            f"subtree name '{name}' is already a node type",
            where,
            f"subtrees.{name}",
            hint="choose another name",
        )
    body = block.section(name)
    args = body.raw("params", None)
    if args is None:
        args = LocDict()
        args.location = body.location
        args.key_locations = {}
        args.value_locations = {}
    elif not isinstance(args, dict):
        raise body.error(
            "params",
            f"expected the subtree's arguments and their defaults as a mapping, got {type_name(args)}",
        )
    for arg, value in args.items():
        if not isinstance(arg, str) or not arg.isidentifier():
            raise _err(
                "an argument name must be an identifier",
                location_of(args, arg, of_key=True),
                f"subtrees.{name}.params",
            )
        if isinstance(value, dict | list):
            raise _err(
                f"expected a plain default value, got {type_name(value)}",
                location_of(args, arg),
                f"subtrees.{name}.params.{arg}",
            )
    body.string("description", "")
    if not body.has("tree") or body.raw("tree") in (None, {}, []):
        raise _err(
            "the subtree is empty: expected a tree: node",
            body.where("tree"),
            f"subtrees.{name}.tree",
        )
    found = SubtreeDef(name, args, body.raw("tree"), body.location, body.where("tree"))
    body.finish()
    return found
