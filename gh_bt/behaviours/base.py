"""What every mission behaviour shares: the mission context, the blackboard keys, the bases.

Blackboard keys keep the thesis's topic names; :data:`BLACKBOARD_KEYS` is the one list of them.
The executive writes the sensor keys before each tick and reads ``/velocity_command`` after it:

=========================  =======================================  ========================
key                        value                                    written by
=========================  =======================================  ========================
``/on_rail``               bool or None (proximity sensor)          executive
``/front_range``           float (m) or None (1D LiDAR)             executive
``/camera_info``           :class:`~gh_bt.camera.CameraModel`       executive
``/depth_image``           :class:`~gh_bt.messages.DepthFrame`      executive (on request)
``/correction_request``    :class:`~gh_bt.messages.Correction`      the running correction
``/correction_result``     :class:`CorrectionResult`                executive
``/velocity_command``      :class:`~gh_bt.messages.BodyVelocity`    the running action
``/wheel_set``             :class:`~gh_bt.messages.WheelSet`        executive
``/wheel_set_request``     :class:`~gh_bt.messages.WheelSet`        set_wheels
``/rail_index``            int, 0-based                             for_each_rail
=========================  =======================================  ========================

The executive resets ``/velocity_command`` to zero before every tick, so a command lives for one
tick only: an action that stops writing (because it ended or was halted) stops the robot.

Each mission run keeps its keys in a blackboard namespace of its own
(:attr:`MissionContext.namespace`): behaviours and the executive read and write them by topic
name through a :class:`Board`, and two runs in one process never see each other's values.
"""

from __future__ import annotations

import dataclasses
import math
import uuid
from abc import ABCMeta, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Access, Status

from gh_bt.behaviours.events import Event, Marks
from gh_bt.clock import Clock
from gh_bt.description import RobotDescription
from gh_bt.messages import ZERO_VELOCITY, BodyVelocity, Correction, RailMeasurement

__all__ = [
    "BLACKBOARD_KEYS",
    "CAMERA_INFO",
    "CORRECTION_REQUEST",
    "CORRECTION_RESULT",
    "DEPTH_IMAGE",
    "FRONT_RANGE",
    "ON_RAIL",
    "RAIL_INDEX",
    "VELOCITY_COMMAND",
    "WHEEL_SET",
    "WHEEL_SET_REQUEST",
    "Action",
    "Board",
    "Condition",
    "CorrectionResult",
    "MissionBehaviour",
    "MissionContext",
    "finite_or_none",
]

ON_RAIL = "/on_rail"
FRONT_RANGE = "/front_range"
CAMERA_INFO = "/camera_info"
DEPTH_IMAGE = "/depth_image"
CORRECTION_REQUEST = "/correction_request"
CORRECTION_RESULT = "/correction_result"
VELOCITY_COMMAND = "/velocity_command"
WHEEL_SET = "/wheel_set"
WHEEL_SET_REQUEST = "/wheel_set_request"
RAIL_INDEX = "/rail_index"

#: Every blackboard key of a mission (the thesis's topic names), as in the table above.
BLACKBOARD_KEYS: tuple[str, ...] = (
    ON_RAIL,
    FRONT_RANGE,
    CAMERA_INFO,
    DEPTH_IMAGE,
    CORRECTION_REQUEST,
    CORRECTION_RESULT,
    VELOCITY_COMMAND,
    WHEEL_SET,
    WHEEL_SET_REQUEST,
    RAIL_INDEX,
)


@dataclass(frozen=True)
class CorrectionResult:
    """The answer to one correction request (the thesis's /correction_result).

    Attributes:
        correction: which correction was asked for.
        measurement: what perception found in the frame.
        seq: increases by one with every result the executive writes.
        received: executive clock time the result was computed (s).
    """

    correction: Correction
    measurement: RailMeasurement
    seq: int
    received: float


def new_namespace() -> str:
    """A blackboard namespace no other mission run uses."""

    return f"/gh_bt_{uuid.uuid4().hex[:12]}"


class Board:
    """One py_trees blackboard client in a run's namespace, used by the thesis's topic names.

    ``register_key``, ``get`` and ``set`` take a topic name (``/on_rail``) and act on that key
    inside the client's namespace (``/gh_bt_<id>/on_rail``).

    A topic is one key, read and written as the client's attribute (py_trees's
    ``client.on_rail``): the same access checks as ``client.get`` / ``client.set``, without
    their parsing of nested names (``a.b``, which no topic has); a thesis mission reads and
    writes some 60 000 times.
    """

    def __init__(self, client: py_trees.blackboard.Client):
        self.client = client

    @staticmethod
    def _key(topic: str) -> str:
        return topic.lstrip("/")

    def register_key(self, topic: str, access: Access) -> None:
        self.client.register_key(self._key(topic), access=access)

    def get(self, topic: str) -> Any:
        return getattr(self.client, self._key(topic))

    def set(self, topic: str, value: Any) -> None:
        setattr(self.client, self._key(topic), value)


