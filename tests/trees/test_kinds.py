"""The one table of node kinds: every kind is accepted by the loader with its options, built by
the builder into the py_trees node it stands for, and documented."""

from __future__ import annotations

import py_trees
import pytest
import yaml

from gh_bt.errors import MissionError
from gh_bt.testing import FakeRobot, context
from gh_bt.trees import loads_mission
from gh_bt.trees.build import build_tree
from gh_bt.trees.docs import registry_json, registry_markdown
from gh_bt.trees.kinds import COMPOSITE, KINDS, SUBTREE, NodeKind
from gh_bt.trees.nodes import ClockTimeout, ForEachRail, Recovery

#: the py_trees class every built kind must give (a kind missing here fails the tests)
BUILT = {
    "sequence": py_trees.composites.Sequence,
    "selector": py_trees.composites.Selector,
    "parallel": py_trees.composites.Parallel,
    "retry": py_trees.decorators.Retry,
    "repeat": py_trees.decorators.Repeat,
    "timeout": ClockTimeout,
    "for_each_rail": ForEachRail,
    "inverter": py_trees.decorators.Inverter,
    "guard": py_trees.composites.Sequence,
    "recovery": Recovery,
}
BUILT_KINDS = [k for k in KINDS.values() if k.family != SUBTREE]


def _value(kind: NodeKind, name: str) -> str:
    p = next(p for p in kind.options if p.name == name)
    if p.choices:
        return p.choices[-1]
    if p.type == "boolean":
        return "false"
    return str(int(p.min) + 2 if p.type == "integer" else 2.5)


def _node(kind: NodeKind, with_options: bool, drop: str = "", slots: bool = True) -> str:
    """The YAML of a node of ``kind`` (a flow mapping), without the option ``drop``."""

    fields = [
        f"{p.name}: {_value(kind, p.name)}"
        for p in kind.options
        if (with_options or p.required) and p.name != drop
    ]
    if slots:
        if kind.family == COMPOSITE:
            fields.append("children: [wait, wait]")
        else:
            fields += [f"{s}: wait" for s in kind.slots]
    return f"{{{kind.name}: {{{', '.join(fields)}}}}}"


def _load(node: str):
    layout = "layout: {rails: 2, rail_pitch_m: 1.6, rail_length_m: 10, next_rail: left}"
    return loads_mission(f"{layout}\ntree: {node}\n", "m.yaml")


def test_every_kind_is_in_the_table_and_the_builder_expectations():
    assert set(BUILT) == {k.name for k in BUILT_KINDS}
    assert [k for k in KINDS.values() if k.family == SUBTREE] == [KINDS["subtree"]]
    assert all(k.build is not None for k in BUILT_KINDS) and KINDS["subtree"].build is None


@pytest.mark.parametrize("kind", BUILT_KINDS, ids=lambda k: k.name)
def test_every_kind_is_loaded_with_its_options_and_built(kind):
    spec = _load(_node(kind, with_options=True)).tree
    assert (spec.kind, spec.type, spec.name) == (kind.name, kind.name, kind.name)
    assert set(spec.options) == {p.name for p in kind.options}
    for p in kind.options:
        assert spec.options[p.name] == yaml.safe_load(_value(kind, p.name)), p.name
    assert len(spec.children) == (2 if kind.family == COMPOSITE else len(kind.slots))
    node = build_tree(spec, context(FakeRobot()))
    assert type(node) is BUILT[kind.name]
    assert node.name == kind.name
    built_children = node.children if node.children else [node.decorated]
    assert len(built_children) == len(spec.children)


@pytest.mark.parametrize("kind", BUILT_KINDS, ids=lambda k: k.name)
def test_every_option_has_its_default_or_is_required(kind):
    spec = _load(_node(kind, with_options=False)).tree
    for p in kind.options:
        if p.required:
            assert p.name in spec.options
            with pytest.raises(MissionError, match=rf"{kind.name}.{p.name}.*missing required"):
                _load(_node(kind, with_options=False, drop=p.name))
        else:
            assert spec.options[p.name] == p.default


@pytest.mark.parametrize("kind", BUILT_KINDS, ids=lambda k: k.name)
def test_every_kind_refuses_an_unknown_option_and_missing_children(kind):
    node = _node(kind, with_options=True).replace(": {", ": {colour: red, ", 1)
    with pytest.raises(MissionError, match=r"unknown field 'colour'"):
        _load(node)
    slot = "children" if kind.family == COMPOSITE else kind.slots[0]
    with pytest.raises(MissionError, match=rf"{kind.name}.{slot}"):
        _load(_node(kind, with_options=True, slots=False))


def test_a_composite_takes_a_plain_list_of_children():
    for kind in (k for k in BUILT_KINDS if k.family == COMPOSITE):
        spec = _load(f"{{{kind.name}: [wait, wait]}}").tree
        assert [c.type for c in spec.children] == ["wait", "wait"]


@pytest.mark.parametrize("kind", KINDS.values(), ids=lambda k: k.name)
def test_every_kind_is_documented_with_its_options_and_child_fields(kind):
    md = registry_markdown()
    row = next(line for line in md.splitlines() if line.startswith(f"| `{kind.name}` |"))
    assert kind.summary.replace("|", "\\|") in row
    for name in [*(p.name for p in kind.options), *kind.slots]:
        assert f"`{name}" in row, (kind.name, name)
    entry = next(n for n in registry_json()["node_types"] if n["name"] == kind.name)
    assert entry == {"name": kind.name, "options": kind.usage_text(), "summary": kind.summary}


def test_a_subtree_use_is_expanded_by_the_loader():
    text = (
        "layout: {rails: 1, rail_pitch_m: 1.6, rail_length_m: 10}\n"
        "subtrees:\n  pause:\n    tree: wait\ntree: {subtree: pause}\n"
    )
    spec = loads_mission(text, "m.yaml").tree
    assert (spec.kind, spec.type, spec.subtree) == ("behaviour", "wait", "pause")
