"""The docs speak to their reader: no references to files the reader does not have or to how
the work was organised; `show --format unicode` draws with box-drawing characters."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gh_bt.cli import main

ROOT = Path(__file__).resolve().parents[2]
FILES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "gh_bt").rglob("*.py")])
FORBIDDEN = re.compile(
    r"THESIS\.md|\bissue \d|\b[Tt]he issue\b|\bissue's\b|, item \d|other engineers"
)


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_reference_to_what_the_reader_does_not_have(path: Path) -> None:
    hits = [
        line for line in path.read_text(encoding="utf-8").splitlines() if FORBIDDEN.search(line)
    ]
    assert hits == []


def test_the_thesis_page_names_the_thesis() -> None:
    text = (ROOT / "docs" / "thesis.md").read_text(encoding="utf-8")
    assert "Development of Camera-based Rail Detection and Robot Posture Control Technology" in text


def test_show_unicode_draws_boxes_unlike_ascii(capsys: pytest.CaptureFixture) -> None:
    assert main(["show", "single_rail", "--format", "unicode"]) == 0
    unicode = capsys.readouterr().out
    assert main(["show", "single_rail", "--format", "ascii"]) == 0
    ascii_ = capsys.readouterr().out
    assert "├── " in unicode and "└── " in unicode and unicode != ascii_
