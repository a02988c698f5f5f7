"""ROS 2 perception latency: from a depth frame's publication to its ``/diagnostics`` answer.

Run: ``python benchmarks/bench_ros2_latency.py [--frames 200] [--rate 10] [--json]``

Starts ``gh-bt ros2 perceive`` as its own process (the node ``gh_bt_perception``, as a user
runs it), publishes simulated 848x480 ``16UC1`` depth frames on ``/depth_image`` at ``--rate``
Hz from this process, and times each frame from just before ``publish()`` to the arrival of
the ``gh_bt/perception`` status that carries its stamp. Prints the median, 95th percentile and
maximum over ``--frames`` frames (after a warm-up), the frames that got no answer, and the
node's own perception time (``latency_ms`` in the answers) for comparison: the rest is
transport, decoding and publishing. Everything stays on 127.0.0.1 in a private ROS domain
(:func:`gh_bt.ros2.domain.private_domain`). Also prints the machine and its load average
(other jobs on a shared machine slow every figure down).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from gh_bt.ros2.domain import private_domain

#: robot poses (m, m, deg from the start of rail 0) of the frames, cycled
POSES = [(-1.2 - 0.1 * i, 0.03 * ((i % 5) - 2), (i % 7) - 3.0) for i in range(12)]


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames measured (default 200)")
    ap.add_argument("--warmup", type=int, default=10, help="frames sent first, not measured")
    ap.add_argument("--rate", type=float, default=10.0, help="frames per second (default 10)")
    ap.add_argument("--json", action="store_true", help="one JSON object")
    args = ap.parse_args()
    domain = private_domain()

    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import CameraInfo, Image

    from gh_bt.description import RobotDescription
    from gh_bt.ros2.session import SENSOR_QOS, STATUS_QOS, Session, stamp_msg
    from gh_bt.ros2.wire import camera_info_msg, image_msg
    from gh_bt.sim import DepthRenderer, Pose2D, World

    camera = RobotDescription.load("thesis").camera
    tmp = Path(tempfile.mkdtemp(prefix="gh_bt_bench_ros2_"))
    camera_file = tmp / "camera.yaml"
    camera.save(camera_file)
    renderer = DepthRenderer(World(), camera)
    frames = [
        renderer.render(Pose2D.from_degrees(*p), "night", np.random.default_rng(i))
        for i, p in enumerate(POSES)
    ]
    node_log = (tmp / "perceive.err").open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "gh_bt", "ros2", "perceive", "--camera", str(camera_file)],
        stdout=subprocess.DEVNULL,
        stderr=node_log,
        env=os.environ.copy(),
    )
    sent: dict[tuple[int, int], float] = {}
    answers: dict[tuple[int, int], tuple[float, float]] = {}
    lock = threading.Lock()

    def on_diagnostics(arr: DiagnosticArray) -> None:
        t = time.perf_counter()
        for st in arr.status:
            if st.name == "gh_bt/perception":
                values = {kv.key: kv.value for kv in st.values}
                with lock:
                    answers[(arr.header.stamp.sec, arr.header.stamp.nanosec)] = (
                        t,
                        float(values.get("latency_ms", "nan")),
                    )

    session = Session()
    try:
        node = session.node("bench_ros2_latency")
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, STATUS_QOS)
        pub = node.create_publisher(Image, "/depth_image", SENSOR_QOS)
        info = node.create_publisher(CameraInfo, "/camera_info", SENSOR_QOS)
        session.spin_in_background()
        deadline = time.monotonic() + 60
        while not (pub.get_subscription_count() and node.count_publishers("/diagnostics")):
            if time.monotonic() > deadline or proc.poll() is not None:
                raise SystemExit("gh-bt ros2 perceive did not come up (see its log)")
            time.sleep(0.05)
        info.publish(camera_info_msg(camera, stamp_msg(0.0), "camera_depth_optical_frame"))
        time.sleep(0.5)
        period = 1.0 / args.rate
        total = args.warmup + args.frames
        t_next = time.perf_counter()
        for i in range(total):
            stamp = stamp_msg(1.0 + i * period)
            msg = image_msg(frames[i % len(frames)], stamp, "camera_depth_optical_frame")
            t_next += period
            while time.perf_counter() < t_next:
                time.sleep(0.001)
            key = (stamp.sec, stamp.nanosec)
            with lock:
                sent[key] = time.perf_counter()
            pub.publish(msg)
        time.sleep(2.0)
    finally:
        session.close()
        proc.terminate()
        proc.wait(timeout=10)
        node_log.close()
    measured = list(sent)[args.warmup :]
    lat = [1e3 * (answers[k][0] - sent[k]) for k in measured if k in answers]
    own = [answers[k][1] for k in measured if k in answers]
    result = {
        "frames": len(measured),
        "answered": len(lat),
        "rate_hz": args.rate,
        "latency_ms_median": round(statistics.median(lat), 2) if lat else None,
        "latency_ms_p95": round(percentile(lat, 95), 2) if lat else None,
        "latency_ms_max": round(max(lat), 2) if lat else None,
        "perception_ms_median": round(statistics.median(own), 2) if own else None,
        "perception_ms_p95": round(percentile(own, 95), 2) if own else None,
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "ros_domain_id": domain,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"machine: {result['cpu']}, {result['cores']} cores, load {result['load_average']}")
        print(
            f"{result['answered']}/{result['frames']} frames answered at {args.rate:g} Hz "
            f"(848x480 16UC1, {args.warmup} warm-up frames not counted)"
        )
        print(
            f"publication -> /diagnostics: median {result['latency_ms_median']} ms, "
            f"p95 {result['latency_ms_p95']} ms, max {result['latency_ms_max']} ms"
        )
        print(
            f"of which perception (latency_ms): median {result['perception_ms_median']} ms, "
            f"p95 {result['perception_ms_p95']} ms"
        )
    return 0 if lat else 1


if __name__ == "__main__":
    sys.exit(main())
