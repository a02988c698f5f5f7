"""Bad missions: every independent mistake, each located; plain hints for YAML syntax errors;
with --json one JSON object on stdout."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gh_bt.cli import main
from gh_bt.errors import MAX_ERRORS, MissionError, all_errors
from gh_bt.trees import loads_mission

HEAD = "name: m\nlayout: {rails: 3, rail_pitch_m: 1.6, rail_length_m: 10, next_rail: left}\n"

SEVERAL = """\
name: several
layout: {rails: 3, rail_pitch_m: 1.6, rail_length_m: 10}
params:
  speed_x_m_s: -1
tree:
  sequence:
    children:
      - align_yew
      - align_y: {tolerance_px: -3, speeed: 2}
      - traverse_rail
        - escape_rail
      - enter_rail: {max_distance_m: banana}
"""


def _errors(text: str) -> list[MissionError]:
    with pytest.raises(MissionError) as info:
        loads_mission(text, "m.yaml")
    return all_errors(info.value)  # type: ignore[return-value]


def test_every_independent_mistake_is_reported_with_its_place() -> None:
    found = _errors(SEVERAL)
    assert [(e.field, e.location.line) for e in found] == [  # type: ignore[union-attr]
        ("layout.next_rail", 2),
        ("params.speed_x_m_s", 4),
        ("tree.sequence.children[0]", 8),
        ("tree.sequence.children[1].align_y.tolerance_px", 9),
        ("tree.sequence.children[1].align_y.speeed", 9),
        ("tree.sequence.children[2]", 10),
        ("tree.sequence.children[3].enter_rail.max_distance_m", 12),
    ]
    assert all(e.location and e.location.column for e in found)


def test_two_list_items_on_one_line() -> None:
    two = next(e for e in _errors(SEVERAL) if e.field == "tree.sequence.children[2]")
    assert "'traverse_rail - escape_rail'" in two.message
    assert two.hint and "this looks like two list items on one line" in two.hint


def test_at_most_twenty_mistakes() -> None:
    children = "".join(f"      - nosuch_{i}\n" for i in range(30))
    found = _errors(HEAD + "tree:\n  sequence:\n    children:\n" + children)
    assert len(found) == MAX_ERRORS == 20


def test_a_mistake_in_a_subtree_used_twice_is_reported_once() -> None:
    text = HEAD + (
        "subtrees:\n  pair:\n    tree: {sequence: [align_y, {wait: {seconds: -1}}]}\n"
        "tree:\n  sequence: [{subtree: pair}, {subtree: pair}, align_yew]\n"
    )
    found = _errors(text)
    assert [e.field for e in found] == [
        "subtrees.pair.tree.sequence.children[1].wait.seconds",
        "tree.sequence.children[2]",
    ]


def test_a_wrong_subtree_definition_does_not_report_its_uses() -> None:
    text = (
        HEAD + "subtrees:\n  pair:\n    tree: []\ntree:\n  sequence: [{subtree: pair}, align_y]\n"
    )
    assert [e.field for e in _errors(text)] == ["subtrees.pair.tree"]


@pytest.mark.parametrize(
    "text,line,hint",
    [
        (
            "tree:\n  sequence:\n    children:\n      - align_y\n     - align_yaw\n",
            5,
            "line 5 is indented 5 spaces but line 4 above it 6",
        ),
        (
            "layout:\n  rails: 1\n   rail_pitch_m: 1.6\n",
            3,
            "line 3 is indented more than line 2 (3 spaces, not 2)",
        ),
        ("tree:\n\t- align_y\n", 2, "line 2 is indented with a tab"),
    ],
)
def test_yaml_syntax_errors_get_a_plain_hint(text: str, line: int, hint: str) -> None:
    (err,) = _errors(text)
    assert err.location is not None and err.location.line == line
    assert err.message.startswith("invalid YAML: ") and err.hint and hint in err.hint


def test_json_errors_are_one_object_on_stdout(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    bad = tmp_path / "several.yaml"
    bad.write_text(SEVERAL)
    assert main(["run", str(bad), "--json"]) == 2
    out, err = capsys.readouterr()
    doc = json.loads(out)  # exactly one JSON document
    keys = {"file", "line", "column", "field", "message"}
    assert set(doc["error"]) == keys and doc["error"]["field"] == "layout.next_rail"
    assert len(doc["errors"]) == 7 and all(set(e) == keys and e["line"] for e in doc["errors"])
    assert err.count("gh-bt: error: ") == 7


def test_json_error_for_a_bad_command_line(capsys: pytest.CaptureFixture) -> None:
    assert main(["run", "thesis", "--json", "--condition", "dusk"]) == 2
    error = json.loads(capsys.readouterr().out)["error"]
    assert error["file"] == "<command line>" and "dusk" in error["message"]
