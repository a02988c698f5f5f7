"""``gh-bt probe motors``: statusword decoding and ``--clear-faults`` against emulated drives."""

from __future__ import annotations

import json
import uuid

import canopen
import pytest

from gh_bt.cli import main
from gh_bt.drivers.cia402 import fault_meaning, state_name
from tests.drivers.conftest import eventually
from tests.drivers.drive_emulator import DriveEmulator


@pytest.mark.parametrize(
    "statusword, state",
    [
        (0x0270, "SWITCH ON DISABLED"),  # voltage enabled, quick stop bit set
        (0x0260, "SWITCH ON DISABLED"),
        (0x0250, "SWITCH ON DISABLED"),
        (0x0231, "READY TO SWITCH ON"),
        (0x0233, "SWITCHED ON"),
        (0x0637, "OPERATION ENABLED"),  # with target reached
        (0x0217, "QUICK STOP ACTIVE"),
        (0x0228, "FAULT"),
        (0x0238, "FAULT"),
        (0x023F, "FAULT REACTION ACTIVE"),
        (0x0200, "NOT READY TO SWITCH ON"),
    ],
)
def test_statusword_states(statusword, state):
    assert state_name(statusword) == state


def test_fault_meanings():
    assert fault_meaning(0x2310) == "continuous over current"
    assert fault_meaning(0x8130).startswith("heartbeat or life guard error")
    assert fault_meaning(0x2399).startswith("current error, code not in the CiA 402 list")


@pytest.fixture
def bus():
    channel = f"probe-{uuid.uuid4().hex}"
    net = canopen.Network()
    net.NOTIFIER_CYCLE = 0.05
    net.connect(interface="virtual", channel=channel)
    drives = {
        1: DriveEmulator(net, 1),  # 0x0270
        2: DriveEmulator(net, 2, mains_on=False),  # 0x0260
        3: DriveEmulator(net, 3, fault_at_boot=0x2310, mains_on=False),  # 0x0228
    }
    for d in drives.values():  # booted: past NOT READY TO SWITCH ON (the emulator's first tick)
        assert eventually(lambda d=d: d.state != "NOT READY TO SWITCH ON", timeout=5.0)
        d.close()  # stop the ticking; SDO answers go on (the node stays on the bus)
    yield channel, drives
    net.disconnect()


def probe(capsys, channel: str, *extra: str) -> tuple[int, list[dict], str]:
    code = main(["probe", "motors", "--can", f"virtual:{channel}", "--nodes", "1,2,3", *extra])
    out, err = capsys.readouterr()
    return code, [json.loads(line) for line in out.splitlines()], err


def test_probe_reads_states_with_canopen_masks(capsys, bus):
    channel, drives = bus
    code, recs, _ = probe(capsys, channel, "--json")
    assert code == 0
    assert [(r["statusword"], r["state"]) for r in recs] == [
        ("0x0270", "SWITCH ON DISABLED"),
        ("0x0260", "SWITCH ON DISABLED"),
        ("0x0228", "FAULT"),
    ]
    assert recs[2]["error_code"] == "0x2310" and recs[2]["fault"] == "continuous over current"
    assert "fault" not in recs[0]
    assert drives[3].state == "FAULT"  # read only: no reset without --clear-faults


def test_probe_text_says_how_to_clear_a_fault(capsys, bus):
    channel, _ = bus
    code = main(["probe", "motors", "--can", f"virtual:{channel}", "--nodes", "3"])
    out, _ = capsys.readouterr()
    assert code == 0
    assert "node 3: answering" in out and "FAULT (statusword 0x0228)" in out
    assert "(continuous over current) (`gh-bt probe motors --clear-faults` resets it)" in out


def test_probe_clear_faults_resets_only_faulted_drives(capsys, bus):
    channel, drives = bus
    code, recs, _ = probe(capsys, channel, "--json", "--clear-faults")
    assert code == 0
    assert drives[3].state == "SWITCH ON DISABLED" and drives[3].error_code == 0
    assert recs[2]["state"] == "SWITCH ON DISABLED" and recs[2]["fault_reset_from"] == "0x0228"
    assert "fault_reset_from" not in recs[0] and drives[1].state == "SWITCH ON DISABLED"
    assert all(d.actual == 0 for d in drives.values())  # nothing was enabled


def test_probe_clear_faults_reports_a_fault_that_stays(capsys, bus, monkeypatch):
    channel, drives = bus
    stuck = drives[3]
    monkeypatch.setattr(stuck, "_path", lambda cw, previous: [])  # the cause is still there
    code, recs, err = probe(capsys, channel, "--json", "--clear-faults")
    assert code == 2
    assert recs[2]["state"] == "FAULT"
    assert "node 3 is still in FAULT, 0x2310 (continuous over current)" in err


def test_canopen_log_lines_stay_hidden(capsys, caplog, bus, monkeypatch):
    import logging

    from gh_bt.drivers import drive

    def aborted(*args, **kwargs):
        logging.getLogger("canopen.sdo.client").error("Transfer aborted by client with code 0x0")
        raise drive.DriverError("node 1: the drive aborted the transfer")

    monkeypatch.setattr(drive, "probe_drive", aborted)
    caplog.set_level(logging.WARNING)
    channel, _ = bus
    assert main(["probe", "motors", "--can", f"virtual:{channel}", "--nodes", "1"]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("gh-bt: error: ")
    assert not [r for r in caplog.records if r.name.startswith("canopen")]
    assert logging.getLogger("canopen").level == logging.NOTSET  # put back afterwards