@dataclass
class MissionContext:
    """Services the executive hands to every behaviour it builds.

    Attributes:
        clock: the executive's clock; behaviours call only ``clock.now()``.
        description: the robot description (limits, geometry, camera).
        layout: the greenhouse layout (:class:`gh_bt.trees.mission.Layout`).
        params: the mission parameters (:class:`gh_bt.trees.model.MissionParams`).
        gains: tuned controller gains (see :mod:`gh_bt.control.laws`).
        events: mission events in order (:class:`~gh_bt.behaviours.events.Event`), handed out
            by the executive to its observers (rail records, log) after every tick.
        active: the actions running now; the governor checks the sensors they need.
        marks: what one behaviour leaves for a later one
            (:class:`~gh_bt.behaviours.events.Marks`).
        namespace: the run's blackboard namespace (see :class:`Board`).
    """

    clock: Clock
    description: RobotDescription
    layout: Any
    params: Any
    gains: Any = None
    events: list[Event] = field(default_factory=list)
    active: set[Any] = field(default_factory=set)
    marks: Marks = field(default_factory=Marks)
    namespace: str = field(default_factory=new_namespace)

    def board(self, owner: py_trees.behaviour.Behaviour | None, name: str) -> Board:
        """A blackboard client named ``name`` in this run's namespace, attached to ``owner``
        (a behaviour, so py_trees' introspection sees it) or free (the executive's)."""

        if owner is None:
            return Board(py_trees.blackboard.Client(name=name, namespace=self.namespace))
        return Board(owner.attach_blackboard_client(name=name, namespace=self.namespace))

    def release(self, behaviours: Iterable[py_trees.behaviour.Behaviour], *boards: Board) -> None:
        """Unregister the clients of ``behaviours`` and ``boards`` and remove every key left in
        this run's namespace: py_trees' blackboard is one per process, and a finished run must
        not keep its frames there."""

        store = py_trees.blackboard.Blackboard
        clients = [c for b in behaviours for c in b.blackboards] + [b.client for b in boards]
        for client in clients:
            if client.unique_identifier in store.clients:
                client.unregister(clear=True)
        prefix = self.namespace + store.separator
        for key in [k for k in store.storage if k.startswith(prefix)]:
            store.unset(key)

    def emit(self, event: Event) -> None:
        """Record a mission event (rail started/done, aligned, recovery, ...), stamped with the
        clock's time now."""

        self.events.append(dataclasses.replace(event, t=round(self.clock.now(), 4)))

    def frame_rate_hz(self, default: float) -> float:
        """Depth frames per second the running actions want (the highest), else ``default``."""

        rates = [r for a in self.active if (r := getattr(a, "frame_rate_hz", None))]
        return max(rates) if rates else default

    def needs(self) -> frozenset[str]:
        """Union of the sensors the running actions need now (:meth:`Action.needs_now`)."""

        out: set[str] = set()
        for a in self.active:
            out |= a.needs_now()
        return frozenset(out)


def finite_or_none(value: Any) -> float | None:
    if value is None:
        return None
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


class MissionBehaviour(py_trees.behaviour.Behaviour, metaclass=ABCMeta):
    """Base of every registered behaviour: a blackboard client and the mission context.

    ``needs`` and ``extra_needs`` are the sensors its type declares (set by
    :func:`~gh_bt.behaviours.schema.register`).
    """

    needs: frozenset[str] = frozenset()
    extra_needs: frozenset[str] = frozenset()
    behaviour_type = ""

    def __init__(self, name: str, ctx: MissionContext):
        super().__init__(name)
        self.ctx = ctx
        self.bb = ctx.board(self, name)

    def read(self, *keys: str) -> None:
        for key in keys:
            self.bb.register_key(key, access=Access.READ)

    def write(self, *keys: str) -> None:
        for key in keys:
            self.bb.register_key(key, access=Access.WRITE)

    def get(self, key: str) -> Any:
        """The blackboard value, or None when nobody has written it yet."""

        try:
            return self.bb.get(key)
        except KeyError:
            return None


