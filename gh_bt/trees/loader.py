"""The mission YAML loader: file -> validated :class:`~gh_bt.trees.mission.Mission`.

The whole file is checked before anything can run: the layout, the parameters, every node of the
tree and of every subtree (each subtree is also expanded once on its own with its defaults, so
an error or a cycle in a subtree is found even when no tree uses it). Every error is a
:class:`~gh_bt.errors.MissionError` naming the file, line and column, the node's path in the
tree (``tree.sequence.children[2].align_y.speed_m_s``), what was expected and, for a misspelt
name, the closest known one.

Node grammar (see docs/missions.md; the kinds, their options and their child fields are the
table :data:`gh_bt.trees.kinds.KINDS`, the behaviours the registry)::

    node := BEHAVIOUR                       # a behaviour with its default parameters
          | {BEHAVIOUR: {param: value, ..., name: "display name"}}
          | {COMPOSITE: [node, ...]}        # sequence, selector, parallel
          | {COMPOSITE: {option: value, ..., name: str, children: [node, ...]}}
          | {DECORATOR: {option: value, ..., name: str, SLOT: node, ...}}
          | {subtree: NAME} | {subtree: {name: NAME, params: {arg: value}}}

Inside a subtree, a parameter value written ``$arg`` takes the subtree argument ``arg``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from gh_bt.behaviours import registry
from gh_bt.behaviours.schema import BehaviourType, Param
from gh_bt.config import Section, did_you_mean, type_name
from gh_bt.control.laws import load_gains
from gh_bt.errors import Location, MissionError
from gh_bt.trees.collect import Fatal, Skip, attempt, raise_all
from gh_bt.trees.collect import mission_error as _err
from gh_bt.trees.kinds import COMPOSITE, KINDS, SUBTREE, NodeKind, NodeSpec
from gh_bt.trees.mission import Layout, Mission
from gh_bt.trees.model import MissionParams
from gh_bt.trees.packaged import resolve_mission
from gh_bt.trees.subtrees import SubtreeDef, subtree_defs
from gh_bt.yamlio import LocDict, LocList, load_yaml, loads_yaml, location_of

__all__ = ["MAX_NODES", "load_mission", "loads_mission", "parse_mission"]

TOP_LEVEL = ("name", "description", "layout", "robot", "world", "params", "subtrees", "tree")
MAX_NODES = 5000


@dataclass
class _Scope:
    file: str
    subtrees: dict[str, SubtreeDef]
    stack: tuple[str, ...] = ()
    args: dict[str, tuple[Any, Location]] = field(default_factory=dict)
    counter: list[int] = field(default_factory=lambda: [0])
    #: every independent mistake found so far (shared by the scopes of one file)
    errors: list[MissionError] = field(default_factory=list)
    #: subtrees whose definition is wrong: their uses are not checked again
    broken: set[str] = field(default_factory=set)


def _substitute(body: Any, scope: _Scope, path: str) -> Any:
    """A copy of a mapping body with ``$arg`` strings replaced by the subtree's arguments."""

    if not isinstance(body, dict):
        return body
    out = LocDict()
    out.location = getattr(body, "location", Location(scope.file))
    out.key_locations = dict(getattr(body, "key_locations", {}))
    out.value_locations = dict(getattr(body, "value_locations", {}))
    for key, value in body.items():
        if isinstance(value, str) and value.startswith("$"):
            ref = value[1:]
            if ref not in scope.args:
                where = location_of(body, key)
                if not scope.stack:
                    raise _err(
                        f"'{value}' refers to a subtree argument, but this node is not inside a subtree",
                        where,
                        f"{path}.{key}",
                    )
                known = sorted(scope.args)
                raise _err(
                    f"unknown subtree argument '{value}' in subtree '{scope.stack[-1]}'",
                    where,
                    f"{path}.{key}",
                    hint=did_you_mean(ref, known)
                    or (
                        f"declared arguments: {', '.join(known)}"
                        if known
                        else "declare it under params:"
                    ),
                )
            value, where = scope.args[ref]
            out.value_locations[key] = where
        out[key] = value
    return out


def _read_param(sec: Section, p: Param) -> Any:
    value = sec.raw(p.name)
    if value is None:
        if p.optional:
            return None
        raise sec.error(
            p.name, f"expected a {p.type}{f' in {p.unit}' if p.unit else ''}, got nothing (null)"
        )
    return p.read(sec)


