"""The ``gh-bt`` command line.

Each sub-command lives in its own module, which exposes ``register(subparsers)``; that adds one
parser whose ``func(args) -> int`` does the work. Errors the user can cause (:class:`GhBtError`)
are caught here, once: one readable line on stderr, exit status 2, no traceback.
"""

from __future__ import annotations

import os

# Perception and the filters work on arrays of some 10^4 elements, for which OpenBLAS's threads
# cost ten times more than they give (measured: 1.5 ms vs 0.16 ms for the same products on 2
# cores). Must be set before numpy loads; a value the user set is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import logging  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from gh_bt import __version__  # noqa: E402
from gh_bt.cli.report import UsageError, report_error  # noqa: E402
from gh_bt.errors import GhBtError  # noqa: E402

#: Modules that add sub-commands, in the order ``gh-bt --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "gh_bt.cli.run",
    "gh_bt.cli.missions",
    "gh_bt.cli.tune",
    "gh_bt.cli.eval",
    "gh_bt.cli.bench",
    "gh_bt.cli.sim",
    "gh_bt.cli.perceive",
    "gh_bt.cli.replay",
    "gh_bt.cli.probe",
    "gh_bt.cli.calibrate",
    "gh_bt.cli.survey",
    "gh_bt.cli.ros2",
)


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are raised (:class:`UsageError`), so that :func:`main` reports them
    like every other bad input: exit status 2, one line (and one JSON object with ``--json``)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message, self)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="gh-bt",
        description="Mission executive and control toolbox for pipe-rail greenhouse robots.",
    )
    parser.add_argument("--version", action="version", version=f"gh-bt {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import this module of behaviours before the mission is read (repeatable); "
        "installed packages list theirs under the entry-point group gh_bt.behaviours",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns its exit status. Ctrl-C at any point (while the command's
    libraries load, too) ends with one line and status 130."""

    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        from gh_bt.jit import compiled_calls_interruptible  # (light: no numba)

        with compiled_calls_interruptible():
            return _main(argv)
    except KeyboardInterrupt:
        print("gh-bt: interrupted", file=sys.stderr)
        return 130


def _main(argv: list[str]) -> int:
    as_json = "--json" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        exc.parser.print_usage(sys.stderr)
        return report_error(exc, as_json=as_json)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        from gh_bt.trees.plugins import Plugin, entry_point_plugins, load_plugins

        load_plugins([*entry_point_plugins(), *(Plugin(m) for m in args.plugin)])
        return int(func(args) or 0)
    except GhBtError as exc:
        return report_error(exc, as_json=bool(getattr(args, "json", False)))
    except BrokenPipeError:
        return 0
