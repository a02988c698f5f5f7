"""Without the ros2 extra: one line saying what to install, exit 2; and the modules that need
no rclpy import without it (the command line's --help loads none of ROS 2)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.ros2.conftest import REPO, SINGLE

#: run gh-bt with these modules made unimportable
_BLOCKED = (
    "import sys\n"
    "for name in sys.argv[1].split(','):\n"
    "    sys.modules[name] = None\n"
    "from gh_bt.cli import main\n"
    "sys.exit(main(sys.argv[2:]))\n"
)


def _gh_bt_without(blocked: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _BLOCKED, blocked, *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )


@pytest.mark.parametrize(
    "args",
    [
        ("ros2", "perceive", "--camera", "nothing.yaml"),
        ("ros2", "sim"),
        ("run", SINGLE, "--robot", "ros2"),
    ],
)
def test_ros2_commands_say_what_to_install(args):
    p = _gh_bt_without("rclpy", *args)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "pip install 'gh-bt[ros2]'" in lines[0]


def test_perceive_bag_says_what_to_install():
    p = _gh_bt_without("rosbags", "perceive", "--bag", "x.bag", "--camera", "nothing.yaml")
    assert p.returncode == 2, p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert "rosbags" in line and "pip install 'gh-bt[ros2]'" in line


def test_bags_images_and_domains_import_without_rclpy():
    code = (
        "import sys\n"
        "sys.modules['rclpy'] = None\n"
        "import gh_bt.ros2, gh_bt.ros2.bags, gh_bt.ros2.images, gh_bt.ros2.domain\n"
        "from gh_bt.cli import build_parser\n"
        "build_parser()\n"
        "loaded = [m for m in sys.modules if m.startswith(('rclpy', 'rosbags', 'gh_bt.ros2_sim'))]\n"
        "assert loaded == ['rclpy'], loaded\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert p.returncode == 0, p.stderr
