"""The main job on the ROS graph: one run as separate processes, recorded to a bag.

    python -m susp_ros.run --scenario S --controller C --bag bags/NAME|none
                           [--mode lockstep|realtime] [--duration SECONDS] [--config FILE]
                           [--cpus auto|off] [--composed] [--clock timer|spin] [--controller-node NAME]

Checks the request (params file, controller, scenario, mode, duration, bag target:
:func:`susp_ros.ros.spec.check_request`), then starts recorder, road, controller and plant (the same
executables ``ros2 run susp_ros <node>`` runs, with one run id) on one ROS domain with the
loopback-only DDS profile, waits for the plant to finish and the recorder to close the bag,
stops every process cleanly and exits non-zero if any node failed, naming the node that failed
first. ``--bag none`` runs without a recorder. ``--controller external`` starts no controller: the
user's own node, on the same domain, is the controller (docs/controller.md). ``--composed`` runs
the same nodes in one process and one executor (``ros2 run susp_ros graph``,
:mod:`susp_ros.ros.nodes.composed`) instead of one process each.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from susp_ros.apps.cli import ArgumentParser, check_periods, user_errors
from susp_ros.control import CONTROLLERS
from susp_ros.errors import InputError
from susp_ros.model.params import default_config_path, load_params
from susp_ros.model.rules import Rule, check_duration
from susp_ros.ros.runtime.cpus import CPU_MODES
from susp_ros.ros.runtime.env import DOMAIN_ID_MAX, DOMAIN_ID_MIN, ros_env
from susp_ros.ros.runtime.node_main import SHUTDOWN_ACK_WAIT_S
from susp_ros.ros.runtime.parameters import check_params_files
from susp_ros.ros.spec import (
    NODE_ORDER,
    ProcessSpec,
    add_foxglove,
    check_bag_target,
    check_request,
    graph_processes,
    graph_spec,
    node_command,
    process_command,
)
from susp_ros.wire.conventions import CLOCKS, DEFAULT_DOMAIN_ID, DEFAULT_FOXGLOVE_PORT, EXTERNAL, MODES, NO_BAG

NODES = NODE_ORDER
__all__ = ["NODES", "STOP_GRACE_S", "check_bag_target", "main", "node_command", "process_command", "run_graph",
           "stop_all"]


@dataclass
class GraphRun:
    """Processes of one run (by executable: a node's name, or ``graph``), the nodes each runs, and
    where their logs go."""

    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)
    nodes: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def what(self, process: str) -> str:
        """A process as the run's messages name it: ``node road``, ``process graph (road, plant)``."""
        nodes = self.nodes[process]
        return f"node {process}" if nodes == (process,) else f"process {process} ({', '.join(nodes)})"

    def process_of(self, node: str) -> str:
        """The process that runs ``node``."""
        return next(name for name, nodes in self.nodes.items() if node in nodes)


def _follow(proc: subprocess.Popen, log: Path, on_line) -> threading.Thread:
    def pump():
        with open(log, "w") as fh:
            for line in proc.stdout:
                fh.write(line)
                fh.flush()
                on_line(line)

    th = threading.Thread(target=pump, daemon=True)
    th.start()
    return th


def run_graph(
    scenario: str,
    controller: str,
    bag: Path | str | None,
    *,
    mode: str = "lockstep",
    duration_s: float | None = None,
    config: Path | None = None,
    domain_id: int | None = None,
    timeout_s: float | None = None,
    quiet: bool = False,
    cpus: str = "auto",
    composed: bool = False,
    clock: str = "timer",
    foxglove: int | None = None,
    python: tuple[str, ...] = (sys.executable, "-m"),
    controller_node: str = "",
) -> int:
    """Run one graph; returns 0 when every node ended cleanly and the bag is complete. ``bag``: the
    bag folder, or None / ``"none"`` for no recorder. ``cpus``: see :func:`susp_ros.ros.spec.graph_spec`
    (``auto`` pins the control loop and the recording to CPUs of their own). ``composed``: every
    node in one process (:func:`susp_ros.ros.spec.graph_processes`), else one process per node. ``clock``:
    the realtime plant's (``timer`` or ``spin``, see :func:`susp_ros.ros.spec.graph_spec`). ``python``: what
    runs a node's module (``python -m``; the benchmark's probe wraps it to time the nodes' parts).
    ``foxglove``: a port, to serve the run live to Foxglove (the ``foxglove`` bridge node in a process
    of its own, started first, on ``ws://127.0.0.1:<port>``; not on the control path; the nodes wait for
    its subscriptions as for the recorder's, :func:`susp_ros.ros.spec.add_foxglove`). ``controller_node``:
    with ``external``, the node whose commands the plant applies (``""``: the first to answer x_0).

    Everything is checked before any node starts (:func:`susp_ros.ros.spec.check_request`, and the
    params file as the nodes will read it: :func:`susp_ros.ros.runtime.parameters.check_params_files`).
    """
    domain_id = check_domain_id(domain_id)
    if timeout_s is not None and not (math.isfinite(timeout_s) and timeout_s > 0):
        raise InputError(f"--timeout {timeout_s:g}: must be a finite number of seconds > 0")
    config = Path(config or default_config_path())
    check_params_files([str(config)])  # as rcl will read it in every node
    params = load_params(config)
    config = config.resolve()
    if duration_s is not None:  # (0 is no length here: the params file's is asked by leaving it out)
        check_periods(check_duration(duration_s, "--duration"), params.sim.control_rate, "--duration")
    duration, bag = check_request(params, scenario, controller, mode, duration_s, bag, cpus=cpus, clock=clock,
                                 prefix="--")
    recorded = bag is not None
    name = bag.name if recorded else f"{scenario}_{controller}"
    env = ros_env(domain_id)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[2]) + os.pathsep + env.get("PYTHONPATH", "")
    if timeout_s is None:
        timeout_s = 120.0 + 30.0 * duration * (2.0 if mode == "lockstep" else 1.5)
    nodes = graph_spec(scenario, controller, mode, duration, bag.resolve() if recorded else None, cpus=cpus,
                       clock=clock, controller_node=controller_node, params=params)
    if foxglove is not None:
        Rule.integer(1, 65535).check("--foxglove", foxglove)
        bridge = add_foxglove(nodes, foxglove)  # (every node waiting for subscribers counts it)
    processes = graph_processes(nodes, composed=composed)
    if foxglove is not None:
        processes.insert(0, ProcessSpec((bridge,)))
    run = GraphRun()
    logdir = Path(tempfile.mkdtemp(prefix=f"susp_ros_{name}_"))  # node logs, kept for a failed run
    progress = {"t": 0.0}
    foreign: list[str] = []  # the foreign publishers the plant named (their commands not applied)

    def on_plant_line(line: str) -> None:
        if "plant: foreign publisher " in line:
            foreign.append(line.split("plant: foreign publisher ", 1)[1].split(" on ", 1)[0])
        if "progress t=" in line:
            try:
                progress["t"] = float(line.split("progress t=")[1].split()[0])
            except (IndexError, ValueError):
                pass

    if controller == EXTERNAL and not quiet:  # the user's node must find the graph: say where it is
        print(f"[run] controller external: start your controller on ROS_DOMAIN_ID={domain_id} with "
              f"FASTRTPS_DEFAULT_PROFILES_FILE={env['FASTRTPS_DEFAULT_PROFILES_FILE']} "
              f"FASTDDS_DEFAULT_PROFILES_FILE={env['FASTDDS_DEFAULT_PROFILES_FILE']} (the plant waits for "
              f"{controller_node or 'a publisher'} of /suspension/orifice/command and applies only its commands; "
              "docs/controller.md)", file=sys.stderr)
    if foxglove is not None and not quiet:
        print(f"[run] live view: Foxglove -> Open connection -> Foxglove WebSocket ws://127.0.0.1:{foxglove} "
              "(layout: config/foxglove_layout.json)", file=sys.stderr)
    started = time.monotonic()
    status = 0
    first: tuple[str, int] | None = None  # the node that failed first, and its exit code
    try:
        for process in processes:
            proc = subprocess.Popen(
                process_command(process, config, tuple(python)),
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                start_new_session=True,
            )
            pname = process.name
            run.procs[pname], run.nodes[pname], run.logs[pname] = proc, process.node_names, logdir / f"{pname}.log"
            _follow(proc, run.logs[pname], on_plant_line if "plant" in process.node_names else (lambda _line: None))
        plant = run.procs[run.process_of("plant")]
        last = run.procs[run.process_of("recorder" if recorded else "plant")]  # the run is over when it has ended
        last_shown = -1.0
        while True:
            if plant.poll() is not None and last.poll() is not None:
                break
            failed = [n for n, p in run.procs.items() if p.poll() not in (None, 0)]
            if failed:
                first = (failed[0], run.procs[failed[0]].returncode)
                status = 1
                break
            if time.monotonic() - started > timeout_s:
                print(f"[run] timeout after {timeout_s:.0f} s", file=sys.stderr)
                status = 1
                break
            if not quiet and sys.stderr.isatty() and progress["t"] != last_shown:
                last_shown = progress["t"]
                sys.stderr.write(f"\r[run] {name}: t = {last_shown:6.2f} / {duration:g} s")
                sys.stderr.flush()
            time.sleep(0.05)
        if not quiet and sys.stderr.isatty():
            sys.stderr.write("\n")
    finally:
        codes = stop_all(run)
    bad = [n for n, code in codes.items() if code not in (0, -signal.SIGINT)]
    if first is not None:  # the node that failed first, then the others, each with its log
        bad = [first[0], *(n for n in bad if n != first[0])]
    for node in bad:
        status = 1
        print(f"[run] {run.what(node)} exited with {_exit_text(codes[node])}; its log:", file=sys.stderr)
        print(run.logs[node].read_text()[-4000:], file=sys.stderr)
    if first is not None:
        others = [n for n in bad if n != first[0]]
        print(f"[run] {run.what(first[0])} failed first (exit {_exit_text(first[1])})"
              + (f"; then {', '.join(others)}" if others else ""), file=sys.stderr)
    if recorded and not (bag / "metadata.yaml").is_file():
        status = 1
        print(f"[run] {bag}: no metadata.yaml written", file=sys.stderr)
    if status == 0:
        shutil.rmtree(logdir, ignore_errors=True)
    else:
        print(f"[run] node logs kept in {logdir}", file=sys.stderr)
    if not quiet:
        print(
            f"[run] {name}: {scenario}/{controller} {mode}{', composed' if composed else ''}, {duration:g} s sim in "
            f"{time.monotonic() - started:.1f} s wall, status {'ok' if status == 0 else 'FAILED'}"
            + (f"; foreign publisher seen on /suspension/orifice/command: {', '.join(foreign)} (its commands "
               "were not applied; the bag's label names it)" if foreign else ""),
            file=sys.stderr,
        )
    return status


