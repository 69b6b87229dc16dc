"""The base class of every node: :class:`SuspNode`, an ``rclpy.node.Node`` that owns what the nodes
share (the common parameters, the model groups it reads, the configuration report, the graph
wait, real-time set-up, the node's outcome and its summary line). A node is written as a
``demo_nodes_py`` node is, plus its physics::

    class RoadNode(SuspNode):
        MODEL_GROUPS = ("vehicle", "strut", "road", "sim")
        NODE_PARAMS = NODE_PARAMS

        def __init__(self):
            super().__init__("road")          # its parameters declared and checked
            self.pub = publisher(self, tp.ROAD)
            ...

        def summary(self):                    # what it did, for its last log line
            return f"sent {self.sent} road messages"

The process that runs it is :func:`susp_ros.ros.runtime.node_main.run_nodes` (one node or many).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping, Sequence

from rclpy.node import Node

from susp_ros.errors import InputError, SuspRosError
from susp_ros.model.params import GROUP_NAMES, Params
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime import convert as cv
from susp_ros.ros.runtime.cpus import check_cpu
from susp_ros.ros.runtime.parameters import (
    NodeParam,
    declare_model_parameters,
    declare_node_parameters,
    install_validation,
)
from susp_ros.ros.runtime.rclpy_private import unlisted
from susp_ros.ros.runtime.realtime import MAX_PRIORITY, CpuKeeper, RealtimeSetup
from susp_ros.ros.runtime.sockets import non_loopback_line
from susp_ros.ros.runtime.spin import take_waiting
from susp_ros.ros.runtime.topics import publisher, subscription
from susp_ros.wire import topics as tp
from susp_ros.wire.conventions import RUN_ID_KEY, new_run_id

# -- the common parameters ----------------------------------------------------------------------

#: The CPU the node's process runs on (``python -m susp_ros.run`` and the launch file set it from
#: their cpus argument, see :mod:`susp_ros.ros.runtime.cpus`).
CPU_AFFINITY = NodeParam(
    "cpu", -1, "the CPU this node's process runs on, all its threads (as taskset -a -c would); -1 = wherever "
    "the OS puts it. python -m susp_ros.run and the launch file set it (cpus:=auto)",
    rule=Rule.integer(-1, 4095, extra=check_cpu),
)

#: The plant's and the controller's: the SCHED_FIFO priority their threads ask for in a realtime run
#: (:mod:`susp_ros.ros.runtime.realtime`).
RT_PRIORITY = NodeParam(
    "rt_priority", 50, "realtime runs: the SCHED_FIFO priority this node's threads ask for (a spinning "
    "loop keeps the normal scheduler; its DDS threads get it), with its memory locked; granted where the "
    "machine permits it (root, CAP_SYS_NICE, RLIMIT_RTPRIO), else the node runs without and says so. "
    "0 = normal scheduler", rule=Rule.integer(0, MAX_PRIORITY),
)

#: The run the node belongs to (see :class:`RunGuard`).
RUN_ID = NodeParam(
    RUN_ID_KEY, "", "the id of the run this node belongs to, reported on /suspension/config (python -m "
    "susp_ros.run and the launch file give every node of a run the same one); '' = the plant makes one and "
    "every other node takes the first plant's it hears. A node that hears a plant, controller or road of "
    "another run says so on /diagnostics and in one log line; the recorder stops",
)


def min_subscribers(default: int, what: str) -> NodeParam:
    """The ``min_subscribers`` parameter: ``what`` says which subscriptions the node waits for."""
    return NodeParam("min_subscribers", default, what, rule=Rule.integer(0, 64))


def startup_timeout(waits_for: str) -> NodeParam:
    """The ``startup_timeout`` parameter of a node that waits for ``waits_for`` before it starts."""
    return NodeParam("startup_timeout", 60.0, f"wall time [s] to wait for {waits_for} before giving up with an "
                     "error; 0 = wait forever", rule=Rule.between(0.0, 86400.0))


# -- how a node ends -----------------------------------------------------------------------------


class StartupTimeout(SuspRosError):
    """A node gave up waiting for its graph; the message says what was missing."""


class Outcome:
    """How a node's run ended, set from inside a callback (an exception raised there would cross
    the executor: the EventsExecutor logs it as FATAL before passing it on)."""

    __slots__ = ("done", "error")

    def __init__(self) -> None:
        self.done = False
        self.error: SuspRosError | None = None


class _Stop:
    """SIGINT or SIGTERM arrived (the process's; a plain flag the run loop reads per callback)."""

    requested = False
    signal = 0


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM arrived: for a callback that loops for long (the player)."""
    return _Stop.requested


def request_stop(signum, frame) -> None:
    """The process's SIGINT and SIGTERM handler (:mod:`~susp_ros.ros.runtime.node_main` installs it).
    It only sets a flag: an exception raised from a signal handler can land inside a C extension
    call (message deserialization) and come out as a different error."""
    _Stop.requested = True
    _Stop.signal = signum


# -- waiting for the graph -----------------------------------------------------------------------


class GraphWait:
    """Wait for a node's graph out loud: what is missing is logged every ``log_every_s``, and
    after ``timeout_s`` (0 = no limit) the node fails with :class:`StartupTimeout`.

    ``missing()`` returns the list of what is still missing (empty: ready).
    """

    def __init__(self, node: SuspNode, missing: Callable[[], list[str]], timeout_s: float,
                 log_every_s: float = 2.0) -> None:
        self.node = node
        self.missing = missing
        self.timeout_s = timeout_s
        self.log_every_s = log_every_s
        self.started = time.monotonic()
        self.last_log = self.started

    def check(self) -> bool:
        """True once nothing is missing; logs while waiting, fails the node at the timeout (call it
        from a timer)."""
        missing = self.missing()
        if not missing:
            return True
        now = time.monotonic()
        waited = now - self.started
        if self.timeout_s > 0 and waited >= self.timeout_s:
            self.node.fail(StartupTimeout(
                f"{self.node.get_name()}: gave up after startup_timeout = {self.timeout_s:g} s waiting for "
                + "; ".join(missing)
            ))
            return False
        if now - self.last_log >= self.log_every_s:
            self.last_log = now
            self.node.get_logger().info(f"waiting ({waited:.0f} s) for " + "; ".join(missing))
        return False


def subscribers_missing(pub, need: int, what: str) -> list[str]:
    """``["<what>: 1 of 2 subscribers"]`` when ``pub`` has fewer than ``need`` matched subscriptions."""
    have = pub.get_subscription_count()
    return [f"{what}: {have} of {need} subscribers"] if have < need else []


class ReadyGate:
    """Hold a node's inputs until its graph is ready, then pass them on in order.

    A reply sent before the plant (and the recorder) are matched would be lost; the gate keeps
    the inputs that arrive early instead. ``wait`` says what is missing (logged while waiting).
    """

    def __init__(self, node: Node, wait: GraphWait, handler: Callable[[object], None]) -> None:
        self.wait = wait
        self.handler = handler
        self.pending: list = []
        self.ready = False
        self.timer = node.create_timer(0.01, self._check)

    def _check(self) -> None:
        if self.wait.check():
            self.ready = True
            self.timer.cancel()
            pending, self.pending = self.pending, []
            for item in pending:
                self.handler(item)

    def __call__(self, item) -> None:
        if self.ready:
            self.handler(item)
        else:
            self.pending.append(item)


# -- the run a node belongs to, and its configuration report -------------------------------------

#: The nodes whose reports of another run id mean that a second run shares the domain.
RUN_SOURCES = ("plant", "controller", "road")


class RunGuard:
    """The run a node belongs to, and the other runs it hears on ``/suspension/config``.

    The run id is the node's ``run_id`` parameter (:data:`RUN_ID`); without one, the node that
    ``makes_run_id`` (the plant) draws one, and any other node adopts the first plant's it hears
    (``on_adopt()`` is called then). A report from a plant, controller or road with another run
    id is another run on this domain: the node says so once per other run, in one log line and
    as an ERROR status on ``/diagnostics``, and ``on_other(text)`` is called. ``on_report(sender,
    values)`` is called with every configuration report of this run (or of no run id) it hears.
    """

    def __init__(
        self,
        node: Node,
        *,
        makes_run_id: bool = False,
        on_adopt: Callable[[], None] | None = None,
        on_other: Callable[[str], None] | None = None,
        on_report: Callable[[str, dict[str, str]], None] | None = None,
    ) -> None:
        self.node = node
        self.on_report = on_report
        given = node.get_parameter(RUN_ID_KEY).value if node.has_parameter(RUN_ID_KEY) else ""
        if given and not given.isalnum():
            raise InputError(f"{RUN_ID_KEY}: must be letters and digits (got {given!r})")
        self.run_id = given or (new_run_id() if makes_run_id else "")
        self.on_adopt, self.on_other = on_adopt, on_other
        self.others: dict[str, str] = {}  # other run id -> what was heard of it first
        self.diag_pub = publisher(node, tp.DIAGNOSTICS)
        self.sub = subscription(node, tp.CONFIG, self._on_config)

    def same_run(self, status) -> bool:
        """True for a configuration status of this run (or of a node that reports no run id)."""
        run_id = next((kv.value for kv in status.values if kv.key == RUN_ID_KEY), "")
        return not run_id or not self.run_id or run_id == self.run_id

    def _on_config(self, msg) -> None:
        for status in msg.status:
            name = status.name
            if not (name.startswith("susp_ros: ") and name.endswith(" configuration")):
                continue
            sender = name[len("susp_ros: ") : -len(" configuration")]
            run_id = next((kv.value for kv in status.values if kv.key == RUN_ID_KEY), "")
            if self.on_report is not None and (not run_id or not self.run_id or run_id == self.run_id):
                self.on_report(sender, {kv.key: kv.value for kv in status.values})
            if not run_id or run_id == self.run_id:
                continue
            if not self.run_id:
                if sender == "plant":
                    self.run_id = run_id
                    self.node.get_logger().info(f"run id {run_id}: taken from the plant's configuration report")
                    if self.on_adopt is not None:
                        self.on_adopt()
                continue
            if sender in RUN_SOURCES and run_id not in self.others:
                self._other_run(sender, run_id)

    def _other_run(self, sender: str, run_id: str) -> None:
        text = (
            f"another run on this domain: a {sender} of run {run_id} (this is run {self.run_id}); "
            "its messages mix with this run's"
        )
        self.others[run_id] = text
        self.node.get_logger().error(f"{self.node.get_name()}: {text}")
        self.diag_pub.publish(cv.diagnostic_msg(
            0, f"susp_ros: {self.node.get_name()}", 2, "another run on this domain",
            {RUN_ID_KEY: self.run_id, "other_run_id": run_id, "other_node": sender},
        ))
        if self.on_other is not None:
            self.on_other(text)


class ConfigReporter:
    """The node's configuration on the latched ``/suspension/config`` topic: what it runs,
    as facts (the recorder labels the bag from these, not from what it was told), with the run id
    of its :class:`RunGuard` (``makes_run_id``, ``on_other``, ``on_report``: see there)."""

    def __init__(self, node: Node, *, makes_run_id: bool = False, on_other: Callable[[str], None] | None = None,
                 on_report: Callable[[str, dict[str, str]], None] | None = None) -> None:
        self.node = node
        self.pub = publisher(node, tp.CONFIG)
        self.values: dict[str, object] | None = None
        self.stamp_ns = 0
        self.guard = RunGuard(node, makes_run_id=makes_run_id, on_adopt=self._again, on_other=on_other,
                              on_report=on_report)

    @property
    def run_id(self) -> str:
        return self.guard.run_id

    def report(self, values: Mapping[str, object], stamp_ns: int = 0) -> None:
        self.values, self.stamp_ns = dict(values), stamp_ns
        name = f"susp_ros: {self.node.get_name()} configuration"
        facts = {**self.values, RUN_ID_KEY: self.guard.run_id}
        self.pub.publish(cv.diagnostic_msg(stamp_ns, name, 0, "configuration", facts))

    def _again(self) -> None:
        """The run id is known now: the report again, with it."""
        if self.values is not None:
            self.report(self.values, self.stamp_ns)


#: Wall time [s] a node gives its reliable subscribers, while it shuts down, to acknowledge what it
#: sent (:func:`wait_acked`; the plant's). A dead subscriber never does: a process that stops the
#: nodes must wait at least this long before it takes a node that has not ended for a hung one.
SHUTDOWN_ACK_WAIT_S = 15.0


def wait_acked(publishers, timeout_s: float) -> bool:
    """Give reliable subscribers up to ``timeout_s`` in all to acknowledge what was sent (called
    while a node shuts down; returns at once when everything is acknowledged). False when
    something was still unacknowledged at the deadline (a subscriber that died, or one too slow)."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    acked = True
    for pub in publishers:
        left = max(0.0, deadline - time.monotonic())
        try:
            acked = bool(pub.wait_for_all_acked(Duration(seconds=left))) and acked
        except Exception:  # noqa: BLE001 - best effort during shutdown
            acked = False
    return acked


# -- the base class ------------------------------------------------------------------------------


class SuspNode(Node):
    """A node of the package: an ``rclpy.node.Node`` whose class says what it reads.

    ``MODEL_GROUPS``: the model groups it reads, declared with their rules (``READ_ONLY_GROUPS``
    of them fixed while it runs; None: all); the model is ``self.params``. ``NODE_PARAMS``: its
    node parameters (the common ones from here: :data:`CPU_AFFINITY`, :data:`RT_PRIORITY`,
    :data:`RUN_ID`, :func:`min_subscribers`, :func:`startup_timeout`), declared and checked, their
    values ``self.values``; ``RENAMED_PARAMS`` (old name -> new) the names it had before, refused
    with the new one when given. A change of a parameter while it runs is checked in the on-set callback
    (the rules, then :meth:`check_model`) and applied after it is set (:meth:`apply_model`,
    :meth:`apply_params`).

    The node ends its run with :meth:`finish` (done) or :meth:`fail` (a user-facing error: one
    line, exit status 2); its process's loop reads ``self.outcome``. ``spins``: it runs a
    :class:`~susp_ros.ros.runtime.spin.SpinClock` (set before the loop starts); ``polled``: its
    subscriptions that no executor runs (the loop takes their messages: :meth:`drain`). When the
    loop ends the node logs one summary line: :meth:`summary` (what it did), for how long, how
    it ended.
    """

    MODEL_GROUPS: tuple[str, ...] = ()
    READ_ONLY_GROUPS: tuple[str, ...] | None = None
    NODE_PARAMS: tuple[NodeParam, ...] = ()
    RENAMED_PARAMS: Mapping[str, str] = {}

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.outcome = Outcome()
        self.spins = False
        self.polled: list = []
        self.loop_spins = False  # whether the loop of its process spins (set when the loop starts)
        self.started_at: float | None = None
        self._start_lines: list[tuple[bool, str]] = []
        groups = tuple(self.MODEL_GROUPS)
        read_only = groups if self.READ_ONLY_GROUPS is None else tuple(self.READ_ONLY_GROUPS)
        unknown = [g for g in groups if g not in GROUP_NAMES]
        if unknown:
            raise ValueError(f"{type(self).__name__}.MODEL_GROUPS: no model group {', '.join(unknown)}")
        self.params: Params | None = (
            declare_model_parameters(self, groups=groups, read_only_groups=read_only) if groups else None)
        self.values = declare_node_parameters(self, self.NODE_PARAMS, self.RENAMED_PARAMS)
        install_validation(self, on_model_change=self.check_model, on_model_applied=self.apply_model,
                           node_specs=self.NODE_PARAMS, on_node_change=self.apply_params)

    # -- callbacks ---------------------------------------------------------------------------

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        """rclpy's, with a callback that does nothing once the node is done (:meth:`while_running`)."""
        return super().create_subscription(msg_type, topic, self.while_running(callback), *args, **kwargs)

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        """rclpy's, with a callback that does nothing once the node is done (:meth:`while_running`)."""
        return super().create_timer(timer_period_sec, self.while_running(callback), *args, **kwargs)

    def while_running(self, callback: Callable) -> Callable:
        """``callback``, doing nothing once ``outcome.done`` is set. A node that is done stays on its
        process's executor until the process closes (node_main's loop stops running it this way, not
        by ``remove_node``: see :meth:`~susp_ros.ros.runtime.node_main._Loop.run`). Its signature
        is ``callback``'s (rclpy reads it to tell a message-only callback from one with MessageInfo)."""

        @functools.wraps(callback)
        def guarded(*args):
            if not self.outcome.done:
                return callback(*args)
            return None

        return guarded

    # -- parameters --------------------------------------------------------------------------

    @property
    def cpu(self) -> int:
        """The node's ``cpu`` parameter (-1: none, or the node has none)."""
        return self.values.get(CPU_AFFINITY.name, -1)

    def check_model(self, new: Params) -> str | None:
        """A model change asked for while the node runs: the reason to refuse it (None: accepted)."""
        return None

    def apply_model(self, new: Params) -> None:
        """A model change accepted and set: used from the node's next period."""
        self.params = new

    def apply_params(self, changes: dict) -> None:
        """Node parameters changed while the node runs (accepted and set): ``{name: value}``."""

    # -- start-up ----------------------------------------------------------------------------

    def log_at_start(self, text: str, *, warning: bool = False) -> None:
        """A start-up line, logged when the loop starts (a process refused while its nodes are made
        says its one line only)."""
        self._start_lines.append((warning, text))

    def graph_wait(self, missing: Callable[[], list[str]]) -> GraphWait:
        """Wait for what ``missing()`` lists, for the node's ``startup_timeout`` (:class:`GraphWait`)."""
        return GraphWait(self, missing, self.values["startup_timeout"])

    def start(self, *, loop_spins: bool = False, check_sockets: bool = True) -> None:
        """The process's loop starts (called by it once every node is made): the start-up lines, and
        one line when the process's IP sockets are not all on loopback (``check_sockets``: once a
        process)."""
        self.loop_spins = loop_spins
        self.started_at = time.monotonic()
        lines, self._start_lines = self._start_lines, []
        for warning, text in lines:  # (rclpy refuses one call site logging at two severities)
            if warning:
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
        line = non_loopback_line() if check_sockets else None
        if line is not None:
            self.get_logger().warning(line)

    def realtime_setup(self, *, realtime: bool, spinning: bool = False, keep_awake: bool = False) -> RealtimeSetup:
        """Ask for the real-time practice of :mod:`susp_ros.ros.runtime.realtime` for the node's process
        (``realtime``: a realtime run, which gets its ``rt_priority``; lock-step keeps the normal
        scheduler: its loop is busy all the run), and log the one line of what it got. ``spinning``:
        the calling thread spins (so does the loop of a process that runs a spin clock), and keeps
        the normal scheduler. ``keep_awake``: the node's CPU (its ``cpu``, when it has one) is kept
        from sleeping while the run lasts (:class:`~susp_ros.ros.runtime.realtime.CpuKeeper`, on
        ``setup.keeper``: stop it at the end of the run)."""
        priority = self.values.get(RT_PRIORITY.name, 0) if realtime else 0
        setup = RealtimeSetup(priority, lock=realtime, spinning=spinning or self.loop_spins)
        setup.apply()
        cpu = self.cpu
        placed = f"CPU {cpu}" if cpu >= 0 else "CPU: wherever the OS puts it"
        if keep_awake and cpu >= 0:
            keeper = CpuKeeper(cpu)
            why = keeper.start()
            setup.keeper = keeper if why is None else None
            placed += (f", not kept awake ({why})" if why
                       else ", kept awake (a SCHED_IDLE process when nothing else runs)")
        elif keep_awake:
            placed += ", not kept awake (no cpu of its own)"
        self.get_logger().info(setup.line(placed) if realtime else f"real time: lock-step (sim time), normal "
                               f"scheduler; {placed}")
        return setup

    # -- the loop's side -----------------------------------------------------------------------

    def unlist_subscriptions(self) -> None:
        """Take every subscription of the node off the executor onto ``polled`` (a process whose
        loop spins: the loop takes their messages; see
        :class:`~susp_ros.ros.runtime.spin.SpinExecutor`)."""
        for sub in list(self.subscriptions):
            self.polled.append(unlisted(self, sub))

    def drain(self, limit: int = 10000) -> int:
        """Take every message already waiting on the node's subscriptions and run its callback.

        rclpy's SingleThreadedExecutor rebuilds its wait set for each callback it runs; at 1 kHz with
        ten topics that, not the work, is what limits a node. Taking the queued messages directly
        costs one take per message. Order across topics is that of the subscriptions, which no node
        here depends on (lock-step matches by stamp). The ``polled`` subscriptions too.
        """
        return take_waiting([*self.subscriptions, *self.polled], limit)

    # -- the outcome ---------------------------------------------------------------------------

    def finish(self) -> None:
        """The node has done its job (the plant at the end of its run): its loop ends, exit status 0
        (in a composed process the other nodes go on)."""
        self.outcome.done = True

    def fail(self, error: SuspRosError) -> None:
        """The node cannot go on (a graph that never came up): its loop ends, one line, exit status 2
        (in a composed process it ends the process all the same)."""
        self.outcome.error = error
        self.outcome.done = True

    def close(self) -> None:
        """The loop has ended: let go of what the node holds (the recorder closes its bag). A
        :class:`~susp_ros.errors.SuspRosError` raised here is one line and exit status 2."""

    def discard(self) -> None:
        """The process was refused after this node was made (a composed process's command line):
        nothing of it stays (the recorder's new bag folder)."""

    def summary(self) -> str:
        """What the node did, for its summary line (a few words)."""
        return "ran"

    def summary_line(self, ending: str) -> str:
        """The node's last log line: what it did, for how long, how it ended (``ending``)."""
        ran = time.monotonic() - self.started_at if self.started_at is not None else 0.0
        return f"summary: {self.summary()}; {ran:.1f} s; {ending}"


def stop_ending() -> str:
    """How a node stopped by the process's signal ended, in a few words."""
    import signal

    try:
        name = signal.Signals(_Stop.signal).name
    except ValueError:
        name = "a signal"
    return f"stopped by {name}"


__all__: Sequence[str] = (
    "CPU_AFFINITY", "RT_PRIORITY", "RUN_ID", "SHUTDOWN_ACK_WAIT_S", "ConfigReporter", "GraphWait", "Outcome",
    "ReadyGate", "RunGuard", "StartupTimeout", "SuspNode", "min_subscribers", "request_stop", "startup_timeout",
    "stop_requested", "subscribers_missing", "wait_acked",
)
