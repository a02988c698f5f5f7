"""The gh-bt side of the kill test: the real robot driving forward until the process dies.

    python tests/drivers/drive_master.py HW.yaml SPEED_M_S

Opens every device of the hardware file with :class:`~gh_bt.drivers.hardware.HardwareRobot`
(as ``gh-bt run --robot hardware`` does), prints ``driving`` once the first command went out,
then commands ``SPEED_M_S`` forward at 20 Hz, like the executive's tick, until it is killed.
"""

from __future__ import annotations

import sys
import time

from gh_bt.drivers.hardware import HardwareRobot
from gh_bt.messages import BodyVelocity

__all__ = ["main"]


def main(argv: list[str]) -> int:
    """Drive until killed (see the module docstring)."""

    robot = HardwareRobot.load(argv[0])
    speed = float(argv[1])
    robot.command(BodyVelocity(speed))
    print("driving", flush=True)
    while True:
        time.sleep(0.05)
        robot.command(BodyVelocity(speed))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
