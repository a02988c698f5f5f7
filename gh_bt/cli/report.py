"""How the command line reports bad input: one located line per mistake on stderr and, with
``--json``, one JSON object on stdout.

The JSON object is ``{"error": {"file", "line", "column", "field", "message"}}`` for the first
mistake; when a file has several independent mistakes, ``"errors"`` lists every one of them (up
to :data:`gh_bt.errors.MAX_ERRORS`) in the same form. Keys that do not apply are null.
"""

from __future__ import annotations

import json
import sys
from typing import Any, TextIO

from gh_bt.errors import GhBtError, InputError, all_errors

__all__ = ["UsageError", "error_record", "report_error"]


class UsageError(GhBtError):
    """A bad command line (argparse's complaint); ``parser`` is the parser that refused it."""

    def __init__(self, message: str, parser: Any) -> None:
        super().__init__(message)
        self.message = message
        self.parser = parser


def error_record(exc: GhBtError) -> dict[str, Any]:
    """One mistake as the JSON error object's fields."""

    if isinstance(exc, InputError):
        loc = exc.location
        message = exc.message + (f" ({exc.hint})" if exc.hint else "")
        return {
            "file": loc.file if loc else None,
            "line": loc.line if loc else None,
            "column": loc.column if loc else None,
            "field": exc.field,
            "message": message,
        }
    if isinstance(exc, UsageError):
        return {
            "file": "<command line>",
            "line": None,
            "column": None,
            "field": None,
            "message": exc.message,
        }
    return {"file": None, "line": None, "column": None, "field": None, "message": str(exc)}


def report_error(
    exc: GhBtError, *, as_json: bool, out: TextIO | None = None, err: TextIO | None = None
) -> int:
    """Print ``exc`` (every mistake it holds) and return the exit status, 2."""

    out = out if out is not None else sys.stdout
    err = err if err is not None else sys.stderr
    errors = all_errors(exc)
    for one in errors:
        print(f"gh-bt: error: {one}", file=err)
    if as_json:
        doc: dict[str, Any] = {"error": error_record(errors[0])}
        if len(errors) > 1:
            doc["errors"] = [error_record(one) for one in errors]
        print(json.dumps(doc), file=out)
        out.flush()
    return 2