class Action(MissionBehaviour):
    """An action that drives the robot.

    Subclasses implement :meth:`start` and :meth:`step`. The base class does the rest:

    * initialise: notes the start time, joins :attr:`MissionContext.active` (so the governor
      checks :attr:`needs`), calls :meth:`start`.
    * update: FAILURE once ``timeout_s`` has passed on the executive's clock; else :meth:`step`.
    * terminate (SUCCESS, FAILURE or halt/INVALID): writes zero to ``/velocity_command``,
      withdraws its correction request, leaves the active set, and calls :meth:`stop_action`.
      It does nothing when the action was not running (py_trees also calls terminate on nodes
      that already finished, when a composite resets them).
    """

    def __init__(self, name: str, ctx: MissionContext, timeout_s: float | None = None):
        super().__init__(name, ctx)
        self.timeout_s = timeout_s
        self.started = 0.0
        self.running = False
        self.requested: Correction | None = None
        #: the sensors of ``extra_needs`` it needs as well now (:meth:`need`)
        self.needing: frozenset[str] = frozenset()
        self.read(ON_RAIL, FRONT_RANGE, CORRECTION_RESULT, WHEEL_SET, RAIL_INDEX)
        self.write(VELOCITY_COMMAND, CORRECTION_REQUEST, WHEEL_SET_REQUEST)

    # -- subclass API ------------------------------------------------------------------------
    def start(self) -> None:
        """Called when the action starts (after the start time is set)."""

    @abstractmethod
    def step(self, now: float) -> Status:
        """One tick of work: drive with :meth:`drive` and return the status."""

    def stop_action(self, new_status: Status) -> None:
        """Called once when the action ends or is halted, after the robot was told to stop."""

    # -- helpers -----------------------------------------------------------------------------
    def need(self, *sensors: str) -> None:
        """Need ``sensors`` fresh from now on besides :attr:`needs` (instead of those named in
        the last call; ``need()`` goes back to ``needs`` alone). Only sensors the type declares
        in ``extra_needs`` can be named."""

        unknown = sorted(set(sensors) - self.extra_needs)
        if unknown:
            raise ValueError(
                f"{self.behaviour_type or type(self).__name__} declares no extra need {unknown}"
            )
        self.needing = frozenset(sensors)

    def needs_now(self) -> frozenset[str]:
        """The sensors the governor must check while it runs: ``needs`` and what :meth:`need`
        added."""

        return self.needs | self.needing

    def result_seq(self) -> int:
        """Sequence number of the correction result on the blackboard now (-1: none yet), to
        tell the results that come after it from it (:meth:`fresh_result`)."""

        result = self.get(CORRECTION_RESULT)
        return result.seq if isinstance(result, CorrectionResult) else -1

    def fresh_result(self, correction: Correction, after_seq: int) -> CorrectionResult | None:
        """The correction result for ``correction`` if it is newer than ``after_seq``, else None."""

        result = self.get(CORRECTION_RESULT)
        if (
            isinstance(result, CorrectionResult)
            and result.seq > after_seq
            and result.correction is correction
        ):
            return result
        return None

    def now(self) -> float:
        return self.ctx.clock.now()

    def elapsed(self) -> float:
        return self.ctx.clock.now() - self.started

    def drive(self, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0) -> None:
        """Command a body velocity for this tick (m/s, m/s, rad/s)."""

        self.bb.set(VELOCITY_COMMAND, BodyVelocity(float(vx), float(vy), float(wz)))

    def request(self, correction: Correction | None) -> None:
        """Ask the executive to run this correction's perception from the next tick on."""

        self.requested = correction
        self.bb.set(CORRECTION_REQUEST, correction)

    def fail(self, message: str) -> Status:
        self.feedback_message = message
        return Status.FAILURE

    def succeed(self, message: str) -> Status:
        self.feedback_message = message
        return Status.SUCCESS

    # -- py_trees hooks ----------------------------------------------------------------------
    def initialise(self) -> None:
        self.started = self.ctx.clock.now()
        self.running = True
        self.feedback_message = ""
        self.ctx.active.add(self)
        self.start()

    def update(self) -> Status:
        if self.timeout_s is not None and self.elapsed() > self.timeout_s:
            return self.fail(f"timed out after {self.elapsed():.1f} s (limit {self.timeout_s:g} s)")
        return self.step(self.ctx.clock.now())

    def terminate(self, new_status: Status) -> None:
        if not self.running:
            return
        self.running = False
        self.bb.set(VELOCITY_COMMAND, ZERO_VELOCITY)
        if self.requested is not None:
            current = self.get(CORRECTION_REQUEST)
            if current == self.requested:
                self.bb.set(CORRECTION_REQUEST, None)
            self.requested = None
        self.ctx.active.discard(self)
        if new_status == Status.INVALID:
            self.feedback_message = "halted"
        self.stop_action(new_status)


class Condition(MissionBehaviour):
    """A check that answers SUCCESS or FAILURE on the tick it is asked; it never drives."""

    def __init__(self, name: str, ctx: MissionContext):
        super().__init__(name, ctx)
        self.read(ON_RAIL, FRONT_RANGE, RAIL_INDEX, CORRECTION_RESULT, WHEEL_SET)

    @abstractmethod
    def check(self) -> tuple[bool, str]:
        """(holds, message) for this tick."""

    def update(self) -> Status:
        ok, message = self.check()
        self.feedback_message = message
        return Status.SUCCESS if ok else Status.FAILURE
