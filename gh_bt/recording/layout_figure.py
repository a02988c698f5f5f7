"""A picture of a Foxglove layout file: its panels where the app puts them, with what each shows.

The Foxglove app is not needed (nor reachable offline); the layout's split tree (``direction``,
``splitPercentage``, ``first``, ``second``) is drawn as boxes, each named by its panel kind, its
title and the topics or message paths it reads. With a recording, each panel also shows that
recording's data the way the panel would: the last image of an Image panel's topic, the plotted
message paths over time, the last text of a Raw Messages panel, and for the 3D panel the path of
``base_link`` (odometry) and ``base_link_true`` (simulator) seen from above::

    python -m gh_bt.recording.layout_figure docs/foxglove-layout.json docs/img/foxglove_layout.png \
        [--recording RUN.mcap]
"""

from __future__ import annotations

import argparse
import json
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["draw_layout", "main", "panels"]

Box = tuple[float, float, float, float]  # x, y (lower left), width, height; 0..1

_KIND = {"Image": "Image", "3D": "3D", "Plot": "Plot", "RawMessages": "Raw Messages"}


def panels(layout: Any, box: Box = (0.0, 0.0, 1.0, 1.0)) -> list[tuple[str, Box]]:
    """Every panel id of a layout tree with its box (the app's split rule: ``row`` splits the
    width, ``column`` the height, ``splitPercentage`` going to ``first``, left or top)."""

    if isinstance(layout, str):
        return [(layout, box)]
    x, y, w, h = box
    f = float(layout.get("splitPercentage", 50.0)) / 100.0
    if layout.get("direction", "row") == "row":
        first, second = (x, y, w * f, h), (x + w * f, y, w * (1 - f), h)
    else:
        first, second = (x, y + h * (1 - f), w, h * f), (x, y, w, h * (1 - f))
    return panels(layout["first"], first) + panels(layout["second"], second)


def _reads(config: dict[str, Any]) -> list[str]:
    """What a panel shows: its image topic, message path or plotted paths."""

    out = []
    mode = config.get("imageMode", {})
    if mode.get("imageTopic"):
        out.append(mode["imageTopic"])
    if config.get("topicPath"):
        out.append(config["topicPath"])
    out += [p["value"] for p in config.get("paths", [])]
    if config.get("followTf"):
        out.append(f"/tf, following {config['followTf']}")
    out += [t for t, v in config.get("topics", {}).items() if v.get("visible")]
    return out


def _split(path: str) -> tuple[str, list[str]]:
    """A message path ``/topic/name.field.sub`` as (topic, fields)."""

    dot = path.find(".", path.rfind("/"))
    return (path, []) if dot < 0 else (path[:dot], path[dot + 1 :].split("."))


class _Data:
    """What the panels need from a recording: series of message paths, last messages, paths."""

    def __init__(self, recording: str | Path, doc: dict[str, Any]) -> None:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        wanted: dict[str, list[list[str]]] = {}
        for config in doc["configById"].values():
            for p in config.get("paths", []):
                topic, fields = _split(p["value"])
                wanted.setdefault(topic, []).append(fields)
        self.series: dict[str, list[tuple[float, float]]] = {}
        self.last: dict[str, Any] = {}
        self.tracks: dict[str, list[tuple[float, float]]] = {}
        t0 = None
        with open(recording, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, channel, message, msg in reader.iter_decoded_messages():
                t0 = message.log_time if t0 is None else t0
                t = (message.log_time - t0) * 1e-9
                topic = channel.topic
                self.last[topic] = msg
                for fields in wanted.get(topic, []):
                    value: Any = msg
                    for f in fields:
                        value = getattr(value, f)
                    path = ".".join([topic, *fields])
                    self.series.setdefault(path, []).append((t, float(value)))
                if topic == "/tf":
                    for tr in msg.transforms:
                        p = tr.transform.translation
                        self.tracks.setdefault(tr.child_frame_id, []).append((p.x, p.y))

    def image(self, topic: str) -> Any:
        import numpy as np

        msg = self.last.get(topic)
        if msg is None:
            return None
        if msg.encoding == "rgb8":
            return np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.width, 3)
        depth = np.frombuffer(bytes(msg.data), "<u2").reshape(msg.height, msg.width)
        return np.ma.masked_equal(depth, 0)


def _inset(fig: Any, box: Box, top: float) -> Any:
    x, y, w, h = box
    return fig.add_axes(
        (x + 0.03 * w + 0.01, y + 0.1 * h + 0.01, 0.94 * w - 0.02, h * (0.96 - top) - 0.02)
    )


