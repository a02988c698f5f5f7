"""The shipped Foxglove layout reads the recorded channels, and its figure is drawn."""

from __future__ import annotations

import json
from pathlib import Path

from gh_bt.recording.channels import CHANNELS
from gh_bt.recording.layout_figure import _reads, _split, draw_layout, panels

from .conftest import REPO, Recorded

LAYOUT = REPO / "docs" / "foxglove-layout.json"


def test_the_layout_opens_the_panels_on_recorded_channels() -> None:
    doc = json.loads(LAYOUT.read_text())
    ids = [pid for pid, _ in panels(doc["layout"])]
    assert sorted(ids) == sorted(doc["configById"])
    kinds = {pid.split("!")[0] for pid in ids}
    assert {"Image", "3D", "Plot", "RawMessages"} <= kinds
    recorded = {c.topic for c in CHANNELS}
    for pid in ids:
        for path in _reads(doc["configById"][pid]):
            topic = _split(path.split(",")[0])[0]
            assert topic in recorded, (pid, path)
    area = sum(w * h for _, (_, _, w, h) in panels(doc["layout"]))
    assert abs(area - 1.0) < 1e-9  # the panels tile the window


def test_the_layout_figure_is_drawn_from_a_recording(recorded: Recorded, tmp_path: Path) -> None:
    out = tmp_path / "layout.png"
    draw_layout(LAYOUT, out, recorded.mcap)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
