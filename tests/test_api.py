"""The public API: what gh_bt exports, and the script of docs/api.md, run as a user runs it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import gh_bt

ROOT = Path(__file__).resolve().parents[1]


def test_every_exported_name_resolves():
    for name in gh_bt.__all__:
        assert getattr(gh_bt, name) is not None, name
    with pytest.raises(AttributeError):
        gh_bt.no_such_name  # noqa: B018


def test_importing_gh_bt_imports_no_subpackage():
    code = "import sys, gh_bt; print(sorted(m for m in sys.modules if m.startswith('gh_bt.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _doc_script() -> str:
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "docs/api.md has no python block"
    return blocks[0]


def test_the_doc_script_is_short():
    assert len(_doc_script().strip().splitlines()) <= 25


def test_the_doc_script_runs_a_mission_in_the_simulator(tmp_path):
    script = tmp_path / "run_one.py"
    script.write_text(_doc_script(), encoding="utf-8")
    out = subprocess.run(
        [sys.executable, str(script), "missions/single_rail.yaml"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("single_rail: success (all done)")
    assert "rails 1/1" in out.stdout
    offset = float(re.search(r"true entry offset (-?[0-9.]+) m", out.stdout).group(1))
    assert abs(offset) < 0.04


def test_the_doc_script_refuses_a_bad_mission(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("layout: {rails: 0}\ntree: wait\n", encoding="utf-8")
    script = tmp_path / "run_one.py"
    script.write_text(_doc_script(), encoding="utf-8")
    out = subprocess.run(
        [sys.executable, str(script), str(bad)], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 1
    assert out.stderr.startswith("bad mission: ") and "bad.yaml" in out.stderr


def test_all_lists_exactly_the_lazy_names():
    assert set(gh_bt.__all__) == {"__version__", "testing", *gh_bt._API}
