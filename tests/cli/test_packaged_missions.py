"""Packaged missions: named on any command line, listed, copied out; eval and bench from any
directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gh_bt.errors import MissionError
from gh_bt.trees import load_mission, packaged
from gh_bt.trees.packaged import copy_mission, packaged_missions, resolve_mission

ROOT = Path(__file__).resolve().parents[2]


def _gh_bt(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gh_bt", *args], cwd=cwd, capture_output=True, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=600,
    )  # fmt: skip


def test_every_mission_of_the_repository_is_packaged() -> None:
    names = {p.stem for p in (ROOT / "missions").glob("*.yaml")}
    assert set(packaged_missions()) == names and "thesis" in names


def test_a_bare_name_is_a_packaged_mission(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_mission("thesis").samefile(ROOT / "missions" / "thesis.yaml")
    assert resolve_mission("thesis.yaml").samefile(ROOT / "missions" / "thesis.yaml")
    assert load_mission("thesis").name == "thesis"
    (tmp_path / "thesis.yaml").write_text("a file here wins")
    assert resolve_mission("thesis.yaml") == Path("thesis.yaml")


def test_an_unknown_name_lists_the_packaged_ones(tmp_path: Path) -> None:
    with pytest.raises(MissionError) as info:
        load_mission("thesiss")
    assert "single_rail" in info.value.message and info.value.hint == "did you mean thesis?"


def test_missions_lists_and_copies_from_any_directory(tmp_path: Path) -> None:
    listed = _gh_bt("missions", "--json", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert "thesis" in {m["name"] for m in json.loads(listed.stdout)["missions"]}
    copied = _gh_bt("missions", "copy", "thesis", "mine.yaml", cwd=tmp_path)
    assert copied.returncode == 0, copied.stderr
    assert (tmp_path / "mine.yaml").read_bytes() == (ROOT / "missions/thesis.yaml").read_bytes()
    again = _gh_bt("missions", "copy", "thesis", "mine.yaml", cwd=tmp_path)
    assert again.returncode == 2 and "--force" in again.stderr
    assert _gh_bt("validate", "thesis", "mine.yaml", cwd=tmp_path).returncode == 0


def test_a_copy_takes_the_files_it_names_by_a_relative_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shipped = tmp_path / "shipped"
    (shipped / "worlds").mkdir(parents=True)
    (shipped / "worlds" / "w.yaml").write_text("layout: {rails: 1}\n")
    (shipped / "m.yaml").write_text("world: worlds/w.yaml\nrobot: thesis\n")
    monkeypatch.setattr(packaged, "missions_dir", lambda: shipped)
    out = copy_mission("m", tmp_path / "edit" / "mine.yaml")
    assert out.read_text() == (shipped / "m.yaml").read_text()
    assert (tmp_path / "edit" / "worlds" / "w.yaml").read_text() == "layout: {rails: 1}\n"


def test_bench_and_eval_refuse_bad_arguments_at_once(tmp_path: Path) -> None:
    bench = _gh_bt("bench", "--quick", "--mission", "nowhere", cwd=tmp_path)
    assert bench.returncode == 2 and "nowhere" in bench.stderr and "perception" not in bench.stdout
    ev = _gh_bt("eval", "--trials", "1", "--mission", "nowhere", cwd=tmp_path)
    assert ev.returncode == 2 and "nowhere" in ev.stderr


def test_eval_runs_its_default_mission_from_any_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from gh_bt.cli import main

    monkeypatch.chdir(tmp_path)  # no missions/ here
    code = main(
        ["eval", "--trials", "1", "--conditions", "night", "--controllers", "bangbang",
         "--rails", "1", "--rail-length", "3", "--jobs", "1", "--json"]
    )  # fmt: skip
    out, err = capsys.readouterr()
    assert code in (0, 1), err
    doc = json.loads(out)
    assert doc["mission"] == "thesis"
