"""The driver benchmark's TF-03 stream: every good frame decodes, the naive parser loses some."""

from __future__ import annotations

from gh_bt.drivers.tf03 import LidarReading, TF03Parser
from gh_bt.evaluation.drivers_bench import make_stream, naive_parse


def test_benchmark_stream_decodes_every_good_frame_where_naive_parser_loses_some():
    data, good = make_stream(3000, seed=3)
    p = TF03Parser()
    ours = [r.raw_cm for r in p.feed(data) if isinstance(r, LidarReading)]
    assert len(ours) >= good  # a rare false frame in the garbage may add one, none is lost
    assert len(ours) - good <= 2
    assert len(naive_parse(data)) < good  # restarting after a bad frame drops the next one
