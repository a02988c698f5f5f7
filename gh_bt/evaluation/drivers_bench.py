"""Driver benchmarks: ``python -m gh_bt.evaluation.drivers_bench``.

1. TF-03 parser throughput on a stream with garbage, cut frames and bad checksums, against a
   byte-at-a-time state machine (the usual microcontroller-style TF parser) on the same bytes,
   interleaved repeats; both must decode the same readings. Prints frames/s and the ratio.
2. Wheel commands on a python-can virtual bus: the time from ``WheelDrives.command`` to the fake
   CiA 402 drive applying the target and the CAN frames each command costs, RPDO against SDO
   (the baseline). The virtual bus has no bit timing, so the frame count is the number that
   carries over to a real bus.

Numbers are for this machine; the ratios are what carries over.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time
import uuid

from gh_bt.drivers.tf03 import TF03Parser, checksum, data_frame

__all__ = [
    "bench_drives",
    "bench_parser",
    "main",
    "make_stream",
    "naive_parse",
]


def make_stream(frames: int, seed: int = 1) -> tuple[bytes, int]:
    """A stream of ``frames`` good frames mixed with garbage, cut and corrupt frames."""

    rng = random.Random(seed)
    out = bytearray()
    good = 0
    while good < frames:
        cm = rng.randrange(10, 18000)
        frame = bytearray(data_frame(cm, rng.randrange(40, 3500)))
        r = rng.random()
        if r < 0.8:
            out += frame
            good += 1
        elif r < 0.9:
            frame[8] ^= 0x55
            out += frame
        elif r < 0.95:
            out += frame[: rng.randrange(1, 8)]
        else:
            out += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 20)))
    return bytes(out), good


def naive_parse(data: bytes) -> list[int]:
    """Byte-at-a-time state machine: wait for 59 59, collect 9 bytes, check, else restart."""

    out: list[int] = []
    buf: list[int] = []
    for b in data:
        if len(buf) == 0:
            if b == 0x59:
                buf.append(b)
        elif len(buf) == 1:
            buf = [0x59, b] if b == 0x59 else []
        else:
            buf.append(b)
            if len(buf) == 9:
                if checksum(bytes(buf[:8])) == buf[8]:
                    out.append(buf[2] | buf[3] << 8)
                    buf = []
                else:
                    buf = []
    return out


def bench_parser(frames: int, repeats: int) -> dict[str, float]:
    data, _ = make_stream(frames)
    chunks = [data[i : i + 64] for i in range(0, len(data), 64)]
    ours_t, base_t = [], []
    ours_out: list[int] = []
    base_out: list[int] = []
    for _ in range(repeats):
        t = time.perf_counter()
        p = TF03Parser()
        ours_out = [r.raw_cm for c in chunks for r in p.feed(c) if hasattr(r, "raw_cm")]
        ours_t.append(time.perf_counter() - t)
        t = time.perf_counter()
        base_out = naive_parse(data)
        base_t.append(time.perf_counter() - t)
    ours, base = min(ours_t), min(base_t)
    return {
        "frames": len(ours_out),
        "baseline_frames": len(base_out),
        "gh_bt_frames_per_s": len(ours_out) / ours,
        "baseline_frames_per_s": len(base_out) / base,
        "speedup": base / ours,
    }


def bench_drives(commands: int) -> dict[str, float]:
    import can
    import canopen

    from gh_bt.drivers.cia402 import FakeCiA402Drive
    from gh_bt.drivers.motors import WHEELS, DriveBusConfig, WheelDrive, WheelDrives
    from gh_bt.messages import WheelSet

    result: dict[str, float] = {}
    for use_rpdo in (True, False):
        channel = f"bench-{uuid.uuid4().hex}"
        fake_net, master = canopen.Network(), canopen.Network()
        for n in (fake_net, master):
            n.NOTIFIER_CYCLE = 0.05
            n.connect(interface="virtual", channel=channel)
        fakes = [FakeCiA402Drive(fake_net, i) for i in (1, 2, 3, 4)]
        cfg = DriveBusConfig(
            outer=tuple(WheelDrive(w, i + 1) for i, w in enumerate(WHEELS)),
            inner=(),
            use_rpdo=use_rpdo,
            watchdog_s=5.0,
        )
        drives = WheelDrives(master, cfg)
        drives.start()
        spy = can.Bus(interface="virtual", channel=channel)  # counts the command traffic
        lat = []
        try:
            for k in range(commands):
                speed = 1.0 + (k % 50) * 0.1
                want = cfg.units.to_drive(speed)
                t = time.perf_counter()
                drives.command(WheelSet.OUTER, dict.fromkeys(WHEELS, speed))
                while fakes[3].target != want:
                    time.sleep(0)
                lat.append(time.perf_counter() - t)
            frames = 0
            while (msg := spy.recv(timeout=0)) is not None:
                cob = msg.arbitration_id & 0x780
                frames += cob in (0x200, 0x580, 0x600)  # RPDO1, SDO response, SDO request
        finally:
            spy.shutdown()
            drives.close()
            for f in fakes:
                f.close()
            master.disconnect()
            fake_net.disconnect()
        name = "rpdo" if use_rpdo else "sdo"
        lat.sort()
        result[f"{name}_median_ms"] = 1000 * statistics.median(lat)
        result[f"{name}_p95_ms"] = 1000 * lat[int(0.95 * (len(lat) - 1))]
        result[f"{name}_frames_per_command"] = frames / commands
    result["sdo_over_rpdo"] = result["sdo_median_ms"] / result["rpdo_median_ms"]
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gh_bt.evaluation.drivers_bench", description=__doc__
    )
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--commands", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    parser = bench_parser(args.frames, args.repeats)
    drives = bench_drives(args.commands)
    if args.json:
        print(json.dumps({"parser": parser, "drives": drives}))
        return 0
    print(
        f"TF-03 parser: {parser['gh_bt_frames_per_s']:,.0f} frames/s "
        f"(byte-at-a-time baseline {parser['baseline_frames_per_s']:,.0f} frames/s, "
        f"x{parser['speedup']:.1f}); decoded {parser['frames']} frames "
        f"(baseline {parser['baseline_frames']})"
    )
    print(
        f"wheel command -> drive applied, 4 wheels: RPDO median {drives['rpdo_median_ms']:.2f} ms "
        f"(p95 {drives['rpdo_p95_ms']:.2f}), SDO median {drives['sdo_median_ms']:.2f} ms "
        f"(p95 {drives['sdo_p95_ms']:.2f}); SDO/RPDO x{drives['sdo_over_rpdo']:.1f}"
    )
    print(
        f"CAN frames per 4-wheel command: RPDO {drives['rpdo_frames_per_command']:.1f}, "
        f"SDO {drives['sdo_frames_per_command']:.1f} (each SDO is a request and a reply, waited "
        "for in turn: on a real 1 Mbit/s bus the drive's reply time adds per wheel)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
