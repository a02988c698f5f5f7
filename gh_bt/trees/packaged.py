"""The missions that come with gh-bt, and mission arguments that name one.

The repository's ``missions/`` folder is installed as the package ``gh_bt.missions`` (setup.py
maps it; the files are not copied), so an installed gh-bt finds them from any directory. A
mission argument is a path; a bare name such as ``thesis`` (or ``thesis.yaml``) that is not a
file in the current directory names a packaged mission. ``gh-bt missions`` lists them and
``gh-bt missions copy NAME [DEST]`` writes one out to edit, with the files it refers to by a
relative path beside it.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
from pathlib import Path
from typing import Any

from gh_bt.config import did_you_mean
from gh_bt.errors import Location, MissionError
from gh_bt.yamlio import LocDict, load_yaml

__all__ = [
    "PATH_FIELDS",
    "copy_mission",
    "missions_dir",
    "packaged_mission",
    "packaged_missions",
    "resolve_mission",
]

#: The mission fields whose values may be files, resolved relative to the mission file.
PATH_FIELDS: tuple[tuple[str, ...], ...] = (
    ("robot",),
    ("world",),
    ("params", "gains"),
    ("layout", "rail_geometry"),
)


def missions_dir() -> Path | None:
    """The packaged missions' folder: the installed package ``gh_bt.missions``, or in a source
    checkout that is not installed, the repository's ``missions/``."""

    try:
        spec = importlib.util.find_spec("gh_bt.missions")
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.submodule_search_locations:
        for location in spec.submodule_search_locations:
            if Path(location).is_dir():
                return Path(location)
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / "missions").is_dir():
        return checkout / "missions"
    return None


def packaged_missions() -> dict[str, Path]:
    """Every packaged mission by name (the file's stem), sorted by name."""

    folder = missions_dir()
    if folder is None:
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


def _name_of(arg: str) -> str | None:
    """The packaged name a bare argument can mean (``thesis``, ``thesis.yaml``), else None."""

    path = Path(arg)
    if len(path.parts) != 1 or arg.startswith("."):
        return None
    return path.stem if path.suffix in (".yaml", ".yml") else path.name


def packaged_mission(name: str) -> Path:
    """The file of packaged mission ``name``; a MissionError naming the packaged ones if none."""

    missions = packaged_missions()
    key = _name_of(name)
    if key is not None and key in missions:
        return missions[key]
    known = ", ".join(missions) or "none installed"
    raise MissionError(
        f"no packaged mission '{name}' (packaged: {known})",
        Location("<command line>"),
        hint=did_you_mean(key or name, list(missions)),
    )


def resolve_mission(arg: str | Path) -> Path:
    """The mission file an argument means: the path itself when it exists, else the packaged
    mission that a bare name (``thesis``, ``thesis.yaml``) names. A missing path with a folder
    in it stays a path (the loader says "file not found").

    Raises:
        MissionError: a bare name that is neither a file here nor a packaged mission (the
            message lists the packaged ones).
    """

    path = Path(arg)
    if path.exists():
        return path
    key = _name_of(str(arg))
    if key is None:
        return path
    missions = packaged_missions()
    if key in missions:
        return missions[key]
    raise MissionError(
        "file not found, and no packaged mission has that name "
        f"(packaged: {', '.join(missions) or 'none installed'})",
        Location(str(arg)),
        hint=did_you_mean(key, list(missions)),
    )


def _value_at(doc: Any, keys: tuple[str, ...]) -> Any:
    for key in keys:
        if not isinstance(doc, dict) or key not in doc:
            return None
        doc = doc[key]
    return doc


def copy_mission(name: str, dest: str | Path | None = None, *, force: bool = False) -> Path:
    """Write packaged mission ``name`` to ``dest`` (a file, or a folder to put ``NAME.yaml``
    in; default ``./NAME.yaml``) and the files it names by a relative path (:data:`PATH_FIELDS`)
    beside it, at the same relative places. Returns the written mission file.

    Raises:
        MissionError: no such packaged mission, or the target exists (unless ``force``).
    """

    source = packaged_mission(name)
    target = Path(dest) if dest is not None else Path(source.name)
    if target.is_dir() or str(dest).endswith(("/", os.sep)):
        target = target / source.name
    if target.exists() and not force:
        raise MissionError(
            "file exists; give another destination or --force", Location(str(target))
        )
    doc = load_yaml(source, MissionError)
    extra: list[tuple[Path, Path]] = []
    for keys in PATH_FIELDS:
        value = _value_at(doc, keys) if isinstance(doc, LocDict) else None
        if not isinstance(value, str) or Path(value).is_absolute():
            continue
        referred = source.parent / value
        if referred.is_file():
            extra.append((referred, target.parent / value))
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)
    for src, dst in extra:
        if not dst.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    return target
