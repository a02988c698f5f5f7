"""Every independent mistake of a mission file, not only the first.

The loader checks the parts of a file that do not depend on each other one by one (each
top-level section, each child node, each behaviour parameter) through :func:`attempt`, which
records a part's mistakes and lets the loader go on; :func:`raise_all` raises them together
at the end (the first, with ``errors`` holding all of them, at most
:data:`~gh_bt.errors.MAX_ERRORS`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from gh_bt.errors import MAX_ERRORS, Location, MissionError, all_errors

__all__ = ["Fatal", "Skip", "attempt", "mission_error", "raise_all"]

_T = TypeVar("_T")


def mission_error(
    message: str, where: Location | None, path: str, hint: str | None = None
) -> MissionError:
    """A located mistake at field path ``path`` ("" for none)."""

    return MissionError(message, where, field=path or None, hint=hint)


class Fatal(MissionError):
    """A mistake after which nothing more is checked (the tree is too big)."""


class Skip(MissionError):
    """A node that cannot be checked because of a mistake reported already (not reported)."""


def attempt(errors: list[MissionError], fn: Callable[[], _T], fallback: _T) -> _T:
    """``fn()``, or ``fallback`` with its mistakes added to ``errors``: the loader goes on to
    the next independent part (a child node, a parameter, a top-level section)."""

    try:
        return fn()
    except (Fatal, RecursionError):
        raise
    except Skip:
        return fallback
    except MissionError as exc:
        errors.extend(e for e in all_errors(exc) if isinstance(e, MissionError))
        return fallback


def raise_all(errors: list[MissionError]) -> None:
    """Raise the first mistake with ``errors``: every one (without repeats; a subtree used
    twice is checked twice), at most :data:`~gh_bt.errors.MAX_ERRORS`."""

    unique: dict[tuple[str, str, str], MissionError] = {}
    for e in errors:
        unique.setdefault((str(e.location), e.message, e.hint or ""), e)
    if unique:
        found = list(unique.values())[:MAX_ERRORS]
        found[0].errors = tuple(found)  # type: ignore[attr-defined]
        raise found[0]
