"""The hardware file's drive supervision keys and the socketcand bus: values and located errors."""

from __future__ import annotations

import textwrap

import pytest

from gh_bt.drivers.hwconfig import HardwareConfig
from gh_bt.errors import ConfigError

HW = """\
robot: thesis
can: {{interface: virtual, channel: x}}
drives:
  outer: {{fl: {{node: 1}}, fr: {{node: 2}}, rl: {{node: 3}}, rr: {{node: 4}}}}
  inner: {{fl: {{node: 5}}}}
{extra}lidar: {{port: /dev/null}}
proximity: {{port: "loop://"}}
"""


def load(tmp_path, extra: str = "", can: str | None = None) -> HardwareConfig:
    text = HW.format(extra=textwrap.indent(extra, "  ") if extra else "")
    if can is not None:
        text = text.replace("can: {interface: virtual, channel: x}", can)
    path = tmp_path / "hw.yaml"
    path.write_text(text)
    return HardwareConfig.load(path)


def test_supervision_defaults(tmp_path):
    d = load(tmp_path).drives
    assert (d.master_node_id, d.master_heartbeat_ms, d.consumer_ms) == (127, 100, 300)
    assert d.abort_connection == "quick_stop" and d.abort_connection_code == 3
    assert d.clear_faults_on_start is False and d.enable_timeout_s == 2.0
    assert d.sdo_timeout_s == 0.3  # canopen's own default


def test_supervision_keys(tmp_path):
    extra = (
        "master_node_id: 100\nmaster_heartbeat_ms: 50\nabort_connection: disable_voltage\n"
        "clear_faults_on_start: true\nenable_timeout_s: 3.5\nsdo_timeout_s: 1.5\n"
    )
    d = load(tmp_path, extra).drives
    assert (d.master_node_id, d.master_heartbeat_ms, d.consumer_ms) == (100, 50, 150)
    assert d.abort_connection_code == 2 and d.clear_faults_on_start is True
    assert d.enable_timeout_s == 3.5 and d.sdo_timeout_s == 1.5
    assert load(tmp_path, "consumer_heartbeat_ms: 500\n").drives.consumer_ms == 500
    assert load(tmp_path, "consumer_heartbeat_ms: 0\n").drives.consumer_ms == 0
    assert load(tmp_path, "abort_connection: unchanged\n").drives.abort_connection_code is None


@pytest.mark.parametrize(
    "extra, message",
    [
        ("master_node_id: 3\n", r"hw.yaml:\d+:\d+: drives.master_node_id: node id 3 is already"),
        ("master_node_id: 0\n", r"drives.master_node_id: expected a whole number >= 1"),
        (
            "consumer_heartbeat_ms: 150\n",
            r"drives.consumer_heartbeat_ms: must be at least two master heartbeat periods",
        ),
        (
            "abort_connection: quickstop\n",
            r"drives.abort_connection: expected one of .* \(did you mean quick_stop\?\)",
        ),
        ("clear_faults_on_start: maybe\n", r"drives.clear_faults_on_start"),
        ("clear_fault_on_start: true\n", r"did you mean clear_faults_on_start\?"),
        ("sdo_timeout_s: 0\n", r"drives.sdo_timeout_s: expected a number > 0"),
    ],
)
def test_supervision_errors_are_located(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message):
        load(tmp_path, extra)


def test_socketcand_bus_needs_a_host_and_takes_a_port(tmp_path):
    cfg = load(tmp_path, can="can: {interface: socketcand, channel: can0, host: 127.0.0.1}")
    assert cfg.can.options() == {"host": "127.0.0.1", "port": 29536}
    with pytest.raises(ConfigError, match=r"can.host"):
        load(tmp_path, can="can: {interface: socketcand, channel: can0}")
    with pytest.raises(ConfigError, match=r"can.port: 'port' is only for the socketcand"):
        load(tmp_path, can="can: {interface: virtual, channel: x, port: 5}")