def _exit_text(code: int) -> str:
    """An exit code as a user reads it: ``2``, ``-9 (SIGKILL)``."""
    if code < 0:
        try:
            return f"{code} ({signal.Signals(-code).name})"
        except ValueError:
            return str(code)
    return str(code)


#: Wall time [s] a node has to end after SIGINT before it is killed: a node's shutdown waits up to
#: :data:`~susp_ros.ros.runtime.node_main.SHUTDOWN_ACK_WAIT_S` for its subscribers' acknowledgements (a dead
#: subscriber never sends them), plus the time to close and exit.
STOP_GRACE_S = SHUTDOWN_ACK_WAIT_S + 10.0


def stop_all(run: GraphRun, grace_s: float = STOP_GRACE_S) -> dict[str, int]:
    """SIGINT every process still running (the recorder's last), then SIGKILL stragglers; exit codes
    by process."""
    # The sources first, then the recorder, so that it still takes what they sent last.
    recording = [n for n, nodes in run.nodes.items() if "recorder" in nodes]
    for group in ([n for n in run.procs if n not in recording], recording):
        procs = [run.procs[n] for n in group if run.procs[n].poll() is None]
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for proc in procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return {n: p.returncode for n, p in run.procs.items()}


def check_domain_id(domain_id: int | None) -> int:
    """The run's ROS_DOMAIN_ID: ``domain_id``, else $ROS_DOMAIN_ID, else the default; one line
    (InputError) when it is not an integer in DOMAIN_ID_MIN..DOMAIN_ID_MAX."""
    what = "--domain-id"
    if domain_id is None:
        text = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if not text:
            return DEFAULT_DOMAIN_ID
        what = "$ROS_DOMAIN_ID"
        try:
            domain_id = int(text)
        except ValueError:
            raise InputError(f"{what} {text!r}: must be an integer in {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}") from None
    if not DOMAIN_ID_MIN <= domain_id <= DOMAIN_ID_MAX:
        raise InputError(f"{what} {domain_id}: must be an integer in {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}")
    return domain_id


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m susp_ros.run", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--controller", default="fl_lqr", choices=[*sorted(CONTROLLERS), EXTERNAL],
                    help=f"control law of the package's controller node; {EXTERNAL}: none, your own node "
                         "publishes /suspension/orifice/command (docs/controller.md)")
    ap.add_argument("--controller-node", default="", metavar="NAME",
                    help=f"with --controller {EXTERNAL}: the node whose commands the plant applies (e.g. "
                         "/my_controller); default: the first node to answer x_0. Any other publisher of the "
                         "command topic is foreign (docs/controller.md)")
    ap.add_argument("--bag", required=True, help=f"bag directory to create, e.g. bags/same_time_fl_lqr; "
                    f"{NO_BAG!r}: no recorder")
    ap.add_argument("--mode", default="lockstep", choices=MODES)
    ap.add_argument("--duration", type=float)
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    ap.add_argument("--domain-id", type=int, help=f"ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or {DEFAULT_DOMAIN_ID})")
    ap.add_argument("--timeout", type=float, help="wall-clock limit [s] for the whole run")
    ap.add_argument("--cpus", default="auto", choices=CPU_MODES,
                    help="auto: plant and controller on one CPU, recorder and road on another (2 or more "
                         "CPUs); off: the OS places the nodes")
    ap.add_argument("--clock", default="timer", choices=CLOCKS,
                    help="realtime: how the plant waits for its next period; timer: an executor timer, the plant's "
                         "CPU kept awake (keep_awake); spin: its process never sleeps (one CPU at 100 %%)")
    ap.add_argument("--composed", action="store_true",
                    help="the nodes in one process and one executor (ros2 run susp_ros graph) instead of "
                         "one process each")
    ap.add_argument("--foxglove", type=int, nargs="?", const=DEFAULT_FOXGLOVE_PORT, metavar="PORT",
                    help=f"serve the run live to Foxglove on ws://127.0.0.1:PORT (default {DEFAULT_FOXGLOVE_PORT}; "
                         "the foxglove bridge node, loopback only)")
    args = ap.parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C or `kill -INT` stops the run (its nodes, then the bag) also when it was started as a
        # background job of a non-interactive shell, which starts it with SIGINT ignored (Python then
        # installs no handler of its own): the nodes install theirs, the run too
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with user_errors():
        return run_graph(
            args.scenario,
            args.controller,
            args.bag,
            mode=args.mode,
            duration_s=args.duration,
            config=Path(args.config) if args.config else None,
            domain_id=args.domain_id,
            timeout_s=args.timeout,
            cpus=args.cpus,
            composed=args.composed,
            clock=args.clock,
            foxglove=args.foxglove,
            controller_node=args.controller_node,
        )


if __name__ == "__main__":
    raise SystemExit(main())
