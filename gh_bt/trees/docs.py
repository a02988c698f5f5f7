"""The behaviour registry as text, JSON and Markdown (``gh-bt behaviours``; docs/missions.md).

docs/missions.md is generated: ``gh-bt behaviours --markdown > docs/missions.md``; a test fails
when the committed file differs from what this module writes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from gh_bt.behaviours import registry
from gh_bt.behaviours.schema import BehaviourType
from gh_bt.trees.mission import MissionParams

NODE_TYPES: tuple[tuple[str, str, str], ...] = (
    ("sequence", "`memory` (default true), `name`, `children`", "Runs its children in order; fails at the first that fails. A plain list is shorthand for `children`."),
    ("selector", "`memory` (default true), `name`, `children`", "Tries its children in order; succeeds at the first that succeeds."),
    ("parallel", "`policy: all\\|one` (default all), `synchronise` (default true), `children`", "Ticks all children every tick."),
    ("retry", "`attempts: N`, `child`", "Runs the child again after a failure, up to N attempts in all (py_trees Retry)."),
    ("repeat", "`times: N`, `child`", "Runs the child N times in a row; fails when it fails (py_trees Repeat)."),
    ("timeout", "`seconds: S`, `child`", "Fails (halting the child) when it runs longer than S on the executive's clock."),
    ("for_each_rail", "`first` (default 0), `child`", "Runs the child once per rail of the layout, publishing `/rail_index`."),
    ("inverter", "`child`", "Swaps SUCCESS and FAILURE."),
    ("guard", "`condition`, `child`", "Re-checks the condition every tick and halts the child as soon as it fails (py_trees' eternal guard: a sequence without memory)."),
    ("recovery", "`retries` (default 1), `child`, `recover`", "Nav2's RecoveryNode: when the child fails, runs `recover` and, if that succeeds, tries the child again."),
    ("subtree", "a name, or `{name, params}`", "Expands a named subtree from `subtrees:`, with its arguments (`$arg` in the subtree)."),
)  # fmt: skip

PARAM_DOCS: dict[str, str] = {
    "controller": "pid (Kalman-filtered PID with the tuned gains) or bangbang (the thesis's eq. 2.9)",
    "gains": "tuned gains file: packaged name (thesis) or a path relative to the mission",
    "tick_rate_hz": "executive tick rate (Hz)",
    "perception_rate_hz": "most depth frames per second taken for a correction (Hz); capped by the tick rate",
    "speed_x_m_s": "speed along the rail and the thesis's speed_x (m/s)",
    "speed_y_m_s": "sideways speed on the mecanum wheels, the thesis's speed_y (m/s)",
    "speed_yaw_deg_s": "turning rate, the thesis's speed_yaw (deg/s)",
    "slow_factor": "the thesis's 0.1: rail entry and X-correction speed (unless set below), bang-bang slow zone",
    "entry_speed_m_s": "rail entry speed (m/s); null: slow_factor x speed_x_m_s",
    "x_speed_m_s": "largest X-correction speed (m/s); null: slow_factor x speed_x_m_s",
    "y_tolerance_px": "T for CXerror (px)",
    "yaw_tolerance_px": "T for VXerror (px)",
    "x_tolerance_m": "tolerance of the X-correction (m)",
    "edge_distance_m": "X-correction target: aisle edge this far ahead of the robot origin (m)",
    "rail_end_distance_m": "the rail end counts as reached at this LiDAR range (m)",
    "hold_s": "a correction must stay inside its tolerance this long (s)",
    "lost_timeout_s": "a correction fails when its measurement is missing this long (s)",
    "time_limit_s": "the whole mission stops after this long (s)",
}


#: MissionParams fields that are not YAML parameters themselves
_NOT_PARAMS = ("overrides", "shared")


def registry_json() -> dict[str, Any]:
    return {
        "behaviours": [bt.to_dict() for bt in sorted(registry().values(), key=lambda b: b.name)],
        "node_types": [{"name": n, "options": o, "summary": s} for n, o, s in NODE_TYPES],
        "params": [
            {"name": f.name, "default": getattr(MissionParams(), f.name), "description": PARAM_DOCS.get(f.name, "")}
            for f in dataclasses.fields(MissionParams)
            if f.name not in _NOT_PARAMS
        ],
    }  # fmt: skip


def registry_text() -> str:
    out = []
    for bt in sorted(registry().values(), key=lambda b: (b.kind, b.name)):
        out.append(f"{bt.name} ({bt.kind}): {bt.summary}")
        for p in bt.params:
            unit = f" [{p.unit}]" if p.unit else ""
            choices = f" one of {'|'.join(p.choices)}" if p.choices else ""
            out.append(
                f"    {p.name}: {p.type}{unit}{choices} = {p.default_text()}  -- {p.description}"
            )
    return "\n".join(out) + "\n"


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def _behaviour_md(bt: BehaviourType) -> list[str]:
    lines = [f"### `{bt.name}` ({bt.kind})", "", bt.summary, ""]
    if bt.thesis:
        lines += [f"Thesis: {bt.thesis}.", ""]
    if bt.needs:
        lines += [
            f"Needs fresh: {', '.join(sorted(bt.needs))} (the governor stops the robot when they are stale).",
            "",
        ]
    doc = (bt.cls.__doc__ or "").strip()
    if doc:
        lines += [" ".join(line.strip() for line in doc.splitlines() if line.strip()), ""]
    if bt.params:
        lines += ["| parameter | type | unit | default | description |", "|---|---|---|---|---|"]
        for p in bt.params:
            kind = p.type + (f" ({'/'.join(p.choices)})" if p.choices else "")
            lines.append(
                f"| `{p.name}` | {kind} | {p.unit or '-'} | {_md_escape(p.default_text())} | {_md_escape(p.description)} |"
            )
        lines.append("")
    else:
        lines += ["No parameters.", ""]
    return lines


def registry_markdown() -> str:
    """The whole of docs/missions.md."""

    lines = [
        "# Mission files",
        "",
        "<!-- GENERATED by `gh-bt behaviours --markdown > docs/missions.md`; do not edit by hand. -->",
        "",
        "A mission file is YAML with these top-level keys:",
        "",
        "| key | meaning |",
        "|---|---|",
        "| `name` | mission name (default: the file name) |",
        "| `description` | free text |",
        "| `layout` | `rails`, `rail_pitch_m`, `rail_length_m`, `next_rail: left\\|right` (required); the simulator builds its world from it unless `--world` is given |",
        "| `robot` | robot description: built-in name (`thesis`, the default) or a path |",
        "| `world` | optional simulator world file (path relative to the mission) |",
        "| `params` | mission-wide parameters (below); behaviours inherit their defaults from them |",
        "| `subtrees` | named subtrees: `NAME: {description, params: {arg: default}, tree: NODE}` |",
        "| `tree` | the root node (required) |",
        "",
        "Validate with `gh-bt validate FILE.yaml`; print the tree with `gh-bt show FILE.yaml`. Every",
        "error names the file, line and column, the node's path and what was expected, with a",
        '"did you mean ...?" for misspelt names. Nothing runs on a bad file.',
        "",
        "## Mission parameters (`params:`)",
        "",
        "| parameter | default | meaning |",
        "|---|---|---|",
    ]
    defaults = MissionParams()
    for f in dataclasses.fields(MissionParams):
        if f.name in _NOT_PARAMS:
            continue
        lines.append(f"| `{f.name}` | {getattr(defaults, f.name)} | {PARAM_DOCS.get(f.name, '')} |")
    lines += [
        "",
        "Per-controller values: a block named after a controller (`pid:` or `bangbang:`) inside",
        "`params:` holds numeric parameters that apply only while that controller runs, and",
        "replace the shared ones then (`gh-bt run --controller`, `gh-bt eval --controllers` switch",
        "both together). A PID settles inside a much tighter band than a bang-bang law can stop in:",
        "",
        "```yaml",
        "params:",
        "  y_tolerance_px: 6        # T of the thesis's bang-bang law",
        "  pid:",
        "    y_tolerance_px: 2      # the PID settles within 2 px (5 mm)",
        "```",
        "",
        "## Nodes",
        "",
        "A node is a behaviour name (`align_y`), a one-key mapping from a behaviour name to its",
        "parameters (`align_y: {tolerance_px: 4}`; every behaviour also takes `name:`), or one of",
        "these control nodes:",
        "",
        "| node | options | what it does |",
        "|---|---|---|",
    ]
    for n, o, s in NODE_TYPES:
        lines.append(f"| `{n}` | {o} | {s} |")
    lines += [
        "",
        "Inside a subtree, a parameter value written `$arg` takes the subtree argument `arg`:",
        "",
        "```yaml",
        "subtrees:",
        "  change_rail:",
        "    params: {speed_m_s: 0.2}",
        "    tree:",
        "      selector:",
        "        children:",
        "          - is_last_rail",
        "          - shift_to_next_rail: {speed_m_s: $speed_m_s}",
        "tree:",
        "  for_each_rail:",
        "    child:",
        "      sequence:",
        "        - subtree: drive_rail",
        "        - subtree: {name: change_rail, params: {speed_m_s: 0.25}}",
        "```",
        "",
        "## Behaviours",
        "",
        "Every action stops the robot when it ends or is halted (zero `/velocity_command`) and",
        "withdraws its correction request; timeouts run on the executive's clock.",
        "",
    ]
    for kind in ("action", "condition"):
        for bt in sorted((b for b in registry().values() if b.kind == kind), key=lambda b: b.name):
            lines += _behaviour_md(bt)
    return "\n".join(lines).rstrip() + "\n"
