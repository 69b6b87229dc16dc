"""What every node shares: init, spin, clean shutdown on SIGINT/SIGTERM, one-line errors,
waiting for the graph out loud, and the configuration report on ``/suspension/config``."""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from susp_ros.errors import InputError, SuspRosError
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime import convert as cv
from susp_ros.ros.runtime.cpus import check_cpu, pin_process
from susp_ros.ros.runtime.parameters import (
    NodeParam,
    check_params_files,
    rcl_log_silenced,
    rcl_reason,
    ros_arguments,
    start_overrides,
)
from susp_ros.ros.runtime.rclpy_private import EventsExecutorBase, RCLError, events_executor, take, unlisted
from susp_ros.ros.runtime.realtime import MAX_PRIORITY, CpuKeeper, RealtimeSetup
from susp_ros.ros.runtime.topics import publisher, subscription
from susp_ros.wire import topics as tp
from susp_ros.wire.conventions import RUN_ID_KEY, new_run_id

#: Every node's: the CPU its process runs on (``python -m susp_ros.run`` and the launch file set it
#: from their cpus argument, see :mod:`susp_ros.ros.runtime.cpus`).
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


def realtime_setup(node, *, realtime: bool, spinning: bool = False, keep_awake: bool = False) -> RealtimeSetup:
    """Ask for the real-time practice of :mod:`susp_ros.ros.runtime.realtime` for ``node``'s process
    (``realtime``: a realtime run, which gets its ``rt_priority``; lock-step keeps the normal
    scheduler: its loop is busy all the run), and log the one line of what it got. ``spinning``: the
    calling thread spins (so does the loop of a process that runs a :class:`SpinClock`), and keeps the
    normal scheduler. ``keep_awake``: the node's CPU (its ``cpu``, when it has one) is kept from
    sleeping while the run lasts (:class:`~susp_ros.ros.runtime.realtime.CpuKeeper`, on ``setup.keeper``:
    stop it at the end of the run)."""
    priority = node.get_parameter(RT_PRIORITY.name).value if realtime and node.has_parameter(RT_PRIORITY.name) else 0
    setup = RealtimeSetup(priority, lock=realtime, spinning=spinning or _PROCESS_SPINS[0])
    setup.apply()
    cpu = _cpu_of(node)
    placed = f"CPU {cpu}" if cpu >= 0 else "CPU: wherever the OS puts it"
    if keep_awake and cpu >= 0:
        keeper = CpuKeeper(cpu)
        why = keeper.start()
        setup.keeper = keeper if why is None else None
        placed += f", not kept awake ({why})" if why else ", kept awake (a SCHED_IDLE process when nothing else runs)"
    elif keep_awake:
        placed += ", not kept awake (no cpu of its own)"
    node.get_logger().info(setup.line(placed) if realtime else f"real time: lock-step (sim time), normal "
                           f"scheduler; {placed}")
    return setup


class _Outcome:
    """How the spin loop should end, set from inside a callback (an exception raised there would
    cross the executor: the EventsExecutor logs it as FATAL before passing it on)."""

    done = False
    stop = False  # SIGINT or SIGTERM arrived (a plain flag: the spin loop reads it per callback)
    error: SuspRosError | None = None


_OUTCOME = _Outcome()
# A composed process (:func:`run_nodes`): each node's own outcome, and whether any changed since
# the spin loop last looked (one flag to read per callback instead of one per node).
_NODE_OUTCOMES: dict[int, _Outcome] = {}
_CHANGED = _Outcome()


def _outcome_of(node) -> _Outcome:
    outcome = _NODE_OUTCOMES.get(id(node)) if node is not None else None
    if outcome is None:
        return _OUTCOME
    _CHANGED.done = True
    return outcome


def finish_run(node=None) -> None:
    """The node has done its job (the plant at the end of its run): its loop ends, exit status 0.
    ``node``: the node that is done (in a composed process the others go on)."""
    _outcome_of(node).done = True


def fail_run(error: SuspRosError, node=None) -> None:
    """The node cannot go on (a graph that never came up): the loop ends, one line, exit status 2.
    ``node``: the node that failed (in a composed process it ends the process all the same)."""
    outcome = _outcome_of(node)
    outcome.error = error
    outcome.done = True


