"""A private DDS domain on the loopback interface, for tests and tools that start ROS 2.

:func:`private_domain` claims a ROS domain id that no other process on this machine holds
(an advisory lock on a file per id in the temporary directory, held until the process exits)
and sets, for this process and every process it starts::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST   # discovery and data stay on 127.0.0.1
    ROS_DOMAIN_ID=<the id claimed>            # nobody else's nodes are seen

so that two test processes (pytest-xdist workers, two checkouts) never see each other's nodes,
and nothing leaves the machine. Ids are taken from 1..101 (Fast DDS's port ranges; 0 is the
default domain, left to the user). On a robot none of this applies: see docs/ros2.md.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

__all__ = ["DOMAIN_IDS", "private_domain", "release", "ros_environment"]

#: the domain ids handed out
DOMAIN_IDS = range(1, 102)

_held: dict[int, IO[bytes]] = {}  # registry: the lock files this process holds, by domain id


def _claim(domain: int) -> bool:
    path = Path(tempfile.gettempdir()) / f"gh_bt_ros2_domain_{domain}.lock"
    f = path.open("ab")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return False
    _held[domain] = f
    return True


def private_domain() -> int:
    """Claim a domain id for this process (the same one on every call) and set the
    environment (see the module docstring). Raises RuntimeError when all are taken."""

    if _held:
        domain = next(iter(_held))
    else:
        n = len(DOMAIN_IDS)
        start = os.getpid() % n
        for i in range(n):
            domain = DOMAIN_IDS[(start + i) % n]
            if _claim(domain):
                break
        else:
            raise RuntimeError(
                f"every ROS domain id {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} is taken"
            )
    os.environ.update(ros_environment(domain))
    return domain


def ros_environment(domain: int) -> dict[str, str]:
    """The variables that keep ROS 2 on the loopback interface in ``domain``."""

    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(int(domain))}


def release() -> None:
    """Give the claimed domain back (the process's exit does it too)."""

    for f in _held.values():
        with contextlib.suppress(OSError):
            f.close()
    _held.clear()
