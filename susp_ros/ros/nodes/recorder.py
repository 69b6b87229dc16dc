"""Recorder node: every topic of the graph into a rosbag2-layout MCAP bag, serialized as received.

The bag directory is checked (creatable, empty, writable) at start, not after the run.
The recorder subscribes to ``/suspension/joint_states`` only once it has matched every
publisher of ``/suspension/orifice/command`` it sees: the plant starts t_0 only once that
subscription has matched, so the bag holds the first command of any controller, the
package's or one of the user's.
The bag is closed cleanly on SIGINT/SIGTERM, and by itself once the plant reports
``run complete`` and every message the plant counted has arrived.

The bag's metadata ``custom_data`` says what ran, from the nodes' own reports on the
latched ``/suspension/config`` topic (scenario from the road, controller from the
controller, mode and requested duration from the plant), and what the bag holds, from the
states it recorded: periods, first and last stamp, recorded_s and a status (``complete``
once every message the plant counted in its "run complete" report is in, ``interrupted at
t=<s>`` when the recorder is stopped before that, ``incomplete: ...`` when the counted
messages never came); :func:`susp_ros.bag.labels.bag_label` writes it. A label handed to
the recorder (``custom_data``) can add keys, never contradict those.

The recorder records one run (its ``run_id``, else the first plant's it hears): the label says
which (``run_id``), and a plant, controller or road of another run on the domain stops it at
once, the bag closed with its status ``mixed runs: ...`` and ``mixed_runs`` saying what was
heard, and exit status 2 (its data
topics carry no run id, so that run's messages could not be told from this run's).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from rclpy.serialization import deserialize_message

from susp_ros.bag.labels import (
    COMPLETE,
    FACTS,
    RECORDED,
    StateStamps,
    bag_label,
    interrupted_status,
    reports_from_statuses,
    with_external_controller,
)
from susp_ros.bag.writer import BagWriter, qos_profile, qos_profiles_yaml
from susp_ros.errors import InputError, SuspRosError
from susp_ros.files import check_new_dir
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime.node import CPU_AFFINITY, RUN_ID, GraphWait, RunGuard, SuspNode
from susp_ros.ros.runtime.node_main import run_node
from susp_ros.ros.runtime.parameters import NodeParam
from susp_ros.ros.runtime.plant_watch import PlantWatch
from susp_ros.ros.runtime.rclpy_private import unlisted
from susp_ros.ros.runtime.spin import take_waiting
from susp_ros.ros.runtime.topics import message_class, subscription
from susp_ros.wire import topics as tp
from susp_ros.wire.conventions import FOREIGN_KEY, FOREIGN_PUBLISHER, RUN_ID_KEY

RUN_COMPLETE = "run complete"

#: The node name the graph API gives a publisher whose node it has not discovered yet (rmw_dds_common).
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"


class BagWriteError(SuspRosError):
    """The bag could not be written (a full disk): recording stopped; the message says what is on disk."""


class IncompleteRecording(SuspRosError):
    """The plant reported messages the recorder never received (the bag says so too)."""


class MixedRuns(SuspRosError):
    """Another run's node is on the recorder's domain (the bag says so too: ``mixed_runs``)."""


#: Zero bytes that bring a message of n % 4 bytes to a multiple of 4. DDS pads a message it sends
#: to another process so (CDR's alignment), and hands one sent within the process on as it was
#: written: padded here, a bag holds the same bytes whether its nodes ran in separate processes or
#: in one (``ros2 run susp_ros graph``).
_PAD = {1: b"\0\0\0", 2: b"\0\0", 3: b"\0"}

#: The label key of a bag closed because another run shared the domain.
MIXED_RUNS_KEY = "mixed_runs"


def _custom_pairs(text: str) -> dict[str, str]:
    pairs = {}
    for item in filter(None, (kv.strip() for kv in text.split(";"))):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"custom_data: {item!r} is not key=value (pairs separated by ';')")
        pairs[key.strip()] = value.strip()
    return pairs


NODE_PARAMS = (
    NodeParam("bag", "", "bag directory to create (must not exist, or be empty)"),
    NodeParam("chunk_size", 256 * 1024, "MCAP chunk size [bytes]: at most this much is lost on SIGKILL",
              rule=Rule.integer(1024, 1 << 30)),
    NodeParam("compression", "none", "MCAP chunk compression", rule=Rule.one_of(("none", "zstd"))),
    NodeParam("stop_on_run_complete", True, "close the bag and exit when the plant reports its run complete"),
    NodeParam("grace", 0.2, "wall time [s] to keep recording after the plant's counts are reached",
              rule=Rule.between(0.0, 60.0)),
    NodeParam("complete_timeout", 60.0, "wall time [s] to wait, once the plant reported its run complete, for "
              "the messages it counted; then the bag is closed marked incomplete and the recorder exits with an "
              "error", rule=Rule.between(0.0, 3600.0)),
    NodeParam("custom_data", "", "extra key=value pairs separated by ';' for metadata.yaml custom_data "
              f"(the keys {', '.join(FACTS)} always come from the nodes' reports, {', '.join(RECORDED)} from "
              f"what was recorded, {FOREIGN_KEY} from the plant)"),
    CPU_AFFINITY,
    RUN_ID,
)


#: Wall time [s] between the takes of a ``batched`` recorder (one in the plant's process, the
#: composed graph): its subscriptions are not run by the executor one message at a time (a
#: dispatch per message cost more than the writing, on the control loop's own thread); a timer
#: takes what arrived, 10 ms worth (more often, the timer's turns and its takes of topics with
#: nothing new slow the composed lock-step graph: docs/benchmarks.md). A message's log time is
#: when it was taken.
#: A recorder alone takes each message as it arrives: what a plant sent just before it was
#: killed is then in the bag (a sample not yet taken when its writer goes can be lost).
POLL_S = 0.01


class RecorderNode(SuspNode):
    """``batched``: take the topics' messages every :data:`POLL_S` (see there) instead of one
    executor callback each."""

    NODE_PARAMS = NODE_PARAMS

    def __init__(self, batched: bool = False) -> None:
        super().__init__("recorder")
        self.batched = batched
        values = self.values
        if not values["bag"]:
            raise InputError("bag: parameter required (e.g. -p bag:=bags/run1)")
        self.label = _custom_pairs(values["custom_data"])
        bag = Path(values["bag"])
        check_new_dir(bag, "bag")  # exists empty or can be created, writable
        # the outermost folder the bag creates (None: the bag folder exists), for discard()
        self.created = next((d for d in reversed((bag, *bag.parents)) if not d.exists()), None)
        self.stop_on_complete = values["stop_on_run_complete"]
        self.grace_s = values["grace"]
        self.writer = BagWriter(bag, chunk_size=values["chunk_size"], compression=values["compression"])
        self.counts: dict[str, int] = {}
        self.expected: dict[str, int] | None = None
        self.complete_at: float | None = None
        self.last_wait_log = time.monotonic()
        self.reported_at: float | None = None
        self.incomplete = ""
        self.status = ""  # set once the run is complete or known incomplete; else the bag was interrupted
        self.stamps = StateStamps()  # what the per-period state of the bag holds
        self.complete_timeout_s = values["complete_timeout"]
        self.reports: dict[str, dict[str, str]] = {}  # node -> its latest configuration (of this run)
        self.mixed = ""  # what was heard of another run (the bag is closed then)
        self.write_error = ""  # why the bag could not be written (recording stopped then)
        # The nodes that published orifice commands (an external controller reports no configuration:
        # the graph names it), listed at the first command and then about once a second.
        self.commanders: set[str] = set()
        self.foreign: list[str] = []  # the command publishers the plant named foreign (not the run's controller)
        self.commanders_at = 0.0
        # (batched: the topics' subscriptions are on self.polled, taken from in batches: see POLL_S)
        # (the recorder reports no configuration of its own: its run id is in the bag's label)
        self.guard = RunGuard(self, on_other=self._other_run)
        for topic in tp.ALL_TOPICS:
            qos_yaml = qos_profiles_yaml(
                [qos_profile(reliability="reliable", durability=tp.durability_name(topic))]
            )
            self.writer.add_topic(topic.name, topic.type, qos_yaml)
            self.counts[topic.name] = 0
            if topic is not tp.JOINT_STATES:
                sub = self._polled(topic)
                if topic is tp.ORIFICE_COMMAND:
                    self.command_sub = sub
        if batched:
            self.create_timer(POLL_S, self.poll)
        # The plant's t_0 waits for this node's joint_states subscription, and this subscription
        # waits until the recorder has matched every command publisher it sees (at least one):
        # so a controller that publishes once the plant has matched it (an external one) is
        # heard by the recorder from its first command on. Without it a publisher the recorder
        # discovers after the plant would lose the run's first commands from the bag.
        self.state_wait = GraphWait(self, self._commanders_unmatched, 0.0)
        self.state_timer = self.create_timer(0.005, self._subscribe_state)
        self.diag_class = message_class(tp.DIAGNOSTICS.type)
        self.create_timer(0.05, self._check_done)
        self.plant_watch = PlantWatch(self, tp.JOINT_STATES.name, self._plant_gone)
        self.log_at_start(f"recording {len(tp.ALL_TOPICS)} topics to {self.writer.mcap_path}")

    def _commanders_unmatched(self) -> list[str]:
        """Before the state subscription: the command publishers this node has not matched yet."""
        matched = self.command_sub.get_publisher_count()
        seen = max(1, self.count_publishers(tp.ORIFICE_COMMAND.name))
        return [] if matched >= seen else [f"{tp.ORIFICE_COMMAND.name}: {matched} of {seen} publishers matched"]

    def _subscribe_state(self) -> None:
        if not self.state_wait.check():
            return
        self.state_timer.cancel()
        self._polled(tp.JOINT_STATES)

    def _polled(self, topic):
        """The recorder's subscription of ``topic``; batched: one no executor runs, :meth:`poll`
        takes its messages."""
        sub = subscription(self, topic, self._writer_for(topic.name), raw=True)
        if self.batched:
            self.polled.append(unlisted(self, sub))
        return sub

    def poll(self) -> None:
        """Record every message waiting on the batched recorder's topics (its timer, every
        POLL_S; :meth:`~susp_ros.ros.runtime.node.SuspNode.drain` takes them too)."""
        take_waiting(self.polled)

    def _writer_for(self, name: str):
        write = self.writer.write
        counts = self.counts
        is_diag = name == tp.DIAGNOSTICS.name
        is_config = name == tp.CONFIG.name
        tally = self.stamps.add_cdr if name == tp.JOINT_STATES.name else None
        is_command = name == tp.ORIFICE_COMMAND.name
        # the plant offers x_0 (joint_states, /clock of t=0) until it is answered: one copy is recorded
        reoffered = name in (tp.JOINT_STATES.name, tp.CLOCK.name)
        first: list[bytes] = []

        def callback(data: bytes) -> None:
            if self.write_error:
                return
            if len(data) % 4:  # see _PAD
                data += _PAD[len(data) % 4]
            if reoffered and counts[name] <= 1:
                if counts[name] == 1 and data == first[0]:
                    return
                first[:] = [data]
            now = time.time_ns()
            try:
                write(name, data, now, now)
            except OSError as exc:  # a full disk (ENOSPC), an I/O error: stop recording, say so once
                self._cannot_write(exc)
                return
            counts[name] += 1
            if tally is not None:
                tally(data)
            elif is_diag:
                self._on_diagnostics(data)
            elif is_config:
                self._on_config(data)
            elif is_command and not self.commanders:
                self._list_commanders()

        return callback

    def _list_commanders(self) -> None:
        self.commanders_at = time.monotonic()
        for info in self.get_publishers_info_by_topic(tp.ORIFICE_COMMAND.name):
            if info.node_name == UNKNOWN_NODE_NAME:  # discovered before its node's name: listed again later
                continue
            namespace = info.node_namespace.rstrip("/")
            self.commanders.add(f"{namespace}/{info.node_name}")

    def _cannot_write(self, exc: OSError) -> None:
        """The bag cannot be written any more: recording stops, the run ends (exit status 2) with one
        line saying what is on disk and how to repair it."""
        bag = self.writer.bag_dir
        last = "no state" if self.stamps.last_ns is None else f"the state up to t={self.stamps.last_ns / 1e9:.3f} s"
        self.write_error = exc.strerror or str(exc)
        self.status = f"{interrupted_status(self.stamps.last_ns)} ({self.write_error})"
        self.fail(BagWriteError(
            f"recorder: cannot write {self.writer.mcap_path} ({self.write_error}): recording stopped; its complete "
            f"chunks ({last} at most) are on disk, python -m susp_ros.report --recover {bag} repairs the bag once "
            "there is room"))

    def _on_config(self, data: bytes) -> None:
        statuses = deserialize_message(data, self.diag_class).status
        reports_from_statuses([s for s in statuses if self.guard.same_run(s)], self.reports)

    def _other_run(self, text: str) -> None:
        """Another run's node on the domain: the bag is closed now, labelled so (exit status 2)."""
        if not self.mixed:
            self.mixed = text
            self.status = f"mixed runs: {text}"  # not complete: report refuses the bag
            self.fail(MixedRuns(f"recorder: {text}; the bag is closed, labelled {MIXED_RUNS_KEY}"))

    def _on_diagnostics(self, data: bytes) -> None:
        msg = deserialize_message(data, self.diag_class)
        for status in msg.status:
            if status.name == "susp_ros: plant":
                self._note_foreign(status)
            if status.name == "susp_ros: plant" and status.message == RUN_COMPLETE:
                self.expected = {
                    kv.key.split(" ", 1)[1]: int(kv.value)
                    for kv in status.values
                    if kv.key.startswith(("published ", "received "))
                }

    def _note_foreign(self, status) -> None:
        """The foreign publishers a plant status names (as it names each, and all at the end)."""
        for kv in status.values:
            if kv.key in (FOREIGN_PUBLISHER, FOREIGN_KEY):
                self.foreign += [n for n in kv.value.split(", ") if n and n not in self.foreign]

    def _check_done(self) -> None:
        if self.counts[tp.ORIFICE_COMMAND.name] and time.monotonic() - self.commanders_at >= 1.0:
            self._list_commanders()
        if self.expected is None:
            return
        have = self.counts
        short = {name: (have.get(name, 0), n) for name, n in self.expected.items() if have.get(name, 0) < n}
        if short:
            now = time.monotonic()
            self.reported_at = self.reported_at or now
            if now - self.reported_at > self.complete_timeout_s:  # they will not come: say so, in the bag too
                self.incomplete = "; ".join(f"{name} {have} of {n}" for name, (have, n) in short.items())
                self.status = f"incomplete: {self.incomplete}"
                self.expected = None
                if not self.stop_on_complete:  # recording on until stopped: the label says it
                    return
                self.fail(IncompleteRecording(f"recorder: closed the bag without every message the plant sent "
                                              f"({self.incomplete}) after waiting {self.complete_timeout_s:g} s"))
                self.expected = None
                return
            if now - self.last_wait_log >= 2.0:  # never a silent wait: say what is still missing
                self.last_wait_log = now
                self.get_logger().info("run complete reported; waiting for " + ", ".join(
                    f"{name} ({have} of {n})" for name, (have, n) in short.items()))
            return
        self.status = COMPLETE  # every message the plant counted is in the bag
        if not self.stop_on_complete:
            self.expected = None
            return
        if self.complete_at is None:
            self.complete_at = time.monotonic()
        if time.monotonic() - self.complete_at >= self.grace_s:
            self.get_logger().info(f"run complete: {self.writer.message_count} messages recorded")
            self.expected = None
            self.finish()

    def _plant_gone(self, gone_s: float) -> None:
        """The plant left the graph. After its "run complete" the bag closes as it does anyway;
        without one (the plant died) the bag is closed now, labelled with what it holds."""
        self.drain()  # what had arrived before the plant left, its "run complete" among it
        if self.expected is not None or self.status:
            return
        last = "no state" if self.stamps.last_ns is None else f"its last state t={self.stamps.last_ns / 1e9:.3f} s"
        message = (f"recorder: the plant left the graph before its run was complete (no publisher of "
                   f"{tp.JOINT_STATES.name} for {gone_s:.1f} s, {last} recorded)")
        if not self.stop_on_complete:  # recording on until stopped: say so, once
            self.get_logger().warning(message)
            return
        self.fail(IncompleteRecording(message + "; bag closed"))

    def custom_data(self) -> dict[str, str]:
        """The label, then the facts the nodes reported and what the bag holds (both win over the label)."""
        status = self.status or interrupted_status(self.stamps.last_ns)
        reports, external = with_external_controller(self.reports, self.commanders - set(self.foreign))
        given = dict(self.label or {})
        notes = [f"custom_data {FOREIGN_KEY}={given.pop(FOREIGN_KEY)!r}: written from what the plant saw; replaced"
                 ] if FOREIGN_KEY in given else []
        data, more = bag_label(reports, given, self.stamps, status)
        notes += more
        for note in notes:
            self.get_logger().warning(note)
        data.update(external)
        if self.foreign:
            data[FOREIGN_KEY] = ", ".join(self.foreign)
        return data

    def discard(self) -> None:
        """The run never started (a composed process refused its command line after this node was
        made): the bag file goes, and the folders it created, so that nothing is written."""
        self.writer.abandon()
        self.writer.mcap_path.unlink(missing_ok=True)
        if self.created is not None:
            shutil.rmtree(self.created, ignore_errors=True)

    def summary(self) -> str:
        held = "no state" if self.stamps.last_ns is None else f"the state up to t={self.stamps.last_ns / 1e9:.3f} s"
        status = self.status or interrupted_status(self.stamps.last_ns)
        return (f"recorder: {self.writer.message_count} messages ({held}) in {self.writer.bag_dir}, "
                f"bag status {status}")

    def close(self) -> None:
        if self.write_error:  # nothing more fits: the file keeps its complete chunks (see _cannot_write)
            self.writer.abandon()
            return
        self.writer.custom_data = self.custom_data()
        if self.guard.run_id:
            self.writer.custom_data[RUN_ID_KEY] = self.guard.run_id
        if self.mixed:
            self.writer.custom_data[MIXED_RUNS_KEY] = self.mixed
        if self.incomplete:
            self.writer.custom_data["incomplete"] = self.incomplete
        if not self.status:
            self.get_logger().warning(f"bag closed before the run was complete: {self.writer.custom_data['status']}")
        try:
            self.writer.close()
        except OSError as exc:  # the summary or metadata.yaml did not fit
            raise BagWriteError(f"recorder: cannot finish {self.writer.mcap_path} ({exc.strerror or exc}); its "
                                f"complete chunks are on disk, python -m susp_ros.report --recover "
                                f"{self.writer.bag_dir} repairs the bag once there is room") from None


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
