"""Plugins: behaviours of an own package, registered both ways (entry point, --plugin), their
errors, and the worked example of docs/extending.md tested tick by tick."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from py_trees.common import Status

from gh_bt.behaviours.schema import REGISTRY
from gh_bt.testing import FakeRobot, Harness, tick
from gh_bt.trees.plugins import Plugin, PluginError, load_plugins

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "spraying_plugin"
MODULE = "greenhouse_spraying.behaviours"


def _gh_bt(*args: str, cwd: Path = ROOT, path: str = "") -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (path, str(ROOT)) if p)}
    return subprocess.run(
        [sys.executable, "-m", "gh_bt", *args], cwd=cwd, env=env, capture_output=True, text=True
    )


@pytest.fixture
def forget_spraying() -> Iterator[None]:
    """Whatever a test registers of the example plugin is gone afterwards (the other tests see
    only the built-in behaviours)."""

    try:
        yield
    finally:
        REGISTRY.pop("pause_for_spraying", None)
        for name in [m for m in sys.modules if m.startswith("greenhouse_spraying")]:
            del sys.modules[name]
        while str(EXAMPLE) in sys.path:
            sys.path.remove(str(EXAMPLE))


@pytest.fixture
def spraying(forget_spraying: None) -> None:
    """The example plugin imported in this process (and forgotten afterwards)."""

    sys.path.insert(0, str(EXAMPLE))
    load_plugins([Plugin(MODULE)])


# -- the worked example, tick by tick (docs/extending.md shows this test) ------------------------
def test_pause_for_spraying_stands_still_then_succeeds(spraying: None) -> None:
    robot = FakeRobot(x=5.0)  # on rail 0, 5 m in
    robot.wheel_set = robot.wheel_set.INNER
    assert robot.true_on_rail()
    trace = tick("pause_for_spraying: {duration_s: 2}", 200, robot=robot, until="done")
    assert trace[-1] is Status.SUCCESS
    assert all(s is Status.RUNNING for s in trace[:-1])
    assert 1.9 <= robot.clock.now() <= 2.3  # about 2 s on the executive's clock
    assert all(v.is_zero for v in robot.commands)  # it never moved


def test_pause_for_spraying_fails_off_the_rail(spraying: None) -> None:
    trace = tick("pause_for_spraying", 5, robot=FakeRobot(x=-1.6), until="done")
    assert trace == [Status.FAILURE]


def test_pause_for_spraying_halted(spraying: None) -> None:
    robot = FakeRobot(x=5.0)
    robot.wheel_set = robot.wheel_set.INNER
    h = Harness("pause_for_spraying: {duration_s: 10}", robot=robot)
    assert h.tick(20)[-1] is Status.RUNNING
    h.halt()
    assert h.root.feedback_message == "halted after 1.0 s of spraying"  # 20 ticks of 50 ms
    assert robot.command_v.is_zero


# -- registration both ways, and a mission that uses it ------------------------------------------
def test_plugin_option_runs_a_mission_that_uses_it(
    forget_spraying: None, capsys: pytest.CaptureFixture[str]
) -> None:
    from gh_bt.cli import main

    mission = str(EXAMPLE / "mission.yaml")
    assert main(["validate", mission]) == 2
    assert "pause_for_spraying" in capsys.readouterr().err
    sys.path.insert(0, str(EXAMPLE))  # where the module is, as PYTHONPATH would say
    code = main(["--plugin", MODULE, "run", mission, "--json", "--seed", "1"])
    out, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads(out)
    assert summary["status"] == "success" and summary["rails_done"] == 1


def _install(site: Path) -> None:
    """pip-install the example package into ``site``; where pip cannot build it (no package
    index for its build requirements), write what pip would: the module and its dist-info."""

    # with the environment's setuptools (the test extra has it), else in pip's isolated build
    for isolation in (["--no-build-isolation"], []):
        done = subprocess.run(
            [sys.executable, "-m", "pip", "install", "-q", "--no-deps", *isolation,
             "--target", str(site), str(EXAMPLE)],
            capture_output=True, text=True, cwd=site.parent,
        )  # fmt: skip
        if done.returncode == 0:
            return
    shutil.copytree(EXAMPLE / "greenhouse_spraying", site / "greenhouse_spraying")
    info = site / "greenhouse_spraying-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: greenhouse-spraying\nVersion: 0.1.0\n"
    )
    (info / "entry_points.txt").write_text(f"[gh_bt.behaviours]\nspraying = {MODULE}\n")


def test_an_installed_package_is_loaded_by_every_command(tmp_path: Path) -> None:
    site = tmp_path / "site"
    _install(site)
    listed = _gh_bt("behaviours", "--json", path=str(site), cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert "pause_for_spraying" in {b["name"] for b in json.loads(listed.stdout)["behaviours"]}
    ok = _gh_bt("validate", str(EXAMPLE / "mission.yaml"), path=str(site), cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr


# -- errors: one line naming the plugin, exit 2 ---------------------------------------------------
def test_a_plugin_that_fails_to_import(tmp_path: Path) -> None:
    (tmp_path / "broken_plugin.py").write_text("import no_such_module_here\n")
    out = _gh_bt(
        "--plugin", "broken_plugin", "validate", "missions/thesis.yaml", path=str(tmp_path)
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "plugin 'broken_plugin'" in lines[0]
    assert "no_such_module_here" in lines[0]


def test_a_plugin_from_the_current_directory(tmp_path: Path) -> None:
    (tmp_path / "here_plugin.py").write_text("X = 1\n")
    out = _gh_bt("--plugin", "here_plugin", "validate", str(ROOT / "missions/thesis.yaml"),
                 cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("name", ["align_y", "sequence"])
def test_a_plugin_that_registers_a_taken_name(tmp_path: Path, name: str) -> None:
    (tmp_path / "taken_plugin.py").write_text(
        "from gh_bt.behaviours.motion import Wait\n"
        "from gh_bt.behaviours.schema import register\n"
        f"register({name!r}, 'action', 'taken')(type('Taken', (Wait,), {{}}))\n"
    )
    out = _gh_bt("--plugin", "taken_plugin", "validate", "missions/thesis.yaml", path=str(tmp_path))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "plugin 'taken_plugin'" in lines[0] and repr(name) in lines[0]


def test_load_plugins_raises_plugin_error() -> None:
    with pytest.raises(PluginError, match="plugin 'no_such_plugin_module'"):
        load_plugins([Plugin("no_such_plugin_module")])