class StartupTimeout(SuspRosError):
    """A node gave up waiting for its graph; the message says what was missing."""


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM arrived: for a callback that loops for long (the player)."""
    return _OUTCOME.stop


def _request_stop(signum, frame) -> None:
    # SIGINT/SIGTERM only set a flag: an exception raised from a signal handler can land inside
    # a C extension call (message deserialization) and come out as a different error.
    _OUTCOME.stop = True


class GraphWait:
    """Wait for a node's graph out loud: what is missing is logged every ``log_every_s``, and
    after ``timeout_s`` (0 = no limit) the node gives up with :class:`StartupTimeout`.

    ``missing()`` returns the list of what is still missing (empty: ready).
    """

    def __init__(self, node, missing: Callable[[], list[str]], timeout_s: float, log_every_s: float = 2.0) -> None:
        self.node = node
        self.missing = missing
        self.timeout_s = timeout_s
        self.log_every_s = log_every_s
        self.started = time.monotonic()
        self.last_log = self.started

    def check(self) -> bool:
        """True once nothing is missing; logs and raises while waiting (call it from a timer)."""
        missing = self.missing()
        if not missing:
            return True
        now = time.monotonic()
        waited = now - self.started
        if self.timeout_s > 0 and waited >= self.timeout_s:
            fail_run(StartupTimeout(
                f"{self.node.get_name()}: gave up after startup_timeout = {self.timeout_s:g} s waiting for "
                + "; ".join(missing)
            ), self.node)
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

    def __init__(self, node, wait: GraphWait, handler: Callable[[object], None]) -> None:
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


#: Every node's: the run it belongs to (see :class:`RunGuard`).
RUN_ID = NodeParam(
    RUN_ID_KEY, "", "the id of the run this node belongs to, reported on /suspension/config (python -m "
    "susp_ros.run and the launch file give every node of a run the same one); '' = the plant makes one and "
    "every other node takes the first plant's it hears. A node that hears a plant, controller or road of "
    "another run says so on /diagnostics and in one log line; the recorder stops",
)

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
        node,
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
                    self.node.get_logger().info(f"run {run_id}: the plant's")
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

    def __init__(self, node, *, makes_run_id: bool = False, on_other: Callable[[str], None] | None = None,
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


def drain(node, limit: int = 10000) -> int:
    """Take every message already waiting on the node's subscriptions and run its callback.

    rclpy's SingleThreadedExecutor rebuilds its wait set for each callback it runs; at 1 kHz with
    ten topics that, not the work, is what limits a node. Taking the queued messages directly
    costs one take per message. Order across topics is
    that of the subscriptions, which no node here depends on (lock-step matches by stamp).
    The node's ``polled`` subscriptions (ones no executor runs: the batched recorder's) too.
    """
    return take_waiting([*node.subscriptions, *getattr(node, "polled", ())], limit)


def take_waiting(subscriptions: list, limit: int = 10000) -> int:
    """Take what is waiting on ``subscriptions``, one message of each in turn, and run each
    subscription's callback on it, until none is left or ``limit`` were taken; how many."""
    done = 0
    busy = True
    while busy and done < limit:
        busy = False
        for sub in subscriptions:
            msg = take(sub)
            if msg is None:
                continue
            busy = True
            done += 1
            sub.callback(msg)
    return done


def _cpu_of(node) -> int:
    return node.get_parameter(CPU_AFFINITY.name).value if node.has_parameter(CPU_AFFINITY.name) else -1


def _pin(node) -> None:
    """Pin the process to the node's ``cpu`` (declared and checked with its NODE_PARAMS)."""
    cpu = _cpu_of(node)
    if cpu >= 0:
        pin_process(cpu)
        node.get_logger().info(f"running on CPU {cpu}")


def _pin_all(nodes) -> None:
    """Pin a composed process to every CPU its nodes' ``cpu`` parameters name (none: not pinned)."""
    cpus = {cpu for cpu in map(_cpu_of, nodes) if cpu >= 0}
    if cpus:
        pin_process(cpus)
        next(iter(nodes)).get_logger().info(f"process running on CPU {', '.join(map(str, sorted(cpus)))}")


def _init_ros(args: list[str]) -> tuple[int | None, list[tuple[str, str]], list[str]]:
    """rclpy initialized for ``args`` (its params files checked first): (None, -p overrides, params
    files), or (exit status 2, ...) after one line on stderr for a command line that is refused."""
    files, overrides = ros_arguments(args)
    try:
        check_params_files(files)  # before rcl reads them: one line, not rcl's traceback or its silence
        with rcl_log_silenced():
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except SuspRosError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2, overrides, files
    except RCLError as exc:  # a command line rcl refuses (the files passed the check above): a -p value
        print(f"error: ROS refused the command line ({rcl_reason(exc)})", file=sys.stderr)
        return 2, overrides, files
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    return None, overrides, files


