"""The drives stop by themselves when the gh-bt process dies (SIGKILL) while the wheels turn.

gh-bt runs in its own process (``tests/drivers/drive_master.py``: ``HardwareRobot`` from a
hardware file, driving forward at 20 Hz) on a CAN bus shared with this process through
:class:`~tests.drivers.can_bridge.CanBridge` (python-can's ``socketcand`` interface, 127.0.0.1
only). The emulated drives here watch its heartbeat (0x1016, written by gh-bt at start) and
quick-stop (0x6007) when it goes silent. Nothing of gh-bt runs after the kill: no watchdog, no
close(); only the drives' own supervision can stop the wheels.
"""

from __future__ import annotations

import os
import select
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import canopen
import pytest

from gh_bt.drivers.fakes import FakeTF03
from tests.drivers.can_bridge import CanBridge
from tests.drivers.conftest import eventually
from tests.drivers.drive_emulator import DriveEmulator

ROOT = Path(__file__).resolve().parents[2]
NODES = (1, 2, 3, 4, 5)
CONSUMER_S = 0.3  # 3 x the master heartbeat period of 100 ms (the defaults)

HW = """\
robot: thesis
can: {{interface: socketcand, channel: can0, host: 127.0.0.1, port: {port}}}
drives:
  units: 0.1rpm
  gear_ratio: 15
  sdo_timeout_s: 2.0
  enable_timeout_s: 10.0  # five emulated drives answer slowly on a loaded 2-core machine
  outer: {{fl: {{node: 1}}, fr: {{node: 2, invert: true}}, rl: {{node: 3}}, rr: {{node: 4, invert: true}}}}
  inner: {{fl: {{node: 5}}}}
lidar: {{port: {lidar}}}
proximity: {{port: "loop://", line: cts, active_level: high}}
"""


@pytest.fixture
def shared_bus():
    bridge = CanBridge()
    net = canopen.Network()
    net.NOTIFIER_CYCLE = 0.05
    net.connect(interface="socketcand", channel="can0", host="127.0.0.1", port=bridge.port)
    drives = {i: DriveEmulator(net, i) for i in NODES}
    lidar = FakeTF03(900, 1000, rate_hz=100)
    yield bridge, drives, lidar
    lidar.close()
    for d in drives.values():
        d.close()
    net.disconnect()
    bridge.close()


def test_drives_stop_within_consumer_time_after_gh_bt_is_killed(shared_bus, tmp_path):
    bridge, drives, lidar = shared_bus
    hw = tmp_path / "hw.yaml"
    hw.write_text(HW.format(port=bridge.port, lidar=lidar.path))
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "drivers" / "drive_master.py"), str(hw), "0.2"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)
        line = proc.stdout.readline().strip() if ready else ""
        assert line == "driving", proc.stderr.read() if proc.poll() is not None else line
        outer = [drives[i] for i in (1, 2, 3, 4)]
        assert eventually(lambda: all(d.actual != 0 for d in outer), 5.0)
        time.sleep(0.5)  # a steady run: gh-bt commands, heartbeats flow both ways
        assert all(d.state == "OPERATION ENABLED" and d.actual != 0 for d in outer)
        t_kill = time.monotonic()
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert eventually(lambda: all(d.actual == 0 for d in outer), 2.0)
    delays = {}
    for d in outer:
        stopped = d.stopped_since(t_kill)
        assert stopped is not None
        delays[d.node_id] = stopped - t_kill
        assert any("heartbeat event: node 127" in e for _, e in d.events)
        assert any("abort connection option 3" in e for _, e in d.events)  # quick stop
    assert eventually(lambda: all(d.state == "SWITCH ON DISABLED" for d in outer), 1.0)
    print(
        f"SIGKILL to stopped: median {1000 * statistics.median(delays.values()):.0f} ms, "
        f"max {1000 * max(delays.values()):.0f} ms (consumer heartbeat {1000 * CONSUMER_S:.0f} ms)"
    )
    # the drive's own check runs every 5 ms and the last heartbeat came up to 100 ms before
    # the kill, so the stop lands between consumer time - 100 ms and consumer time + a tick
    assert all(CONSUMER_S - 0.12 < t < CONSUMER_S + 0.1 for t in delays.values()), delays
