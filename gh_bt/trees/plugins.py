"""Behaviours from other packages: plugins that register their own behaviour types.

A plugin is a Python module that registers behaviours with
:func:`gh_bt.behaviours.schema.register` when it is imported. gh-bt imports two kinds:

* the modules an installed package lists under the entry-point group ``gh_bt.behaviours``
  (:data:`ENTRY_POINT_GROUP`), for every ``gh-bt`` command; in the package's pyproject.toml::

      [project.entry-points."gh_bt.behaviours"]
      spraying = "greenhouse_spraying.behaviours"

* the modules named with ``gh-bt --plugin MODULE`` (repeatable), imported after those and before
  the mission is read; a module in the current directory is found too.

A plugin that fails to import, or that registers a name a behaviour or a node kind already
has, is a :class:`PluginError` naming the plugin (the CLI prints one line and exits 2).
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass

from gh_bt.errors import GhBtError

__all__ = ["ENTRY_POINT_GROUP", "Plugin", "PluginError", "entry_point_plugins", "load_plugins"]

#: The entry-point group an installed package lists its behaviour modules under.
ENTRY_POINT_GROUP = "gh_bt.behaviours"


class PluginError(GhBtError):
    """A plugin module failed to import or registered a name that is taken."""


@dataclass(frozen=True)
class Plugin:
    """One plugin module to import.

    Attributes:
        module: the dotted module name.
        origin: where it was named: ``--plugin`` or ``entry point NAME (DISTRIBUTION)``.
    """

    module: str
    origin: str = "--plugin"

    def label(self) -> str:
        return f"plugin {self.module!r} ({self.origin})"


def entry_point_plugins() -> list[Plugin]:
    """The plugin modules installed packages list under :data:`ENTRY_POINT_GROUP`."""

    from importlib.metadata import entry_points

    out = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        where = f"entry point {ep.name}" + (f" of {dist.name}" if dist is not None else "")
        out.append(Plugin(ep.module, where))
    return out


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def load_plugins(plugins: Iterable[Plugin]) -> list[str]:
    """Import every plugin; returns the behaviour names they registered, in order.

    Raises:
        PluginError: a plugin failed to import (any exception while importing it), or it
            registered a behaviour under the name of a node kind (``sequence``, ``retry``,
            ...). A name that another behaviour has is refused by ``register`` itself.
    """

    from gh_bt.behaviours import registry
    from gh_bt.trees.kinds import KINDS

    reg = registry()  # the built-in behaviours are registered first
    added: list[str] = []
    for plugin in plugins:
        before = set(reg)
        cwd = os.getcwd()
        sys.path.insert(0, cwd)
        try:
            importlib.import_module(plugin.module)
        except Exception as exc:
            raise PluginError(f"{plugin.label()} could not be loaded: {_first_line(exc)}") from exc
        finally:
            sys.path.remove(cwd)
        new = [name for name in reg if name not in before]
        clash = sorted(name for name in new if name in KINDS)
        if clash:
            for name in new:
                del reg[name]
            raise PluginError(
                f"{plugin.label()} registers {', '.join(map(repr, clash))}, the name of a node kind"
            )
        added.extend(new)
    return added
