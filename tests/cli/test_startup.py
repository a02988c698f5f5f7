"""Start-up: what the quick commands import (no timings; benchmarks/bench_startup.py times them)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Libraries that take seconds of CPU to import and that no quick command needs.
HEAVY = ("control", "scipy", "cv2", "matplotlib", "filterpy")


def _imported_after(argv: list[str]) -> list[str]:
    code = (
        "import json, sys\n"
        "from gh_bt.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_help_imports_no_heavy_library() -> None:
    assert _imported_after(["--help"]) == []


def test_validate_imports_no_heavy_library() -> None:
    assert _imported_after(["validate", "missions/thesis.yaml"]) == []
