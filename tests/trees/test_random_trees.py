"""Any valid tree builds, ticks on the fake robot without an exception and halts to a stop."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from py_trees.common import Status

from gh_bt.testing import FakeRobot, Harness

LEAVES = [
    "align_y", "align_yaw", "approach_edge", "enter_rail", "traverse_rail", "escape_rail",
    "set_wheels: {wheels: inner}", "set_wheels: {wheels: outer}", "shift_to_next_rail",
    "move: {distance_m: -0.2}", "wait: {seconds: 0.2}", "on_rail", "off_rail", "is_last_rail",
    "rail_end_within", "rail_detected", "aligned_within: {correction: y, tolerance: 5}",
    "wheels_are: {wheels: outer}",
]  # fmt: skip


def _flow(node: str) -> str:
    return "{" + node + "}" if ":" in node else node


def _trees():
    leaf = st.sampled_from(LEAVES).map(_flow)

    def extend(children):
        lists = st.lists(children, min_size=1, max_size=3).map(lambda c: "[" + ", ".join(c) + "]")
        one = children
        return st.one_of(
            st.tuples(st.sampled_from(["sequence", "selector"]), st.booleans(), lists).map(
                lambda t: f"{{{t[0]}: {{memory: {str(t[1]).lower()}, children: {t[2]}}}}}"
            ),
            lists.map(lambda c: f"{{parallel: {{policy: one, children: {c}}}}}"),
            one.map(lambda c: f"{{retry: {{attempts: 2, child: {c}}}}}"),
            one.map(lambda c: f"{{timeout: {{seconds: 1.5, child: {c}}}}}"),
            one.map(lambda c: f"{{inverter: {{child: {c}}}}}"),
            one.map(lambda c: f"{{repeat: {{times: 2, child: {c}}}}}"),
            st.tuples(leaf, one).map(lambda t: f"{{guard: {{condition: {t[0]}, child: {t[1]}}}}}"),
            st.tuples(one, one).map(lambda t: f"{{recovery: {{child: {t[0]}, recover: {t[1]}}}}}"),
        )

    return st.recursive(leaf, extend, max_leaves=8)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=_trees(), ticks=st.integers(1, 60))
def test_random_valid_trees_tick_and_halt_safely(tree, ticks):
    robot = FakeRobot(x=-1.5, lateral_offset_m=0.05)
    h = Harness(tree, robot=robot)
    trace = h.tick(ticks, until="done")
    assert all(isinstance(s, Status) for s in trace)
    h.halt()
    assert robot.command_v.is_zero
    assert not h.ctx.active  # every action left the active set
