"""``gh-bt probe``: live readings and diagnoses against fake devices (one in a separate process)."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import uuid

import can
import canopen
import numpy as np
import pytest

from gh_bt.cli import main
from gh_bt.drivers import realsense
from gh_bt.drivers.cia402 import FakeCiA402Drive
from gh_bt.drivers.fakes import FakeTF03, FakeTF03Can


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def fake_process():
    """``python -m gh_bt.drivers.fakes tf03`` in its own process; yields its pty path."""

    proc = subprocess.Popen(
        [sys.executable, "-m", "gh_bt.drivers.fakes", "tf03", "--distance", "4.2", "--rate", "100"],
        stdout=subprocess.PIPE,
        text=True,
    )
    ready, _, _ = select.select([proc.stdout], [], [], 20.0)
    assert ready, "the fake TF-03 did not print its pty path"
    path = proc.stdout.readline().strip()
    assert path.startswith("/dev/")
    yield path
    proc.terminate()
    assert proc.wait(timeout=10) == 0


def test_probe_lidar_against_fake_sensor_process(fake_process):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gh_bt",
            "probe",
            "lidar",
            "--port",
            fake_process,
            "--count",
            "10",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 10
    for line in lines:
        rec = json.loads(line)
        assert rec["distance_m"] == 4.2 and rec["valid"] is True and rec["strength"] == 1200


def test_probe_lidar_text_and_invalid_readings(capsys):
    with FakeTF03(12, 20, rate_hz=100) as fake:  # weak return: no valid range
        code, out, err = run_cli(capsys, "probe", "lidar", "--port", fake.path, "--count", "3")
    assert code == 1  # nothing usable was read
    assert out.count("no valid range") == 3 and "TF-03 on" in out
    assert err.count("\n") == 1 and "nothing usable was read" in err
    with FakeTF03(500, rate_hz=100) as fake:
        code, out, _ = run_cli(
            capsys, "probe", "lidar", "--port", fake.path, "--count", "2", "--json"
        )
    assert [json.loads(x)["distance_m"] for x in out.splitlines()] == [5.0, 5.0]


@pytest.mark.parametrize(
    "mode, diagnosis",
    [
        ("noise", "wrong baud rate suspected"),
        ("silent", "no bytes at all"),
    ],
)
def test_probe_lidar_diagnoses(capsys, mode, diagnosis):
    with FakeTF03(500, rate_hz=100, mode=mode) as fake:
        code, out, err = run_cli(
            capsys, "probe", "lidar", "--port", fake.path, "--count", "3", "--timeout", "0.5"
        )
    assert code == 2
    assert diagnosis in err and err.count("\n") == 1 and "Traceback" not in err


def test_probe_lidar_checksum_warning(capsys):
    with FakeTF03(500, rate_hz=200, corrupt_every=2) as fake:
        code, out, err = run_cli(
            capsys, "probe", "lidar", "--port", fake.path, "--count", "40", "--json"
        )
    assert code == 0 and len(out.splitlines()) == 40
    assert "checksum errors" in err


def test_probe_lidar_missing_port(capsys):
    code, _, err = run_cli(capsys, "probe", "lidar", "--port", "/dev/ttyNOPE9")
    assert code == 2 and "does not exist" in err


def test_probe_lidar_can_mode(capsys):
    channel = f"probe-{uuid.uuid4().hex}"
    bus = can.Bus(interface="virtual", channel=channel)
    fake = FakeTF03Can(bus, 2500, 700, rate_hz=100)
    try:
        code, out, _ = run_cli(
            capsys, "probe", "lidar", "--can", f"virtual:{channel}", "--count", "3", "--json"
        )
    finally:
        fake.close()
        bus.shutdown()
    assert code == 0 and [json.loads(x)["distance_m"] for x in out.splitlines()] == [25.0] * 3


def test_probe_proximity_modem_line(capsys):
    code, out, err = run_cli(
        capsys,
        "probe",
        "proximity",
        "--port",
        "loop://",
        "--line",
        "cd",
        "--count",
        "3",
        "--interval",
        "0.05",
        "--json",
    )
    assert code == 0
    recs = [json.loads(x) for x in out.splitlines()]
    assert len(recs) == 3 and all(r["raw"] is True for r in recs)  # loop:// holds CD asserted
    assert all(r["on_rail"] is True for r in recs[1:])
    assert "move a pipe under the sensor" in err


def test_probe_proximity_can_module_silent(capsys):
    channel = f"probe-{uuid.uuid4().hex}"
    code, _, err = run_cli(
        capsys,
        "probe",
        "proximity",
        "--can",
        f"virtual:{channel}",
        "--can-id",
        "0x185",
        "--interval",
        "0.05",
    )
    assert code == 2 and "no input data" in err


@pytest.fixture
def drive_bus():
    channel = f"probe-{uuid.uuid4().hex}"
    net = canopen.Network()
    net.NOTIFIER_CYCLE = 0.05
    net.connect(interface="virtual", channel=channel)
    fakes = [FakeCiA402Drive(net, i) for i in (1, 2)]
    yield channel, fakes
    for f in fakes:
        f.close()
    net.disconnect()


def test_probe_motors_reports_each_node(capsys, drive_bus):
    channel, fakes = drive_bus
    code, out, _ = run_cli(
        capsys, "probe", "motors", "--can", f"virtual:{channel}", "--nodes", "1,2", "--json"
    )
    assert code == 0
    recs = [json.loads(x) for x in out.splitlines()]
    assert [r["node"] for r in recs] == [1, 2]
    assert all(r["answering"] and r["state"] == "SWITCH ON DISABLED" for r in recs)
    assert recs[0]["device_type"] == "0x00020192"
    assert all(f.state == "SWITCH ON DISABLED" for f in fakes)  # the probe moved nothing


def test_probe_motors_node_not_answering(capsys, drive_bus):
    channel, _ = drive_bus
    code, out, err = run_cli(
        capsys, "probe", "motors", "--can", f"virtual:{channel}", "--nodes", "1,7"
    )
    assert code == 2
    assert "node 1: answering" in out and "node 7: NOT ANSWERING" in out
    assert "node 7 not answering" in err


def test_probe_with_hardware_file(capsys, tmp_path):
    with FakeTF03(333, rate_hz=100) as fake:
        hw = (
            "robot: thesis\ncan: {interface: virtual, channel: none}\n"
            "drives:\n  outer: {fl: {node: 1}, fr: {node: 2}, rl: {node: 3}, rr: {node: 4}}\n"
            "  inner: {fl: {node: 5}}\n"
            f"lidar: {{port: {fake.path}}}\nproximity: {{port: 'loop://'}}\n"
        )
        (tmp_path / "hw.yaml").write_text(hw)
        code, out, _ = run_cli(
            capsys,
            "probe",
            "lidar",
            "--hardware",
            str(tmp_path / "hw.yaml"),
            "--count",
            "2",
            "--json",
        )
    assert code == 0 and [json.loads(x)["distance_m"] for x in out.splitlines()] == [3.33, 3.33]


def test_probe_bad_hardware_file(capsys, tmp_path):
    (tmp_path / "hw.yaml").write_text("robot: thesis\nlidar: {port: 5}\n")
    code, _, err = run_cli(capsys, "probe", "lidar", "--hardware", str(tmp_path / "hw.yaml"))
    assert code == 2 and "hw.yaml" in err and err.count("\n") == 1


@pytest.mark.skipif(not realsense.available()[0], reason="pyrealsense2 cannot be imported")
def test_probe_camera_recording(capsys, tmp_path):
    from gh_bt.camera import CameraModel

    images = [np.full((480, 848), 2000, np.uint16) for _ in range(3)]
    images[1][:240] = 0
    path = tmp_path / "rec.db3"
    realsense.record_synthetic(path, images, CameraModel())
    code, out, err = run_cli(
        capsys, "probe", "camera", "--recording", str(path), "--count", "3", "--json"
    )
    assert code == 0, err
    recs = [json.loads(x) for x in out.splitlines()]
    assert [r["valid_fraction"] for r in recs] == [1.0, 0.5, 1.0]
    assert all(r["median_depth_m"] == 2.0 for r in recs)
    assert "848x480" in err and "fx 426.00" in err


def test_fake_tf03_pty_is_usable_without_our_driver():
    with FakeTF03(150, rate_hz=100) as fake:
        fd = os.open(fake.path, os.O_RDONLY | os.O_NOCTTY)
        try:
            data = b""
            while len(data) < 18:
                select.select([fd], [], [], 1.0)
                data += os.read(fd, 64)
        finally:
            os.close(fd)
    i = data.index(b"\x59\x59")
    assert data[i + 2 : i + 4] == (150).to_bytes(2, "little")
