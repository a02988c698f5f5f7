"""docs/missions.md and ``gh-bt behaviours`` are generated from the tables."""

from __future__ import annotations

from pathlib import Path

import pytest

from gh_bt.behaviours import registry
from gh_bt.trees.docs import registry_json, registry_markdown, registry_text
from gh_bt.trees.model import PARAMS

ROOT = Path(__file__).resolve().parents[2]


def test_docs_missions_md_is_up_to_date():
    committed = (ROOT / "docs" / "missions.md").read_text(encoding="utf-8")
    assert committed == registry_markdown(), (
        "docs/missions.md is out of date: run `gh-bt behaviours --markdown > docs/missions.md`"
    )


def _row(md: str, name: str, after: str = "") -> str:
    text = md[md.index(after) :] if after else md
    return next(line for line in text.splitlines() if line.startswith(f"| `{name}` |"))


@pytest.mark.parametrize("p", PARAMS, ids=lambda p: p.name)
def test_every_mission_parameter_is_documented_with_unit_bounds_and_default(p):
    row = _row(registry_markdown(), p.name, "## Mission parameters")
    cells = [c.strip() for c in row.strip("|").split(" | ")]
    assert cells[1] == (p.unit or "-")
    assert cells[2] == ("unset" if p.default is None else str(p.default))
    if p.max is not None:
        assert f"<= {p.max:g}" in cells[3]
    if p.min is not None:
        assert f"> {p.min:g}" in cells[3]
    for choice in p.choices:
        assert choice in cells[3]
    assert cells[4] == p.description.replace("|", "\\|")
    entry = next(e for e in registry_json()["params"] if e["name"] == p.name)
    assert entry == p.to_dict()


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_behaviour_is_documented_with_every_parameter_and_need(name):
    bt = registry()[name]
    md = registry_markdown()
    section = md[md.index(f"### `{name}` ({bt.kind})") :]
    section = section[: section.find("\n### ", 1) if "\n### " in section[1:] else len(section)]
    for p in bt.params:
        assert _row(section, p.name), (name, p.name)
    for sensor in bt.needs | bt.extra_needs:
        assert sensor in section.split("Needs fresh:")[1].splitlines()[0]
    assert name in registry_text()
