"""One exception family per layer, all caught once by the CLI.

Every error a user can cause by giving the program data (a file, a wire, an argument) is a
:class:`GhBtError`. The CLI prints its one-line ``str()`` and exits with status 2; nothing below
the CLI prints tracebacks for these.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "MAX_ERRORS",
    "ConfigError",
    "DriverError",
    "GhBtError",
    "ImageError",
    "InputError",
    "Location",
    "MissionError",
    "SafetyStop",
    "all_errors",
]

#: At most this many mistakes of one file are reported together.
MAX_ERRORS = 20


@dataclass(frozen=True)
class Location:
    """Where in an input file something stands (1-based line and column)."""

    file: str
    line: int | None = None
    column: int | None = None

    def __str__(self) -> str:
        parts = [self.file]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)


class GhBtError(Exception):
    """Base of every error that the CLI reports as a clean message with exit status 2."""


class InputError(GhBtError):
    """Bad input data: a file that does not parse or does not match its schema.

    Attributes:
        message: what is wrong, in words a technician understands.
        location: file, line and column, when known.
        field: dotted path of the offending field (``params.speed_x``), when known.
        hint: what was expected or a "did you mean ...?" suggestion.
    """

    def __init__(
        self,
        message: str,
        location: Location | None = None,
        *,
        field: str | None = None,
        hint: str | None = None,
    ) -> None:
        self.message = message
        self.location = location
        self.field = field
        self.hint = hint
        super().__init__(str(self))

    def __str__(self) -> str:
        text = ""
        if self.location is not None:
            text += f"{self.location}: "
        if self.field:
            text += f"{self.field}: "
        text += self.message
        if self.hint:
            text += f" ({self.hint})"
        return text


def all_errors(exc: GhBtError) -> list[GhBtError]:
    """Every mistake ``exc`` stands for: its ``errors`` (several independent mistakes found in
    one file, the first being ``exc`` itself) or ``exc`` alone."""

    more: Sequence[GhBtError] = getattr(exc, "errors", ())
    return list(more) if more else [exc]


class ConfigError(InputError):
    """A robot, camera, world or hardware file is malformed."""


class MissionError(InputError):
    """A mission file is malformed or refers to unknown behaviours, subtrees or parameters."""


class ImageError(InputError):
    """A depth image cannot be read or is not a 16-bit single-channel depth image."""


class DriverError(GhBtError):
    """A hardware device cannot be opened, does not answer, or answers wrongly."""


class SafetyStop(GhBtError):
    """The safety governor stopped the robot; the message says why."""
