"""YAML loading that remembers where every key and value stands in the file.

``load_yaml`` returns plain Python containers whose mappings are :class:`LocDict` and whose
sequences are :class:`LocList`: ordinary ``dict``/``list`` subclasses that also carry the
:class:`~gh_bt.errors.Location` of themselves, of each key and of each value. Validation code uses
:func:`location_of` to point an error at the exact line and column.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Any

import yaml

from gh_bt.errors import ConfigError, InputError, Location


class LocDict(dict):  # type: ignore[type-arg]
    """A mapping from YAML with the location of itself, of its keys and of its values."""

    location: Location
    key_locations: dict[Any, Location]
    value_locations: dict[Any, Location]


class LocList(list):  # type: ignore[type-arg]
    """A sequence from YAML with the location of itself and of each item."""

    location: Location
    item_locations: list[Location]


def _loc(file: str, node: yaml.Node) -> Location:
    return Location(file, node.start_mark.line + 1, node.start_mark.column + 1)


class _Loader(yaml.SafeLoader):
    """SafeLoader that builds LocDict/LocList and refuses duplicate keys."""

    file_name = "<yaml>"
    error_class: type[InputError] = ConfigError

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> LocDict:  # type: ignore[override]
        self.flatten_mapping(node)
        result = LocDict()
        result.location = _loc(self.file_name, node)
        result.key_locations = {}
        result.value_locations = {}
        for key_node, value_node in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise self.error_class(
                    "a mapping key must be a plain value", _loc(self.file_name, key_node)
                ) from None
            if key in result:
                raise self.error_class(
                    f"duplicate key {key!r}",
                    _loc(self.file_name, key_node),
                    hint=f"first given at line {result.key_locations[key].line}",
                )
            result[key] = self.construct_object(value_node, deep=True)
            result.key_locations[key] = _loc(self.file_name, key_node)
            result.value_locations[key] = _loc(self.file_name, value_node)
        return result

    def construct_sequence(self, node: yaml.SequenceNode, deep: bool = False) -> LocList:  # type: ignore[override]
        result = LocList(self.construct_object(child, deep=True) for child in node.value)
        result.location = _loc(self.file_name, node)
        result.item_locations = [_loc(self.file_name, child) for child in node.value]
        return result


_Loader.add_constructor("tag:yaml.org,2002:map", _Loader.construct_mapping)
_Loader.add_constructor("tag:yaml.org,2002:seq", _Loader.construct_sequence)

if getattr(yaml, "__with_libyaml__", False):

    class _FastLoader(yaml.CSafeLoader):  # type: ignore[misc,name-defined]
        """The same constructors on libyaml's parser (several times faster); a file it refuses
        is parsed again by :class:`_Loader` for PyYAML's clearer message."""

        file_name = "<yaml>"
        error_class: type[InputError] = ConfigError
        construct_mapping = _Loader.construct_mapping
        construct_sequence = _Loader.construct_sequence

    _FastLoader.add_constructor("tag:yaml.org,2002:map", _FastLoader.construct_mapping)
    _FastLoader.add_constructor("tag:yaml.org,2002:seq", _FastLoader.construct_sequence)
    _LOADERS: tuple[type, ...] = (_FastLoader, _Loader)
else:
    _LOADERS = (_Loader,)


def loads_yaml(
    text: str, file_name: str = "<string>", error_class: type[InputError] = ConfigError
) -> Any:
    """Parse YAML text into location-carrying containers.

    Raises ``error_class`` (a :class:`~gh_bt.errors.InputError`) with the line and column of a
    syntax error or a duplicate key.
    """

    if len(_LOADERS) > 1:
        fast = type("_Bound", (_LOADERS[0],), {"file_name": file_name, "error_class": error_class})
        loader = fast(text)
        # a text libyaml refuses is parsed again below, for PyYAML's message
        with contextlib.suppress(yaml.YAMLError):
            try:
                return loader.get_single_data()
            finally:
                loader.dispose()
    loader_cls = type(
        "_BoundLoader", (_Loader,), {"file_name": file_name, "error_class": error_class}
    )
    loader = loader_cls(text)
    try:
        return loader.get_single_data()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = Location(file_name, mark.line + 1, mark.column + 1) if mark else Location(file_name)
        problem = exc.problem or exc.context or "invalid YAML"
        hint = syntax_hint(text, problem, mark.line if mark else None)
        raise error_class(f"invalid YAML: {problem}", where, hint=hint) from None
    except yaml.YAMLError as exc:
        raise error_class(f"invalid YAML: {exc}", Location(file_name)) from None
    finally:
        loader.dispose()


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def syntax_hint(text: str, problem: str, line: int | None) -> str | None:
    """A plain explanation of a YAML syntax error at 0-based ``line``: which line's indentation
    disagrees with which, a tab, or a ': ' inside a value. None when there is nothing to add."""

    lines = text.splitlines()
    if line is None or not 0 <= line < len(lines):
        return None
    here = lines[line]
    if "\t" in here[: _indent(here) + 1]:
        return f"line {line + 1} is indented with a tab: YAML indents with spaces only"
    above = next(
        (
            i
            for i in range(line - 1, -1, -1)
            if lines[i].strip() and not lines[i].lstrip().startswith("#")
        ),
        None,
    )
    if above is None:
        return None
    a, b = _indent(lines[above]), _indent(here)
    if "expected <block end>" in problem and a != b:
        return (
            f"line {line + 1} is indented {b} spaces but line {above + 1} above it {a}: the "
            "items of one list or mapping start in the same column"
        )
    if "mapping values are not allowed" in problem:
        if b > a:
            return (
                f"line {line + 1} is indented more than line {above + 1} ({b} spaces, not {a}), "
                f"so YAML reads it as part of line {above + 1}'s value: indent it like line "
                f"{above + 1}, or under a key that ends its line with ':'"
            )
        return "a value with ': ' in it must be quoted, or the key was indented too far"
    return None


def load_yaml(path: str | Path, error_class: type[InputError] = ConfigError) -> Any:
    """Read and parse a YAML file; a missing or unreadable file is an ``error_class`` too."""

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error_class("file not found", Location(str(path))) from None
    except IsADirectoryError:
        raise error_class("is a directory, expected a YAML file", Location(str(path))) from None
    except UnicodeDecodeError:
        raise error_class("not a UTF-8 text file", Location(str(path))) from None
    except OSError as exc:
        raise error_class(f"cannot read: {exc.strerror}", Location(str(path))) from None
    return loads_yaml(text, str(path), error_class)


def location_of(container: Any, key: Any = None, *, of_key: bool = False) -> Location | None:
    """The location of ``container[key]`` (or of the key itself), or of the container."""

    if key is None:
        return getattr(container, "location", None)
    if isinstance(container, LocDict):
        table = container.key_locations if of_key else container.value_locations
        return table.get(key, container.location)
    if isinstance(container, LocList) and isinstance(key, int):
        if 0 <= key < len(container.item_locations):
            return container.item_locations[key]
        return container.location
    return getattr(container, "location", None)


def is_finite_number(value: Any) -> bool:
    """True for int/float values that are finite (bool is not a number here)."""

    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