def _close_nodes(nodes: list, executor, *, close: bool = True) -> int:
    """Close the nodes in order (``node.close()``: the recorder closes its bag there; not with
    ``close=False``), then let go of them; 2 when a close failed with a user error (one line each),
    else 0. From here on the process only finishes: SIGINT and SIGTERM are ignored (see
    :func:`run_node`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    status = 0
    for node in nodes if close else ():
        close = getattr(node, "close", None)
        if close is not None:
            try:
                close()
            except SuspRosError as exc:  # (the recorder's bag that cannot be finished: a full disk)
                print(f"error: {exc}", file=sys.stderr)
                status = 2
    if executor is not None:  # the executor lets go of the nodes' entities before they are destroyed
        for node in executor.get_nodes():
            executor.remove_node(node)
        executor.shutdown()
    for node in nodes:
        for sub in getattr(node, "polled", ()):  # (subscriptions no executor runs: the node does not destroy them)
            sub.destroy()
        node.polled = []
        node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return status


@contextmanager
def _stderr_held():
    """Hold what is written to stderr (file descriptor 2: the nodes' log lines) until the block ends,
    then write it out; dropped instead when the block sets ``held.drop`` (a composed process refused
    after some of its nodes were made says its one line, as a node alone does)."""
    sys.stderr.flush()
    saved = os.dup(2)
    held = tempfile.TemporaryFile()  # noqa: SIM115 - closed below
    held.drop = False
    os.dup2(held.fileno(), 2)
    try:
        yield held
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        if not held.drop:
            held.seek(0)
            data = held.read()
            if data:
                os.write(2, data)
        held.close()


class SpinClock:
    """A periodic callback that the process's :class:`SpinExecutor` fires on time without ever
    sleeping: the realtime plant's ``clock:=spin``. A timer that sleeps in the executor is woken by
    the OS, and on a virtual machine a sleeping CPU can take milliseconds to come back
    (docs/benchmarks.md); the price of never sleeping is one CPU at 100 % while the clock runs.
    Like an rcl timer it skips the periods it missed (the plant counts them)."""

    def __init__(self, period_s: float, callback: Callable[[], None]) -> None:
        self.period_s = float(period_s)
        self.callback = callback
        self.due = time.monotonic() + self.period_s
        _CLOCKS.append(self)

    def fire_if_due(self, now: float) -> None:
        if now < self.due:
            return
        self.due += self.period_s
        if self.due <= now:  # periods missed: the next one still ahead
            self.due = now + self.period_s - (now - self.due) % self.period_s
        self.callback()

    def cancel(self) -> None:
        if self in _CLOCKS:
            _CLOCKS.remove(self)


_CLOCKS: list[SpinClock] = []
# Whether this process's loop spins (a node of it runs a SpinClock): its thread keeps the normal scheduler.
_PROCESS_SPINS = [False]
#: The executor's wait when every subscription is the loop's and no clock runs yet (before the
#: realtime plant's first tick): what arrives waits at most this long.
IDLE_POLLED_S = 0.002
#: While a :class:`SpinClock` runs, how often the loop lets the executor run one of its events
#: (timers, services); each such call may sleep, so not more often (docs/benchmarks.md).
EXECUTOR_EVERY_S = 0.005


def spins(node) -> bool:
    """Whether ``node`` runs a :class:`SpinClock` (its ``spins`` attribute, set before it spins)."""
    return bool(getattr(node, "spins", False))


def _polled(nodes) -> None:
    """Every subscription of ``nodes`` taken off the executor and put on its node's ``polled``
    list (made if missing), for a process whose loop runs a :class:`SpinClock`: the executor runs
    only every :data:`EXECUTOR_EVERY_S` then, and the loop takes the messages. A message
    published in the process is delivered to its subscriptions within ``publish`` (Fast DDS's
    intra-process delivery), so a composed controller answers within the plant's period."""
    for node in nodes:
        if not hasattr(node, "polled"):
            node.polled = []
        for sub in list(node.subscriptions):
            node.polled.append(unlisted(node, sub))


class SpinExecutor(EventsExecutorBase):
    """The EventsExecutor of a process whose loop spins (a node that :func:`spins`: the realtime
    plant on its spin clock), extended at rclpy's extension point, ``spin_once``.

    Its subscriptions are the ones :func:`_polled` took off the executor (``polled``: one list per
    node still spinning). While a :class:`SpinClock` runs, ``spin_once`` never waits: it fires the
    clock when due, takes what waits on ``polled``, and lets the EventsExecutor run one event (a
    timer, a service) once every :data:`EXECUTOR_EVERY_S`; in the other turns it gives the CPU to
    any other thread ready on it (``sched_yield``: a controller pinned beside the plant). Before a
    clock runs (the realtime plant's start) it takes what waits and lets the EventsExecutor wait
    up to :data:`IDLE_POLLED_S` for an event."""

    def __init__(self, context) -> None:
        super().__init__(context)
        self.polled: list[list] = []
        self.executor_at = 0.0

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if not _CLOCKS:
            for subs in self.polled:
                take_waiting(subs, TURN_LIMIT)
            super().spin_once(timeout_sec=IDLE_POLLED_S)
            return
        now = time.monotonic()
        for clock in list(_CLOCKS):
            clock.fire_if_due(now)
        for subs in self.polled:
            take_waiting(subs, TURN_LIMIT)
        if now >= self.executor_at:
            self.executor_at = now + EXECUTOR_EVERY_S
            super().spin_once(timeout_sec=0)
        else:
            os.sched_yield()


class _Loop:
    """The spin loop of a node process (one :meth:`turn` per callback) and its executor: a
    :class:`SpinExecutor` for nodes of which one :func:`spins` (with the EventsExecutor), else an
    EventsExecutor (``SUSP_ROS_EXECUTOR=single``: a SingleThreadedExecutor) that runs everything,
    waiting up to 0.1 s for its next event."""

    def __init__(self, nodes) -> None:
        self.events = os.environ.get("SUSP_ROS_EXECUTOR", "events") == "events"
        self.spin = self.events and any(map(spins, nodes))
        if self.spin:
            _PROCESS_SPINS[0] = True
            _polled(nodes)
            self.executor = events_executor(SpinExecutor)
        else:
            self.executor = events_executor() if self.events else SingleThreadedExecutor()
        self.keep(nodes)

    def keep(self, nodes) -> None:
        """Take from the ``polled`` subscriptions of ``nodes`` only (the nodes still spinning)."""
        if self.spin:
            self.executor.polled = [node.polled for node in nodes]

    def turn(self) -> None:
        """One turn of the executor (:meth:`SpinExecutor.spin_once` when the loop spins)."""
        self.executor.spin_once(timeout_sec=0.1)


#: Messages a loop turn takes from one node's polled subscriptions before the executor's turn.
TURN_LIMIT = 32


def run_node(factory: Callable[[], object], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until done, interrupted or shut down.

    SIGINT and SIGTERM end the loop between callbacks; the messages already queued are still
    handed to the node, then ``node.close()`` runs (the recorder closes its bag there). Once the
    loop has ended both are ignored: a node signalled while it closes or exits keeps its status.
    Exit status: 0 when finished or interrupted cleanly, 2 for a user error (a params file that is
    not one or that rcl cannot parse, checked before rcl reads it; a bad parameter or a ``-p`` the
    node did not take; a graph that never came up: one line on stderr naming it), 1 for anything
    else (with its traceback: a bug, not a user error).
    """
    args = list(args if args is not None else sys.argv)
    refused, overrides, _ = _init_ros(args)
    if refused is not None:
        return refused
    node = executor = None
    status = 0
    try:
        start_overrides(overrides)  # checked once the node has declared its parameters
        node = factory()
        _pin(node)
        loop = _Loop([node])
        executor, events = loop.executor, loop.events
        executor.add_node(node)
        outcome, turns = _OUTCOME, 0
        while not outcome.stop and not outcome.done:  # once per callback: keep it cheap
            loop.turn()
            if not events and not outcome.done:
                drain(node)
            turns += 1
            if turns % 256 == 0 and not rclpy.ok():  # (a lock and a call into rcl: not every time)
                break
        if outcome.stop and not outcome.done:
            drain(node)  # keep what had already arrived (the recorder writes it to the bag)
        if _OUTCOME.error is not None:
            raise _OUTCOME.error
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except SuspRosError as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    finally:
        # From here on the node only finishes. A SIGINT or SIGTERM now (launch sends SIGINT to every
        # node when the launch ends; a second Ctrl-C) changes nothing, and must not kill the process
        # while Python finalizes: it resets a Python handler to the default there, and the signal
        # would end a clean exit as "exit code -2". Ignored, it leaves the exit status as it is.
        if node is not None:
            status = _close_nodes([node], executor) or status
        else:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            if rclpy.ok():
                rclpy.shutdown()
    return status


#: The order in which a composed process closes its nodes: the sources first, the recorder last (it
#: keeps everything they sent); any other node before them.
CLOSE_ORDER = ("plant", "controller", "road", "recorder")

#: What a node of a composed process serves: once the plant of the process is done, so are these
#: (they answer its states and its clock; run alone they notice it left the graph 2 s later).
SERVES_THE_PLANT = ("controller", "road")


def run_nodes(factories: Mapping[str, Callable[[], object]], args: list[str] | None = None) -> int:
    """A composed process: the nodes of ``factories`` (name -> factory, made in that order) in one
    process and one executor, spun until every node is done, one fails, or SIGINT/SIGTERM arrives.

    Each node behaves as it does alone (:func:`run_node`), with these rules for the process:
    a node that is done leaves the executor; once the plant is done so are the nodes that serve it
    (:data:`SERVES_THE_PLANT`); a node that fails ends the process (every node closed at once);
    SIGINT/SIGTERM lets every node take what had arrived first; the nodes are closed in
    :data:`CLOSE_ORDER` (the recorder last: it keeps everything the others sent). A process refused
    before it spins closes none of them and discards what they made (``node.discard()``: the
    recorder's new bag folder). ``-p name:=value`` goes to every node that has ``name`` and
    ``-p node:name:=value`` to that node only (rcl's rules); one that no node takes, a node prefix
    or a params-file section naming no node of the process, or a section key its node does not
    have, is one line and exit status 2. The process runs on the CPUs its nodes' ``cpu`` parameters
    name (all of them; none given: wherever the OS puts it). Exit status as :func:`run_node`'s.
    """
    from susp_ros.ros.runtime.parameters import check_overrides_claimed, check_param_sections

    args = list(args if args is not None else sys.argv)
    refused, overrides, files = _init_ros(args)
    if refused is not None:
        return refused
    made: dict[str, object] = {}
    executor = None
    spun = False
    status = 0
    try:
        start_overrides(overrides, nodes=list(factories))
        with _stderr_held() as held:  # the nodes' start-up lines, unless the command line is refused
            try:
                for name, factory in factories.items():
                    made[name] = factory()
                check_overrides_claimed(list(made.values()), overrides)
                check_param_sections(files, made)
            except SuspRosError:
                held.drop = True
                raise
        _pin_all(made.values())
        loop = _Loop(list(made.values()))
        executor, events = loop.executor, loop.events
        outcomes = {}
        for name, node in made.items():
            outcomes[name] = _NODE_OUTCOMES[id(node)] = _Outcome()
            executor.add_node(node)
        spinning = dict(made)
        spun = True
        first_error: SuspRosError | None = None
        turns = 0
        while not _OUTCOME.stop and spinning:  # once per callback: keep it cheap
            loop.turn()
            if not events:
                for node in list(spinning.values()):
                    drain(node)
            if _CHANGED.done:
                _CHANGED.done = False
                first_error = next((o.error for o in outcomes.values() if o.error is not None), None)
                if first_error is not None:
                    break
                if "plant" in made and outcomes["plant"].done:
                    for name in SERVES_THE_PLANT:
                        if name in outcomes:
                            outcomes[name].done = True
                for name in [n for n in spinning if outcomes[n].done]:
                    executor.remove_node(spinning.pop(name))
                loop.keep(list(spinning.values()))
            turns += 1
            if turns % 256 == 0 and not rclpy.ok():  # (a lock and a call into rcl: not every time)
                break
        if spinning and first_error is None:  # stopped: keep what had already arrived (the recorder last)
            for node in reversed(spinning.values()):
                drain(node)
        if first_error is not None:
            raise first_error
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except SuspRosError as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    finally:
        for node in made.values():
            _NODE_OUTCOMES.pop(id(node), None)
        if not spun:  # refused before it ran: nothing of it stays (the recorder's new bag folder)
            for node in made.values():
                discard = getattr(node, "discard", None)
                if discard is not None:
                    discard()
        order = sorted(made, key=lambda name: CLOSE_ORDER.index(name) if name in CLOSE_ORDER else -1)
        status = _close_nodes([made[name] for name in order], executor, close=spun) or status
    return status