def _body_section(body: Any, where: Location, path: str, scope: _Scope, what: str) -> Section:
    if body is None:
        body = LocDict()
        body.location = where
        body.key_locations = {}
        body.value_locations = {}
    if not isinstance(body, dict):
        raise _err(
            f"expected the options of {what} as a mapping, got {type_name(body)}", where, path
        )
    return Section(_substitute(body, scope, path), path, scope.file, MissionError, location=where)


def _children(sec: Section, key: str, scope: _Scope) -> tuple[NodeSpec, ...]:
    items = sec.raw(key)
    where = sec.where(key)
    path = sec.field_path(key)
    if not isinstance(items, list):
        raise _err(f"expected a list of child nodes, got {type_name(items)}", where, path)
    if not items:
        raise _err("expected at least one child node, got an empty list", where, path)
    children = []
    for i, item in enumerate(items):
        at = location_of(items, i) if isinstance(items, LocList) else where
        child = attempt(scope.errors, partial(_parse_node, item, at, f"{path}[{i}]", scope), None)
        if child is not None:
            children.append(child)
    return tuple(children)


def _child(sec: Section, key: str, scope: _Scope) -> NodeSpec:
    if not sec.has(key):
        raise _err(
            f"missing required field '{key}' (the node to run)", sec.location, sec.field_path(key)
        )
    return _parse_node(sec.raw(key), sec.where(key), sec.field_path(key), scope)


def _name(sec: Section, default: str) -> str:
    name = sec.string("name", default)
    if not name.strip():
        raise sec.error("name", "expected a non-empty name")
    return name


def _parse_control(
    kind: NodeKind, body: Any, where: Location, path: str, scope: _Scope
) -> NodeSpec:
    """A control node: its options and its children, as its entry in KINDS says."""

    composite = kind.family == COMPOSITE
    if composite and isinstance(body, list):
        wrapper = LocDict(children=body)
        wrapper.location = where
        wrapper.key_locations = {"children": where}
        wrapper.value_locations = {"children": where}
        body = wrapper
    what = f"a {kind.name}" if composite else f"a {kind.name} decorator"
    sec = _body_section(body, where, path, scope, what)
    name = _name(sec, kind.name)
    options = {p.name: p.read(sec) for p in kind.options}
    if composite:
        children = _children(sec, kind.slots[0], scope)
    else:
        children = tuple(_child(sec, slot, scope) for slot in kind.slots)
    sec.finish()
    return NodeSpec(
        kind.name, kind.name, name, options, children, where, scope.stack[-1] if scope.stack else ""
    )


def _parse_behaviour(
    bt: BehaviourType, body: Any, where: Location, path: str, scope: _Scope
) -> NodeSpec:
    sec = _body_section(body, where, path, scope, f"behaviour '{bt.name}'")
    name = _name(sec, bt.name)
    options: dict[str, Any] = {}
    for p in bt.params:  # each parameter's mistake is reported on its own
        if p.required and not sec.has(p.name):
            scope.errors.append(
                _err(
                    f"behaviour '{bt.name}' needs the parameter '{p.name}'"
                    + (f" ({p.description})" if p.description else ""),
                    where,
                    f"{path}.{p.name}",
                )
            )
        elif sec.has(p.name):
            value = attempt(scope.errors, partial(_read_param, sec, p), Skip)
            if value is not Skip:
                options[p.name] = value
    for p in bt.params:  # mark every schema key as known for the did-you-mean in finish()
        sec.raw(p.name, None)
    attempt(scope.errors, sec.finish, None)
    return NodeSpec(
        "behaviour", bt.name, name, options, (), where, scope.stack[-1] if scope.stack else ""
    )


