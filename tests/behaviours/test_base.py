"""The Action base: the sensors a running action needs (declared needs, and extra needs it
takes and gives back while it runs), and the one list of blackboard keys."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from gh_bt.behaviours import BLACKBOARD_KEYS
from gh_bt.behaviours.base import Action
from gh_bt.behaviours.rail import EnterRail
from gh_bt.testing import FakeRobot, Harness, context


class _Looks(Action):
    """An action that needs the on-rail sensor and, while it looks, the depth frames."""

    needs = frozenset({"on_rail"})
    extra_needs = frozenset({"depth"})

    def step(self, now):
        return Status.RUNNING


def test_an_action_needs_its_declared_sensors_and_the_extra_ones_it_takes():
    ctx = context(FakeRobot())
    action = _Looks("looks", ctx)
    assert action.needs_now() == {"on_rail"}
    action.need("depth")
    assert action.needs_now() == {"on_rail", "depth"}
    action.need()
    assert action.needs_now() == {"on_rail"}
    with pytest.raises(ValueError, match="declares no extra need"):
        action.need("front_range")


def test_the_context_needs_what_the_running_actions_need_now():
    h = Harness(lambda ctx: _Looks("looks", ctx))
    assert h.ctx.needs() == frozenset()  # nothing runs yet
    h.tick()
    assert h.ctx.needs() == {"on_rail"}
    h.root.need("depth")
    assert h.ctx.needs() == {"on_rail", "depth"}
    h.halt()
    assert h.ctx.needs() == frozenset()


def test_a_guided_entry_needs_depth_until_it_stops_guiding(pid):
    h = Harness("enter_rail: {guide: true}", robot=FakeRobot(x=-1.5), params=pid)
    assert isinstance(h.root, EnterRail) and h.root.extra_needs == {"depth"}
    h.tick()
    assert h.ctx.needs() == {"on_rail", "depth"}
    while h.root.guide.guiding:
        assert h.tick()[-1] is Status.RUNNING
    h.tick()
    assert h.ctx.needs() == {"on_rail"}  # straight ahead from here, without perception
    unguided = Harness("enter_rail", robot=FakeRobot(x=-1.5), params=pid)
    unguided.tick()
    assert unguided.ctx.needs() == {"on_rail"}


def test_the_blackboard_keys_are_the_thesis_topics_and_the_mission_keys():
    assert len(set(BLACKBOARD_KEYS)) == len(BLACKBOARD_KEYS)
    thesis = {"/depth_image", "/camera_info", "/on_rail", "/front_range"}
    thesis |= {"/correction_request", "/correction_result", "/velocity_command"}
    assert thesis <= set(BLACKBOARD_KEYS)
    assert all(k.startswith("/") for k in BLACKBOARD_KEYS)


def test_every_run_of_a_guided_entry_needs_depth_again(pid):
    """for_each_rail runs the same enter_rail node once per rail: the second entry guides on
    fresh frames as the first did (the governor checks their age)."""

    h = Harness("enter_rail: {guide: true}", robot=FakeRobot(x=-1.5), params=pid)
    h.tick()
    while h.root.guide.guiding:
        h.tick()
    h.tick()
    assert h.ctx.needs() == {"on_rail"}
    h.halt()  # the next rail: the node starts again
    h.tick()
    assert h.root.guide.guiding and h.ctx.needs() == {"on_rail", "depth"}


def test_a_board_reads_and_writes_its_run_namespace_with_py_trees_access_checks():
    from py_trees.common import Access

    ctx, other = context(FakeRobot()), context(FakeRobot())
    writer, reader = ctx.board(None, "writer"), ctx.board(None, "reader")
    writer.register_key("/on_rail", Access.WRITE)
    reader.register_key("/on_rail", Access.READ)
    writer.set("/on_rail", True)
    assert reader.get("/on_rail") is True and writer.get("/on_rail") is True
    with pytest.raises(AttributeError, match="does not have write access"):
        reader.set("/on_rail", False)
    with pytest.raises(AttributeError, match="does not have read/write access"):
        reader.get("/front_range")  # not registered
    # another run's board has its own namespace: it does not see this run's value
    stranger = other.board(None, "stranger")
    stranger.register_key("/on_rail", Access.READ)
    with pytest.raises(KeyError):
        stranger.get("/on_rail")
