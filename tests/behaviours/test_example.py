"""The example the README shows: test a behaviour tick by tick with gh_bt.testing."""

from py_trees.common import Status

from gh_bt.testing import FakeRobot, context, tick


def test_align_y_centres_the_robot():
    robot = FakeRobot(lateral_offset_m=0.10)  # the rail is 10 cm to the left
    trace = tick("align_y", 400, robot=robot, until=Status.SUCCESS)
    assert trace[-1] is Status.SUCCESS
    assert abs(robot.lateral_offset_m) < 0.015
    assert robot.command_v.is_zero  # stopped on success


def test_a_behaviour_of_your_own():
    from gh_bt.behaviours.base import Action

    class Creep(Action):
        """Drive forward at 5 cm/s until on the rail; stop on any end."""

        needs = frozenset({"on_rail"})

        def step(self, now):
            if self.get("/on_rail"):
                return self.succeed("on the rail")
            self.drive(vx=0.05)
            return Status.RUNNING

    robot = FakeRobot(x=-0.7)  # the proximity sensor is 10 cm before the pipe
    trace = tick(lambda ctx: Creep("creep", ctx, timeout_s=10.0), 100, robot=robot, until="done")
    assert trace[-1] is Status.SUCCESS and 30 < len(trace) < 60
    assert robot.true_on_rail() and robot.command_v.is_zero


def test_a_tree_built_by_hand():
    import py_trees

    from gh_bt.behaviours.conditions import OnRail
    from gh_bt.behaviours.rail import EnterRail

    robot = FakeRobot(x=-1.0)
    ctx = context(robot)
    enter = EnterRail("enter", ctx, speed_m_s=0.1, debounce_s=0.1, max_distance_m=2.0, timeout_s=30)
    root = py_trees.composites.Sequence(
        "enter and check", memory=True, children=[enter, OnRail("on", ctx)]
    )
    trace = tick(root, 200, robot=robot, until="done")
    assert trace[-1] is Status.SUCCESS and robot.true_on_rail()