def _parse_subtree_use(body: Any, where: Location, path: str, scope: _Scope) -> NodeSpec:
    if isinstance(body, str):
        name, args_body, args_where = body, None, where
    elif isinstance(body, dict):
        sec = _body_section(body, where, path, scope, "a subtree use")
        name = sec.string("name")
        args_body = sec.raw("params", None)
        args_where = sec.where("params")
        sec.finish()
    else:
        raise _err(
            f"expected a subtree name or {{name: ..., params: ...}}, got {type_name(body)}",
            where,
            path,
        )
    if name in scope.broken:
        raise Skip("its definition is wrong", where, field=path)
    if name not in scope.subtrees:
        known = sorted(scope.subtrees)
        raise _err(
            f"unknown subtree '{name}'",
            where,
            path,
            hint=did_you_mean(name, known)
            or (f"defined subtrees: {', '.join(known)}" if known else "define it under subtrees:"),
        )
    if name in scope.stack:
        members = scope.stack[scope.stack.index(name) :]
        scope.broken.update(members)  # one cycle, one error: its other members are not reported
        chain = " -> ".join((*members, name))
        raise _err(f"subtree cycle: {chain}", where, path, hint="a subtree cannot use itself")
    definition = scope.subtrees[name]
    args: dict[str, tuple[Any, Location]] = {
        k: (v, location_of(definition.args, k) or definition.location)
        for k, v in definition.args.items()
    }
    if args_body is not None:
        if not isinstance(args_body, dict):
            raise _err(
                f"expected subtree arguments as a mapping, got {type_name(args_body)}",
                args_where,
                f"{path}.params",
            )
        args_body = _substitute(args_body, scope, f"{path}.params")
        for k, v in args_body.items():
            if k not in args:
                raise _err(
                    f"subtree '{name}' has no argument '{k}'",
                    location_of(args_body, k, of_key=True),
                    f"{path}.params.{k}",
                    hint=did_you_mean(str(k), args)
                    or (f"its arguments: {', '.join(args)}" if args else "it takes none"),
                )
            args[k] = (v, location_of(args_body, k) or args_where)
    inner = _Scope(
        scope.file,
        scope.subtrees,
        (*scope.stack, name),
        args,
        scope.counter,
        scope.errors,
        scope.broken,
    )
    return _parse_node(definition.tree, definition.tree_location, f"subtrees.{name}.tree", inner)


def _parse_node(value: Any, where: Location | None, path: str, scope: _Scope) -> NodeSpec:
    where = where or Location(scope.file)
    scope.counter[0] += 1
    if scope.counter[0] > MAX_NODES:
        raise Fatal(f"the tree expands to more than {MAX_NODES} nodes", where, field=path or None)
    if isinstance(value, str):
        key, body = value, None
    elif isinstance(value, dict):
        if not value:
            raise _err("empty node: expected a behaviour name or a composite", where, path)
        if len(value) > 1:
            keys = ", ".join(str(k) for k in value)
            raise _err(
                f"a node is a mapping with one key (its type), got {len(value)} keys: {keys}",
                where,
                path,
                hint="indent the parameters under the behaviour name",
            )
        key, body = next(iter(value.items()))
        where = location_of(value, key, of_key=True) or where
    elif value is None:
        raise _err("empty node: expected a behaviour name or a composite, got nothing", where, path)
    else:
        raise _err(
            f"expected a node (a behaviour name or a mapping), got {type_name(value)}", where, path
        )
    if not isinstance(key, str):
        raise _err(f"expected a node type name, got {type_name(key)}", where, path)
    node_path = f"{path}.{key}"
    kind = KINDS.get(key)
    if kind is not None and kind.family == SUBTREE:
        return _parse_subtree_use(body, where, node_path, scope)
    if kind is not None:
        return _parse_control(kind, body, where, node_path, scope)
    types = registry()
    if key in types:
        return _parse_behaviour(types[key], body, where, node_path, scope)
    if key in scope.subtrees:
        raise _err(
            f"'{key}' is a subtree, not a behaviour",
            where,
            path,
            hint=f"write it as 'subtree: {key}'",
        )
    known = [*types, *KINDS, *scope.subtrees]
    parts = [part.strip() for part in key.split(" - ")]
    if len(parts) > 1 and all(part in known for part in parts):  # "- a\n    - b" reads "a - b"
        hint = (
            "this looks like two list items on one line: YAML read the over-indented "
            f"'- {parts[1]}' as part of '{parts[0]}'; start every item of the list in the same column"
        )
    else:
        hint = did_you_mean(key, known) or "see `gh-bt behaviours`"
    raise _err(f"unknown behaviour or node type '{key}'", where, path, hint=hint)


