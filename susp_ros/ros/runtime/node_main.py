"""The process that runs nodes: init, one spin loop for one node or many, clean shutdown on
SIGINT/SIGTERM, one-line errors and exit statuses. What a node itself shares with the others (its
parameters, outcome, configuration report, graph wait) is its base class,
:class:`~susp_ros.ros.runtime.node.SuspNode`; the spin clock is :mod:`~susp_ros.ros.runtime.spin`."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Mapping

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from susp_ros.errors import SuspRosError
from susp_ros.ros.runtime.cpus import pin_process
from susp_ros.ros.runtime.node import SHUTDOWN_ACK_WAIT_S, SuspNode, _Stop, request_stop, stop_ending
from susp_ros.ros.runtime.parameters import (
    check_overrides_claimed,
    check_param_sections,
    check_params_files,
    rcl_log_silenced,
    rcl_reason,
    ros_arguments,
    start_overrides,
)
from susp_ros.ros.runtime.rclpy_private import RCLError, events_executor
from susp_ros.ros.runtime.shm_ports import held_ports, hold_dead_ports_of_env
from susp_ros.ros.runtime.spin import _CLOCKS, SpinClock, SpinExecutor

__all__ = ["CLOSE_ORDER", "SERVES_THE_PLANT", "SHUTDOWN_ACK_WAIT_S", "SpinClock", "SpinExecutor", "_CLOCKS",
           "run_node", "run_nodes"]

#: The order in which a composed process closes its nodes: the sources first, the recorder last (it
#: keeps everything they sent); any other node before them.
CLOSE_ORDER = ("plant", "controller", "road", "recorder")

#: What a node of a composed process serves: once the plant of the process is done, so are these
#: (they answer its states and its clock; run alone they notice it left the graph 2 s later).
SERVES_THE_PLANT = ("controller", "road")


def run_node(factory: Callable[[], SuspNode], args: list[str] | None = None) -> int:
    """A node alone in its process (``ros2 run susp_ros <node>``): :func:`run_nodes` of one."""
    return run_nodes({"node": factory}, args, alone=True)


def run_nodes(factories: Mapping[str, Callable[[], SuspNode]], args: list[str] | None = None, *,
              alone: bool = False) -> int:
    """Make the nodes of ``factories`` (name -> factory, made in that order) in one process and one
    executor, and spin them until every node is done, one fails, or SIGINT/SIGTERM arrives.

    SIGINT and SIGTERM end the loop between callbacks; the messages already queued are still
    handed to the nodes (the recorder last), then each node's ``close()`` runs (the recorder closes
    its bag there) and it logs its summary line. Once the loop has ended both are ignored: a node
    signalled while it closes or exits keeps its status. A node that is done leaves the executor;
    once the plant is done so are the nodes that serve it (:data:`SERVES_THE_PLANT`); a node that
    fails ends the process (every node closed at once); the nodes are closed in
    :data:`CLOSE_ORDER`. A process refused before it spins closes none of them and discards what
    they made (``node.discard()``: the recorder's new bag folder).

    ``alone``: one node of its own (``-p name:=value`` must name one of its parameters). Else a
    composed process: ``-p name:=value`` goes to every node that has ``name`` and ``-p
    node:name:=value`` to that node only (rcl's rules); one that no node takes, a node prefix or a
    params-file section naming no node of the process, or a section key its node does not have, is
    one line and exit status 2. The process runs on the CPUs its nodes' ``cpu`` parameters name (all
    of them; none given: wherever the OS puts it).

    Exit status: 0 when finished or interrupted cleanly, 2 for a user error (a params file that is
    not one or that rcl cannot parse, checked before rcl reads it; a bad parameter or a ``-p`` no
    node took; a graph that never came up: one line on stderr naming it), 1 for anything else (with
    its traceback: a bug, not a user error).
    """
    args = list(args if args is not None else sys.argv)
    refused, overrides, files, model = _init_ros(args)
    if refused is not None:
        return refused
    made: dict[str, SuspNode] = {}
    executor = loop = None
    spun = False
    status = 0
    try:
        start_overrides(overrides, nodes=() if alone else list(factories), model=model)
        for name, factory in factories.items():
            made[name] = factory()
        if not alone:
            check_overrides_claimed(list(made.values()), overrides)
            check_param_sections(files, made)
        _pin(list(made.values()), alone)
        _say_held_ports(list(made.values()))
        loop = _Loop(list(made.values()))
        executor = loop.executor
        for i, node in enumerate(made.values()):
            node.start(loop_spins=loop.spin, check_sockets=i == 0)
            executor.add_node(node)
        spun = True
        error = loop.run(made)
        if error is not None:
            raise error
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except SuspRosError as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    finally:
        # From here on the nodes only finish. A SIGINT or SIGTERM now (launch sends SIGINT to every
        # node when the launch ends; a second Ctrl-C) changes nothing, and must not kill the process
        # while Python finalizes: it resets a Python handler to the default there, and the signal
        # would end a clean exit as "exit code -2". Ignored, it leaves the exit status as it is.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if not spun:  # refused before it ran: nothing of it stays (the recorder's new bag folder)
            for node in made.values():
                node.discard()
        order = sorted(made, key=lambda name: CLOSE_ORDER.index(name) if name in CLOSE_ORDER else -1)
        status = _close_nodes([made[name] for name in order], executor, close=spun,
                              failed=loop.failed if loop is not None else "") or status
    return status


class _Loop:
    """The spin loop of a node process (:meth:`run`) and its executor: a :class:`SpinExecutor` for
    nodes of which one ``spins`` (with the EventsExecutor), else an EventsExecutor
    (``SUSP_ROS_EXECUTOR=single``: a SingleThreadedExecutor) that runs everything, waiting up to
    0.1 s for its next event."""

    def __init__(self, nodes: list[SuspNode]) -> None:
        self.events = os.environ.get("SUSP_ROS_EXECUTOR", "events") == "events"
        self.spin = self.events and any(node.spins for node in nodes)
        if self.spin:
            for node in nodes:
                node.unlist_subscriptions()
            self.executor = events_executor(SpinExecutor)
            self.executor.polled = [node.polled for node in nodes]
        else:
            self.executor = events_executor() if self.events else SingleThreadedExecutor()
        self.failed = ""  # the node whose failure ended the process

    def run(self, made: Mapping[str, SuspNode]) -> SuspRosError | None:
        """Spin until every node is done, one fails (its error returned), or SIGINT/SIGTERM."""
        executor, events = self.executor, self.events
        spinning = dict(made)
        nodes = list(spinning.values())
        turns = 0
        while not _Stop.requested and spinning:  # once per callback: keep it cheap
            executor.spin_once(timeout_sec=0.1)
            if not events:
                for node in nodes:
                    if not node.outcome.done:
                        node.drain()
            for node in nodes:
                if node.outcome.done:
                    break
            else:
                turns += 1
                if turns % 256 == 0 and not rclpy.ok():  # (a lock and a call into rcl: not every time)
                    break
                continue
            failed = next((name for name, n in made.items() if n.outcome.error is not None), None)
            if failed is not None:
                self.failed = failed
                return made[failed].outcome.error
            if "plant" in made and made["plant"].outcome.done:
                for name in SERVES_THE_PLANT:
                    if name in made:
                        made[name].finish()
            # A node that is done stays on the executor, its callbacks doing nothing
            # (SuspNode.while_running), until the process closes: rclpy's EventsExecutor can crash
            # (SIGSEGV, a Python call without the GIL) when it runs an event already queued for a
            # node removed from it, as a foreign publisher still sending to the plant's command
            # subscription made it do in about one composed run in six. After _close_nodes removes
            # the nodes, the executor never spins again.
            for name in [n for n, node in spinning.items() if node.outcome.done]:
                spinning.pop(name)
            nodes = list(spinning.values())
            if self.spin:
                executor.polled = [node.polled for node in nodes]
        if _Stop.requested:  # keep what had already arrived (the recorder last: what the others sent)
            for node in reversed(nodes):
                node.drain()
        return None


def _ending(node: SuspNode, failed: str) -> str:
    """How ``node``'s run ended, for its summary line."""
    if node.outcome.error is not None:
        return "failed (exit status 2)"
    if node.outcome.done:
        return "finished"
    if failed:
        return f"stopped: the {failed} of this process failed"
    return stop_ending() if _Stop.requested else "stopped: ROS shut down"


def _pin(nodes: list[SuspNode], alone: bool) -> None:
    """Pin the process to every CPU its nodes' ``cpu`` parameters name (none: not pinned)."""
    cpus = sorted({node.cpu for node in nodes if node.cpu >= 0})
    if not cpus:
        return
    pin_process(cpus[0] if alone else set(cpus))
    where = ", ".join(map(str, cpus))
    nodes[0].get_logger().info(f"running on CPU {where}" if alone else f"process running on CPU {where}")


def _say_held_ports(nodes: list[SuspNode]) -> None:
    """One line when the process holds shared-memory ports of killed processes (:mod:`shm_ports`)."""
    ports = held_ports()
    if ports and nodes:
        nodes[0].get_logger().info(f"shared memory: holding {len(ports)} port(s) a killed process left "
                                   f"({', '.join(map(str, ports))}), so that this process takes fresh ones")


def _init_ros(args: list[str]):
    """rclpy initialized for ``args`` (its params files checked first): (None, -p overrides, params
    files, their model or None), or (exit status 2, ...) after one line on stderr for a command line
    that is refused."""
    files, overrides = ros_arguments(args)
    try:
        model = check_params_files(files)  # before rcl reads them: one line, not rcl's traceback or its silence
        hold_dead_ports_of_env()  # before rmw creates the participant (shm_ports says why)
        with rcl_log_silenced():
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except SuspRosError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2, overrides, files, None
    except RCLError as exc:  # a command line rcl refuses (the files passed the check above): a -p value
        print(f"error: ROS refused the command line ({rcl_reason(exc)})", file=sys.stderr)
        return 2, overrides, files, None
    _Stop.requested = False
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    return None, overrides, files, model


def _close_nodes(nodes: list[SuspNode], executor, *, close: bool = True, failed: str = "") -> int:
    """Close the nodes in order (``node.close()``, then its summary line; not with ``close=False``),
    then let go of them; 2 when a close failed with a user error (one line each), else 0."""
    status = 0
    for node in nodes if close else ():
        ending = _ending(node, failed)
        try:
            node.close()
        except SuspRosError as exc:  # (the recorder's bag that cannot be finished: a full disk)
            print(f"error: {exc}", file=sys.stderr)
            status = 2
            ending = "failed while closing (exit status 2)"
        node.get_logger().info(node.summary_line(ending))
    if executor is not None:  # the executor lets go of the nodes' entities before they are destroyed
        for node in executor.get_nodes():
            executor.remove_node(node)
        executor.shutdown()
    for node in nodes:
        for sub in node.polled:  # (subscriptions no executor runs: the node does not destroy them)
            sub.destroy()
        node.polled = []
        node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return status
