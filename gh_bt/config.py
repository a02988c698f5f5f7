"""Typed, located reading of YAML sections with clear errors.

A :class:`Section` wraps one mapping of a loaded YAML file. Each accessor reads one field, checks
its type and range and returns it; an error names the file, line, column, the dotted field path
and what was expected. :meth:`Section.finish` refuses keys nobody asked for, with a
"did you mean ...?" hint, so a typo never silently falls back to a default.

Typical use::

    sec = Section.from_file("robot.yaml")
    mass = sec.number("mass_kg", min=1.0, unit="kg")
    wheels = sec.section("outer_wheels")
    radius = wheels.number("diameter_m", min=0.01) / 2
    wheels.finish()
    sec.finish()
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from gh_bt.errors import ConfigError, InputError, Location
from gh_bt.yamlio import LocDict, LocList, load_yaml, location_of

_REQUIRED: Any = object()


def did_you_mean(name: str, choices: Iterable[str]) -> str | None:
    """A "did you mean X?" hint for the closest known name, or None."""

    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f"did you mean {close[0]}?" if close else None


def type_name(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return type(value).__name__


class Section:
    """One YAML mapping being read field by field.

    Args:
        data: the mapping (ideally a :class:`~gh_bt.yamlio.LocDict`).
        path: dotted name of this section for messages ("" for the top level).
        file: file name for messages when ``data`` carries no location.
        error_class: the :class:`~gh_bt.errors.InputError` subclass to raise.
    """

    def __init__(
        self,
        data: Any,
        path: str = "",
        file: str = "<input>",
        error_class: type[InputError] = ConfigError,
        location: Location | None = None,
    ) -> None:
        self.path = path
        self.file = file
        self.error_class = error_class
        where = location or location_of(data) or Location(file)
        if not isinstance(data, dict):
            raise error_class(
                f"expected a mapping, got {type_name(data)}", where, field=path or None
            )
        self.data = data
        self.location = where
        self._used: set[str] = set()

    @classmethod
    def from_file(cls, path: str | Path, error_class: type[InputError] = ConfigError) -> Section:
        data = load_yaml(path, error_class)
        if data is None:
            raise error_class("the file is empty, expected a mapping", Location(str(path)))
        return cls(data, "", str(path), error_class)

    # -- helpers ---------------------------------------------------------------------------
    def field_path(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def where(self, key: str | None = None, *, of_key: bool = False) -> Location:
        if key is None or key not in self.data:
            return self.location
        return location_of(self.data, key, of_key=of_key) or self.location

    def error(self, key: str | None, message: str, hint: str | None = None) -> InputError:
        return self.error_class(
            message,
            self.where(key),
            field=self.field_path(key) if key else (self.path or None),
            hint=hint,
        )

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _REQUIRED) -> Any:
        """The value as it is, marked used; a missing required key is an error."""

        self._used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                # a misspelt key explains the missing one better than "missing"
                spare = [str(k) for k in self.data if k not in self._used]
                close = difflib.get_close_matches(key, spare, n=1, cutoff=0.75)
                if close:
                    raise self.error_class(
                        f"unknown field '{close[0]}'",
                        self.where(close[0], of_key=True),
                        field=self.field_path(close[0]),
                        hint=f"did you mean {key}?",
                    )
                raise self.error_class(
                    f"missing required field '{key}'",
                    self.location,
                    field=self.field_path(key),
                )
            return default
        return self.data[key]

    # -- typed accessors -------------------------------------------------------------------
    def number(
        self,
        key: str,
        default: Any = _REQUIRED,
        *,
        min: float | None = None,
        max: float | None = None,
        exclusive_min: bool = False,
        unit: str | None = None,
    ) -> float:
        """A finite number (int or float), optionally range-checked. Returns float."""

        value = self.raw(key, default)
        if key not in self.data:
            return value
        unit_text = f" in {unit}" if unit else ""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"expected a number{unit_text}, got {type_name(value)}")
        if not math.isfinite(value):
            raise self.error(key, f"expected a finite number{unit_text}, got {value}")
        if min is not None and (value <= min if exclusive_min else value < min):
            op = ">" if exclusive_min else ">="
            raise self.error(key, f"expected a number {op} {min}{unit_text}, got {value}")
        if max is not None and value > max:
            raise self.error(key, f"expected a number <= {max}{unit_text}, got {value}")
        return float(value)

    def positive(
        self,
        key: str,
        default: Any = _REQUIRED,
        *,
        unit: str | None = None,
        max: float | None = None,
    ) -> float:
        return self.number(key, default, min=0.0, exclusive_min=True, unit=unit, max=max)

    def integer(
        self, key: str, default: Any = _REQUIRED, *, min: int | None = None, max: int | None = None
    ) -> int:
        value = self.raw(key, default)
        if key not in self.data:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected a whole number, got {type_name(value)} {value!r}")
        if min is not None and value < min:
            raise self.error(key, f"expected a whole number >= {min}, got {value}")
        if max is not None and value > max:
            raise self.error(key, f"expected a whole number <= {max}, got {value}")
        return int(value)

    def boolean(self, key: str, default: Any = _REQUIRED) -> bool:
        value = self.raw(key, default)
        if key in self.data and not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {type_name(value)} {value!r}")
        return value

    def string(
        self, key: str, default: Any = _REQUIRED, *, choices: Sequence[str] | None = None
    ) -> str:
        value = self.raw(key, default)
        if key not in self.data:
            return value
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {type_name(value)}")
        if choices is not None and value not in choices:
            raise self.error(
                key,
                f"expected one of {', '.join(choices)}, got {value!r}",
                hint=did_you_mean(value, choices),
            )
        return value

    def path_value(self, key: str, default: Any = _REQUIRED) -> Path:
        """A file path, resolved relative to the directory of this section's file."""

        value = self.string(key, default)
        if value is None:
            return value
        path = Path(value)
        if not path.is_absolute():
            path = Path(self.file).parent / path
        return path

    def section(self, key: str, default: Any = _REQUIRED) -> Section:
        value = self.raw(key, default)
        if key not in self.data and value is not _REQUIRED:
            value = LocDict(value or {})
            value.location = self.location
            value.key_locations = {}
            value.value_locations = {}
        return Section(
            value,
            self.field_path(key),
            self.file,
            self.error_class,
            location=self.where(key),
        )

    def sequence(self, key: str, default: Any = _REQUIRED) -> list[Any]:
        value = self.raw(key, default)
        if key in self.data and not isinstance(value, list):
            raise self.error(key, f"expected a list, got {type_name(value)}")
        return value

    def number_list(
        self, key: str, default: Any = _REQUIRED, *, length: int | None = None
    ) -> list[float]:
        value = self.sequence(key, default)
        if key not in self.data:
            return value
        if length is not None and len(value) != length:
            raise self.error(key, f"expected a list of {length} numbers, got {len(value)} items")
        out = []
        for i, item in enumerate(value):
            if (
                isinstance(item, bool)
                or not isinstance(item, int | float)
                or not math.isfinite(item)
            ):
                where = location_of(value, i) if isinstance(value, LocList) else self.where(key)
                raise self.error_class(
                    f"expected a finite number, got {type_name(item)}",
                    where,
                    field=f"{self.field_path(key)}[{i}]",
                )
            out.append(float(item))
        return out

    def finish(self) -> None:
        """Refuse every key that no accessor read, naming the closest known key."""

        for key in self.data:
            if key not in self._used:
                known = sorted(self._used)
                raise self.error_class(
                    f"unknown field '{key}'",
                    self.where(key, of_key=True),
                    field=self.field_path(str(key)),
                    hint=did_you_mean(str(key), known)
                    or (f"known fields: {', '.join(known)}" if known else None),
                )
