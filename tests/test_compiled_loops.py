"""Every compiled loop declares the argument types its callers pass, so that compiling ahead
(``gh_bt.jit.compile_ahead``) compiles exactly what a run then calls."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from gh_bt.perception import kernel as perception_kernel
from gh_bt.sim import render_kernel

pytestmark = pytest.mark.skipif(
    not render_kernel.AVAILABLE, reason="numba not installed or GH_BT_NO_KERNEL set"
)


def test_every_module_of_perception_s_loops_is_listed() -> None:
    folder = Path(perception_kernel.__file__).parent
    assert set(perception_kernel.MODULES) == {p.stem for p in folder.glob("*_kernel.py")}


def _namespaces() -> list[Any]:
    import importlib

    modules = [importlib.import_module(f"gh_bt.perception.{m}") for m in perception_kernel.MODULES]
    return [render_kernel._LOOPS.get(), *(m._LOOPS.get() for m in modules)]


def test_a_run_calls_each_loop_with_its_declared_argument_types(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from numba import typeof

    from gh_bt.description import RobotDescription
    from gh_bt.jit import argument_types
    from gh_bt.messages import DepthFrame
    from gh_bt.perception import RailPerception, preload
    from gh_bt.sim import DepthRenderer, Pose2D, World

    called: dict[str, set[tuple[Any, ...]]] = {}

    class Recorded:
        """A loop's calls, with the types numba reads from their arguments."""

        def __init__(self, namespace: Any, name: str):
            self.namespace, self.name, self.loop = namespace, name, getattr(namespace, name)

        def __call__(self, *args: Any) -> Any:
            called.setdefault(self.name, set()).add(tuple(typeof(a) for a in args))
            result = self.loop(*args)
            now = getattr(self.namespace, self.name)
            if now is not self:  # a first call put the dispatcher itself in its place
                self.loop = now
                setattr(self.namespace, self.name, self)
            return result

    for namespace in _namespaces():
        for name in list(vars(namespace)):
            monkeypatch.setattr(namespace, name, Recorded(namespace, name))
    camera = RobotDescription.load("thesis").camera
    monkeypatch.setattr(preload, "_loaded", False)  # as in a fresh process
    perception = RailPerception(camera)
    perception.preload()  # every loop of perception, on synthetic frames
    renderer = DepthRenderer(World(), camera)
    pose = Pose2D(-1.5, 0.02, 0.01)
    frames = [renderer.render(pose, c) for c in ("night", "day")] + [renderer.render_clean(pose)]
    for depth in frames:
        perception.measure(DepthFrame(depth, camera, 0.0, 0))

    declared = {
        loop.name: {argument_types(loop.arguments)}
        for loop in [*render_kernel.ahead(), *perception_kernel.ahead()]
    }
    assert called == declared
