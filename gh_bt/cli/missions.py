"""``gh-bt validate``, ``show``, ``behaviours`` and ``missions``: check a mission, print its tree,
list the types, list or copy the packaged missions.

::

    gh-bt validate MISSION.yaml ...
    gh-bt show MISSION.yaml [--format ascii|unicode|dot]
    gh-bt behaviours [--json | --markdown]
    gh-bt missions [--json]
    gh-bt missions copy NAME [DEST] [--force]

``validate`` exits 0 when every file is a valid mission and 2 otherwise (one located line per
mistake on stderr, every independent mistake of a file, up to 20).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from gh_bt.errors import GhBtError, all_errors

__all__ = ["box_tree", "build_for_display", "register"]


def register(subparsers: Any) -> None:
    val = subparsers.add_parser("validate", help="check mission files without running them")
    val.add_argument("missions", nargs="+", help="mission YAML files")
    val.set_defaults(func=cmd_validate)

    show = subparsers.add_parser("show", help="print a mission's tree")
    show.add_argument("mission", help="mission YAML file")
    show.add_argument("--format", choices=("ascii", "unicode", "dot"), default="unicode")
    show.set_defaults(func=cmd_show)

    mis = subparsers.add_parser(
        "missions",
        help="list the missions that come with gh-bt, or copy one out to edit",
        description="The packaged missions. A mission argument of any command may name one "
        "(gh-bt run thesis); copy one out to make it your greenhouse's.",
    )
    mis.add_argument("--json", action="store_true", help="the list as JSON")
    mis.set_defaults(func=cmd_missions)
    actions = mis.add_subparsers(dest="action", metavar="ACTION")
    copy = actions.add_parser("copy", help="write a packaged mission to a file to edit")
    copy.add_argument("name", help="packaged mission (gh-bt missions lists them)")
    copy.add_argument("dest", nargs="?", help="file or folder to write to (default ./NAME.yaml)")
    copy.add_argument("--force", action="store_true", help="overwrite an existing file")
    copy.set_defaults(func=cmd_missions_copy)

    beh = subparsers.add_parser("behaviours", help="list the behaviour types and their parameters")
    group = beh.add_mutually_exclusive_group()
    group.add_argument("--json", action="store_true", help="as JSON")
    group.add_argument("--markdown", action="store_true", help="as Markdown (docs/missions.md)")
    beh.set_defaults(func=cmd_behaviours)


# -- validate / show / behaviours ----------------------------------------------------------------
def cmd_validate(args: argparse.Namespace) -> int:
    from gh_bt.trees import load_mission

    failed = 0
    for path in args.missions:
        try:
            mission = load_mission(path)
        except GhBtError as exc:
            for one in all_errors(exc):  # every independent mistake of the file, each located
                print(f"gh-bt: error: {one}", file=sys.stderr)
            failed += 1
            continue
        print(f"ok  {path}: {mission.summary_line()}")
    return 2 if failed else 0


def cmd_missions(args: argparse.Namespace) -> int:
    from gh_bt.trees import load_mission
    from gh_bt.trees.packaged import packaged_missions

    rows = []
    for name, path in packaged_missions().items():
        mission = load_mission(path)
        rows.append({"name": name, "path": str(path), "summary": mission.summary_line()})
    if args.json:
        print(json.dumps({"missions": rows}))
        return 0
    if not rows:
        print("no packaged missions installed", file=sys.stderr)
        return 1
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        print(f"{r['name']:<{width}}  {r['summary'].split(': ', 1)[-1]}")
    print(f"\n(in {Path(rows[0]['path']).parent}; gh-bt run NAME runs one, "
          "gh-bt missions copy NAME [DEST] writes one out to edit)")  # fmt: skip
    return 0


def cmd_missions_copy(args: argparse.Namespace) -> int:
    from gh_bt.trees import load_mission
    from gh_bt.trees.packaged import copy_mission

    target = copy_mission(args.name, args.dest, force=args.force)
    mission = load_mission(target)  # the copy stands on its own
    print(f"wrote {target}: {mission.summary_line()}")
    return 0


def build_for_display(mission: Any) -> Any:
    """The mission's py_trees tree built on a manual clock (for show and the benchmark)."""

    from gh_bt.clock import ManualClock
    from gh_bt.description import RobotDescription

    ctx = mission.context(ManualClock(), RobotDescription.load(mission.robot))
    return mission.build(ctx)


def cmd_show(args: argparse.Namespace) -> int:
    import py_trees

    from gh_bt.trees import load_mission

    mission = load_mission(args.mission)
    root = build_for_display(mission)
    if args.format == "dot":
        graph = py_trees.display.dot_tree(root)
        graph.set_name(json.dumps(mission.name))  # a quoted DOT ID: any mission name is valid
        print(graph.to_string())
    elif args.format == "ascii":
        print(mission.summary_line())
        print(f"rail: {mission.layout.rail_geometry_line()}")
        print(py_trees.display.ascii_tree(root))
    else:
        print(mission.summary_line())
        print(f"rail: {mission.layout.rail_geometry_line()}")
        print(box_tree(root))
    return 0


def box_tree(root: Any) -> str:
    """The tree drawn with box-drawing characters (``show --format unicode``): one line per
    node, its kind marked (→ sequence, ? selector, ⇉ parallel, ◇ decorator, • behaviour)."""

    import py_trees

    def label(node: Any) -> str:
        if isinstance(node, py_trees.composites.Sequence):
            mark = "→"
        elif isinstance(node, py_trees.composites.Selector):
            mark = "?"
        elif isinstance(node, py_trees.composites.Parallel):
            mark = "⇉"
        elif isinstance(node, py_trees.decorators.Decorator):
            mark = "◇"
        else:
            mark = "•"
        return f"{mark} {node.name}"

    lines = [label(root)]

    def walk(node: Any, prefix: str) -> None:
        children = list(node.children)
        for i, child in enumerate(children):
            last = i == len(children) - 1
            lines.append(prefix + ("└── " if last else "├── ") + label(child))
            walk(child, prefix + ("    " if last else "│   "))

    walk(root, "")
    return "\n".join(lines)


def cmd_behaviours(args: argparse.Namespace) -> int:
    from gh_bt.trees.docs import registry_json, registry_markdown, registry_text

    if args.json:
        print(json.dumps(registry_json(), indent=2))
    elif args.markdown:
        sys.stdout.write(registry_markdown())
    else:
        sys.stdout.write(registry_text())
    return 0
