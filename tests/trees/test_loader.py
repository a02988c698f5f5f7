"""The mission loader: good files load, bad files are refused with a located, specific message."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gh_bt.errors import MissionError
from gh_bt.trees import loads_mission, parse_mission
from gh_bt.yamlio import load_yaml

MISSIONS = sorted((Path(__file__).resolve().parents[2] / "missions").glob("*.yaml"))

GOOD = """\
layout: {rails: 2, rail_pitch_m: 1.6, rail_length_m: 20, next_rail: left}
params: {controller: bangbang}
subtrees:
  change_rail:
    params: {speed_m_s: 0.2}
    tree:
      selector:
        children:
          - is_last_rail
          - shift_to_next_rail: {speed_m_s: $speed_m_s}
tree:
  for_each_rail:
    child:
      sequence:
        - align_y: {tolerance_px: 4}
        - subtree: {name: change_rail, params: {speed_m_s: 0.3}}
"""


def test_good_mission_loads_with_subtree_arguments_applied():
    m = loads_mission(GOOD, "good.yaml")
    assert m.layout.rails == 2 and m.layout.next_rail == "left"
    assert m.params.controller == "bangbang"
    kinds = [n.type for n in m.tree.iterate()]
    assert kinds == [
        "for_each_rail", "sequence", "align_y", "selector", "is_last_rail", "shift_to_next_rail",
    ]  # fmt: skip
    shift = [n for n in m.tree.iterate() if n.type == "shift_to_next_rail"][0]
    assert shift.options == {"speed_m_s": 0.3}  # the use site's argument, not the default
    assert shift.subtree == "change_rail"
    align = [n for n in m.tree.iterate() if n.type == "align_y"][0]
    assert align.options == {"tolerance_px": 4.0}


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.name)
def test_every_shipped_mission_parses(path):
    m = parse_mission(load_yaml(path, MissionError), str(path))
    assert m.tree.count() >= 5
    assert m.layout.rails >= 1


def test_missions_directory_has_the_four_missions():
    names = {p.stem for p in MISSIONS}
    assert {"thesis", "thesis_bangbang", "big_greenhouse", "single_rail"} <= names
    big = parse_mission(load_yaml(MISSIONS[0].parent / "big_greenhouse.yaml", MissionError), "b")
    thesis = parse_mission(load_yaml(MISSIONS[0].parent / "thesis.yaml", MissionError), "t")
    assert big.layout.rails > thesis.layout.rails
    assert big.layout.rail_length_m > thesis.layout.rail_length_m
    assert big.layout.next_rail != thesis.layout.next_rail


def _mission(tree: str, extra: str = "") -> str:
    return (
        "layout: {rails: 2, rail_pitch_m: 1.6, rail_length_m: 20, next_rail: left}\n"
        + extra
        + "tree:\n"
        + textwrap.indent(textwrap.dedent(tree), "  ")
    )


# (case id, YAML text, expected line, fragments the message must contain)
BAD = [
    ("unknown behaviour", _mission("sequence:\n  - align_y\n  - align_yw\n"), 5, ["unknown behaviour or node type 'align_yw'", "did you mean align_yaw?"]),
    ("unknown parameter", _mission("align_y: {tolerance_pix: 3}\n"), 3, ["unknown field 'tolerance_pix'", "did you mean tolerance_px?"]),
    ("wrong type", _mission("traverse_rail:\n  speed_m_s: fast\n"), 4, ["traverse_rail.speed_m_s", "expected a number in m/s, got a string"]),
    ("NaN speed", _mission("traverse_rail: {speed_m_s: .nan}\n"), 3, ["speed_m_s", "expected a finite number"]),
    ("negative speed", _mission("align_y:\n  speed_m_s: -0.2\n"), 4, ["align_y.speed_m_s", "expected a number > 0.0"]),
    ("negative mission speed", "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\nparams:\n  speed_x_m_s: -1\ntree: align_y\n", 3, ["params.speed_x_m_s", "> 0.0"]),
    ("subtree cycle", _mission("subtree: a\n", "subtrees:\n  a:\n    tree: {subtree: b}\n  b:\n    tree:\n      sequence: [align_y, {subtree: a}]\n"), 7, ["subtree cycle: a -> b -> a"]),
    ("empty tree", "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\ntree:\n", 2, ["the tree is empty"]),
    ("not a mapping", "- align_y\n- align_yaw\n", 1, ["expected a mission mapping", "got a list"]),
    ("unknown top-level key", "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\ntrees: align_y\ntree: align_y\n", 2, ["unknown field 'trees'", "did you mean tree?"]),
    ("missing layout", "tree: align_y\n", 1, ["missing required field 'layout'"]),
    ("two keys in a node", _mission("sequence:\n  - align_y:\n    tolerance_px: 3\n"), 4, ["a node is a mapping with one key", "indent the parameters"]),
    ("empty children", _mission("selector: []\n"), 3, ["expected at least one child node"]),
    ("retry without attempts", _mission("retry:\n  child: align_y\n"), 3, ["retry.attempts", "missing required field 'attempts'"]),
    ("unknown subtree", _mission("subtree: change_rial\n", "subtrees:\n  change_rail:\n    tree: shift_to_next_rail\n"), 6, ["unknown subtree 'change_rial'", "did you mean change_rail?"]),
    ("bad next_rail", "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20, next_rail: up}\ntree: align_y\n", 1, ["layout.next_rail", "expected one of left, right"]),
    ("unknown subtree argument", _mission("subtree: s\n", "subtrees:\n  s:\n    params: {v: 0.2}\n    tree: {align_y: {speed_m_s: $speed}}\n"), 5, ["unknown subtree argument '$speed'"]),
    ("duplicate key", "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\ntree: align_y\ntree: align_yaw\n", 3, ["duplicate key 'tree'"]),
    ("YAML syntax", "layout: {rails: 1, rail_pitch_m: 1.6\ntree: [align_y\n", 2, ["invalid YAML"]),
    ("missing behaviour parameter", _mission("set_wheels: {timeout_s: 2}\n"), 3, ["needs the parameter 'wheels'"]),
    ("zero rails", "layout: {rails: 0, rail_pitch_m: 1.6, rail_length_m: 20}\ntree: align_y\n", 1, ["layout.rails", "expected a whole number >= 1"]),
    ("misspelt controller", "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 20}\nparams: {controller: pdi}\ntree: align_y\n", 2, ["params.controller", "did you mean pid?"]),
    ("subtree used as behaviour", _mission("change_rail\n", "subtrees:\n  change_rail:\n    tree: shift_to_next_rail\n"), 6, ["is a subtree, not a behaviour", "subtree: change_rail"]),
    ("bad choice", _mission("set_wheels: {wheels: middle}\n"), 3, ["expected one of inner, outer"]),
]  # fmt: skip


@pytest.mark.parametrize("case,text,line,fragments", BAD, ids=[b[0] for b in BAD])
def test_malformed_mission_is_refused_with_a_located_message(case, text, line, fragments):
    with pytest.raises(MissionError) as info:
        loads_mission(text, "bad.yaml")
    exc = info.value
    message = str(exc)
    assert exc.location is not None and exc.location.file == "bad.yaml"
    assert exc.location.line == line, message
    assert message.startswith(f"bad.yaml:{line}:"), message
    for fragment in fragments:
        assert fragment in message, message


def test_the_malformed_cases_all_have_distinct_messages():
    messages = set()
    for _, text, _, _ in BAD:
        with pytest.raises(MissionError) as info:
            loads_mission(text, "bad.yaml")
        messages.add(str(info.value))
    assert len(messages) == len(BAD) >= 10


def test_errors_in_an_unused_subtree_are_found():
    text = _mission("align_y\n", "subtrees:\n  unused:\n    tree: {align_y: {speed_m_s: 0}}\n")
    with pytest.raises(MissionError, match=r"bad.yaml:4:.*speed_m_s.*> 0"):
        loads_mission(text, "bad.yaml")


THESIS_TEXT = (
    Path(__file__).resolve().parents[2] / "missions" / "thesis_bangbang.yaml"
).read_text()
LINES = THESIS_TEXT.splitlines()
TOKENS = ["", "-1", ".nan", "[]", "{}", "x", "null", "true", "align_yw", "- ", ": :", "'", "3.5"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    line=st.integers(0, len(LINES) - 1),
    action=st.sampled_from(["delete", "replace_value", "insert", "dedent"]),
    token=st.sampled_from(TOKENS),
)
def test_mutated_missions_load_or_fail_with_a_located_mission_error(line, action, token):
    lines = list(LINES)
    if action == "delete":
        del lines[line]
    elif action == "replace_value":
        head, sep, _ = lines[line].partition(":")
        lines[line] = f"{head}{sep or ':'} {token}"
    elif action == "insert":
        lines.insert(line, token)
    else:
        lines[line] = lines[line].lstrip()
    text = "\n".join(lines) + "\n"
    try:
        loads_mission(text, "m.yaml")
    except MissionError as exc:
        assert exc.location is not None and exc.location.file == "m.yaml"
        assert str(exc).startswith("m.yaml")
