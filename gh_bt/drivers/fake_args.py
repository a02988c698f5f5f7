"""The fake TF-03's command-line options, in a module of their own (no driver imports), so that
``gh-bt``'s argument parser stays cheap to build (:mod:`gh_bt.drivers.fakes` serves the fake)."""

from __future__ import annotations

import argparse

__all__ = ["add_tf03_arguments"]


def add_tf03_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--distance", type=float, default=5.0, help="distance to report (m)")
    parser.add_argument("--strength", type=int, default=1200, help="signal strength (0..3500)")
    parser.add_argument("--rate", type=float, default=100.0, help="frame rate (Hz)")
    parser.add_argument("--noise-cm", type=float, default=0.0, help="distance noise sigma (cm)")
    parser.add_argument(
        "--mode",
        choices=("frames", "noise", "silent"),
        default="frames",
        help="frames: healthy; noise: what a wrong baud rate looks like; silent: no output",
    )
    parser.add_argument(
        "--corrupt-every", type=int, default=0, help="every N-th frame with a bad checksum"
    )
    parser.add_argument("--seed", type=int, default=0)