def parse_mission(data: Any, file: str) -> Mission:
    """Validate loaded YAML data (from :func:`gh_bt.yamlio.load_yaml`) into a :class:`Mission`."""

    if data is None:
        raise MissionError("the file is empty, expected a mission mapping", Location(file))
    if not isinstance(data, dict):
        raise MissionError(
            f"expected a mission mapping (layout:, params:, tree:), got {type_name(data)}",
            location_of(data) or Location(file, 1, 1),
        )
    sec = Section(data, "", file, MissionError)
    scope = _Scope(file, {})
    errors = scope.errors  # every independent mistake: each section, node and parameter

    def _robot() -> str:
        robot = sec.string("robot", "thesis")
        if "/" in robot or robot.endswith((".yaml", ".yml")):
            robot_path = Path(robot)
            if not robot_path.is_absolute():
                robot_path = Path(file).parent / robot_path
            robot = str(robot_path)
        return robot

    name = attempt(errors, partial(sec.string, "name", Path(file).stem), Path(file).stem)
    description = attempt(errors, partial(sec.string, "description", ""), "")
    layout = attempt(errors, lambda: Layout.from_section(sec.section("layout")), Layout())
    robot = attempt(errors, _robot, "thesis")
    world = attempt(errors, partial(sec.path_value, "world", None), None)
    params = attempt(
        errors, lambda: MissionParams.from_section(sec.section("params", {})), MissionParams()
    )
    defs = attempt(errors, partial(subtree_defs, sec, errors, scope.broken), {})
    scope.subtrees = defs
    tree = sec.raw("tree", None)
    attempt(errors, sec.finish, None)
    root = None
    if tree in (None, {}, []):
        errors.append(
            MissionError(
                "the tree is empty: expected a tree: node (a behaviour or a composite)",
                sec.where("tree") if sec.has("tree") else sec.location,
                field="tree",
            )
        )
    else:
        root = attempt(errors, partial(_parse_node, tree, sec.where("tree"), "tree", scope), None)
    for sub in defs.values():  # check every subtree alone, with its default arguments
        alone = _Scope(file, defs, errors=errors, broken=scope.broken)
        use = {"subtree": sub.name}
        attempt(
            errors, partial(_parse_node, use, sub.location, f"subtrees.{sub.name}", alone), None
        )
    raise_all(errors)
    assert root is not None
    return Mission(name, Path(file), layout, robot, params, root, world, tuple(defs), description)


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file (or the packaged mission a bare name such as
    ``thesis`` names, :func:`gh_bt.trees.packaged.resolve_mission`); raises
    :class:`~gh_bt.errors.MissionError` on any fault.

    The robot description it names is loaded too (a bad robot file is a
    :class:`~gh_bt.errors.ConfigError` naming that file).
    """

    path = resolve_mission(path)  # a bare name such as "thesis" names a packaged mission
    mission = parse_mission(load_yaml(path, MissionError), str(path))
    from gh_bt.description import RobotDescription

    _check_robot_fits(mission, RobotDescription.load(mission.robot))
    if mission.world is not None and not mission.world.exists():
        raise MissionError(
            "world file not found", Location(str(path)), field="world", hint=str(mission.world)
        )
    _check_gains(mission)
    return mission


def loads_mission(text: str, file: str = "<mission>") -> Mission:
    """Validate mission YAML text (no robot, world or gains file checks): for tests and tools."""

    return parse_mission(loads_yaml(text, file, MissionError), file)


def _check_robot_fits(mission: Mission, description: Any) -> None:
    """Refuse a site whose rail the robot cannot run on (:meth:`RobotDescription.rail_misfit`:
    the rail-wheel gauge within 10 mm, the proximity sensor over the pipe and in range)."""

    lay = mission.layout
    why = description.rail_misfit(lay.rail_geometry)
    if why is None:
        return
    if lay.rail_geometry_from is None:
        why += " (layout.rail_geometry is not set: the thesis's rail)"
    raise MissionError(
        f"robot '{mission.robot}' cannot run on this rail: {why}",
        lay.rail_geometry_where or Location(str(mission.source)),
        field="layout.rail_geometry",
        hint="use the robot file built for this greenhouse's rails (robot:), or check the "
        "rail geometry",
    )


def _check_gains(mission: Mission) -> None:
    """Refuse a gains file that does not load (only when some correction uses the PID)."""

    uses_pid = mission.params.controller == "pid" or any(
        n.options.get("controller") == "pid" for n in mission.tree.iterate()
    )
    if not uses_pid:
        return

    load_gains(mission.params.gains, mission.source)
