"""The one robot interface. The simulator and the real hardware both implement it.

Nothing above this interface knows which one it has. Units are SI; velocities are body velocities
for the active wheel set (the kinematics below the interface turns them into wheel speeds).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from gh_bt.camera import CameraModel
from gh_bt.clock import Clock
from gh_bt.description import RobotDescription
from gh_bt.messages import BodyVelocity, SensorSnapshot, WheelSet


@runtime_checkable
class Robot(Protocol):
    """A robot that can be read and driven.

    Contract:
        * ``read(depth=False)`` is cheap; the depth frame is captured (rendered, in the simulator)
          only when ``depth=True``, as the thesis computes perception only on a correction request.
        * ``command(v)`` sets the body velocity until the next command; the robot (or its drive
          watchdog) stops by itself when commands stop arriving.
        * ``set_wheel_set`` changes kinematics between the outer mecanum and inner rail wheels;
          the robot must be at rest (implementations stop first).
        * ``stop()`` commands zero velocity at once; it never raises.
        * ``close()`` stops and releases the devices.
    """

    description: RobotDescription
    camera: CameraModel
    clock: Clock

    def read(self, depth: bool = False) -> SensorSnapshot: ...

    def command(self, velocity: BodyVelocity) -> None: ...

    def set_wheel_set(self, wheel_set: WheelSet) -> None: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...