def _fill(fig: Any, kind: str, config: dict[str, Any], box: Box, data: _Data, top: float) -> None:
    """Draw a panel's content from the recording."""

    if kind == "Image":
        img = data.image(config.get("imageMode", {}).get("imageTopic", ""))
        if img is None:
            return
        ax = _inset(fig, box, top)
        mode = config["imageMode"]
        if img.ndim == 2:
            ax.imshow(
                img,
                cmap=mode.get("colorMap", "turbo"),
                vmin=mode.get("minValue"),
                vmax=mode.get("maxValue"),
            )
        else:
            ax.imshow(img)
        ax.set_axis_off()
    elif kind == "Plot":
        ax = _inset(fig, box, top)
        for p in config.get("paths", []):
            pts = data.series.get(p["value"], [])
            if pts:
                t, v = zip(*pts, strict=True)
                ax.plot(t, v, label=p.get("label", p["value"]), linewidth=1.2)
        ax.legend(fontsize=7, loc="best")
        ax.set_xlabel("robot time (s)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    elif kind == "RawMessages":
        topic, fields = _split(config.get("topicPath", ""))
        msg = data.last.get(topic)
        for f in fields:
            msg = getattr(msg, f, None)
        if msg is not None:
            x, y, w, h = box
            fig.text(
                x + 0.012, y + h * (1 - top), str(msg), fontsize=7, va="top", family="monospace"
            )
    elif kind == "3D":
        ax = _inset(fig, box, top)
        for frame, style in (("base_link", "-"), ("base_link_true", "--")):
            pts = data.tracks.get(frame, [])
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, ys, style, label=frame)
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x (m): odom / world, seen from above", fontsize=8)


def draw_layout(
    layout_file: str | Path, out: str | Path, recording: str | Path | None = None
) -> None:
    """Draw the panels of ``layout_file`` to the image ``out`` (PNG), filled with the data of
    ``recording`` when one is given."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    doc = json.loads(Path(layout_file).read_text(encoding="utf-8"))
    data = None if recording is None else _Data(recording, doc)
    fig = plt.figure(figsize=(15, 9))
    back = fig.add_axes((0, 0, 1, 0.95))
    back.set_axis_off()
    back.set_xlim(0, 1)
    back.set_ylim(0, 1)
    colours = {"Image": "#fde2c8", "3D": "#d8ecd0", "Plot": "#d6e4f5", "RawMessages": "#eee2f4"}
    for pid, box in panels(doc["layout"]):
        x, y, w, h = box
        kind = pid.split("!")[0]
        config = doc["configById"].get(pid, {})
        pad = 0.003
        back.add_patch(
            Rectangle(
                (x + pad, y + pad), w - 2 * pad, h - 2 * pad,
                facecolor=colours.get(kind, "#eeeeee"), edgecolor="#333333", linewidth=1.2,
            )
        )  # fmt: skip
        title = f"{_KIND.get(kind, kind)}: {config.get('foxglovePanelTitle', pid)}"
        reads = ", ".join(_reads(config))
        head = textwrap.fill(title, width=max(30, int(w * 150)))
        sub = textwrap.fill(reads, width=max(30, int(w * 170)))
        back.text(x + 0.008, y + h - 0.012, head, fontsize=9, va="top", weight="bold")
        back.text(x + 0.008, y + h - 0.012 - 0.03 * (head.count("\n") + 1), sub, fontsize=7.5,
                  va="top", family="monospace", color="#333333")  # fmt: skip
        top = (0.03 * (head.count("\n") + 1) + 0.02 * (sub.count("\n") + 1) + 0.03) / h
        if data is not None:
            _fill(fig, kind, config, (x, y * 0.95, w, h * 0.95), data, min(top, 0.6))
    what = "" if recording is None else f", showing {Path(recording).name}"
    fig.suptitle(
        f"Foxglove layout {Path(layout_file).name}: the panels as the app arranges them{what}"
    )
    fig.savefig(out, dpi=80)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gh_bt.recording.layout_figure LAYOUT.json OUT.png [--recording RUN.mcap]``."""

    p = argparse.ArgumentParser(description="Draw a Foxglove layout file's panels.")
    p.add_argument("layout", help="Foxglove layout JSON")
    p.add_argument("out", help="PNG to write")
    p.add_argument("--recording", metavar="RUN.mcap", help="fill the panels with this recording")
    args = p.parse_args(argv)
    draw_layout(args.layout, args.out, args.recording)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
