"""Player node: a recorded bag back onto its original topics (with its /clock), at a rate factor.

Messages are sent as stored (serialized CDR, not re-encoded), paced by their recorded
receive times divided by ``rate``; ``rate: 0`` sends as fast as the subscribers take them
(the player waits for acknowledgements often enough that no publisher's history, of
DEPTH samples, is ever overwritten before every subscriber has it).

What is played: ``topics`` (comma-separated names; empty = every topic of the bag; a
subscriber on sim time needs ``/clock`` among them), from ``start_offset`` seconds after the
bag's first message (as rosbag2's ``--start-offset``; the samples of a latched topic from
before that point are sent first, so a late start still carries every node's configuration
report), once or, with ``loop``, again and again until SIGINT/SIGTERM. Pause and resume with
the std_srvs/srv/Trigger services ``~/pause``, ``~/resume`` and ``~/toggle_paused``
(``start_paused`` starts paused); time spent paused does not count, so the pacing goes on
where it stopped.

Before the first message the player waits, logging what it waits for, until every topic
it will publish has matched all the subscriptions the graph knows of (at least
``min_subscribers`` each, and never before ``discovery_wait`` has passed, so that a
subscriber that was there first is discovered and gets every message); it gives up after
``startup_timeout``. The bag is checked (metadata.yaml and MCAP) before anything is published.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

from mcap.reader import make_reader
from rclpy.duration import Duration
from std_srvs.srv import Trigger

from susp_ros.bag.reader import read_bag
from susp_ros.errors import InputError
from susp_ros.model.rules import Rule
from susp_ros.ros.runtime.node import (
    CPU_AFFINITY,
    SuspNode,
    min_subscribers,
    startup_timeout,
    stop_requested,
    wait_acked,
)
from susp_ros.ros.runtime.node_main import run_node
from susp_ros.ros.runtime.parameters import NodeParam
from susp_ros.ros.runtime.topics import publisher
from susp_ros.wire.topics import BY_NAME

NODE_PARAMS = (
    NodeParam("bag", "", "bag directory to play"),
    NodeParam("rate", 1.0, "playback rate factor (0 = as fast as the subscribers take the messages)",
              rule=Rule.between(0.0, 1000.0)),
    NodeParam("topics", "", "comma-separated topics to play (each one in the bag); empty = all of them"),
    NodeParam("start_offset", 0.0, "recorded time [s] after the bag's first message where playback starts "
              "(as ros2 bag play --start-offset; latched topics send their earlier samples first)",
              rule=Rule.between(0.0, 1e6)),
    NodeParam("loop", False, "play the bag again from start_offset each time it ends, until SIGINT/SIGTERM"),
    NodeParam("start_paused", False, "start paused (the ~/resume or ~/toggle_paused service starts playback)"),
    min_subscribers(0, "subscriptions every played topic needs before playback starts"),
    NodeParam("discovery_wait", 1.5, "wall time [s] given to discovery before playback starts, so that "
              "subscribers already running are found", rule=Rule.between(0.0, 60.0)),
    startup_timeout("the subscribers"),
    CPU_AFFINITY,
)
ACK_EVERY = 1000  # messages between acknowledgement waits at rate 0 (well below interface.topics.DEPTH per topic)
TICK_S = 0.001  # the playback timer's period
BUDGET_S = 0.02  # longest a playback tick keeps the executor (services, signals) waiting


def selected_topics(text: str, in_bag: dict[str, str]) -> dict[str, str]:
    """The topics (name -> type) that ``topics`` selects from a bag holding ``in_bag``;
    InputError naming the parameter and the first topic the bag does not hold."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        return dict(in_bag)
    for name in names:
        if name not in in_bag:
            raise InputError(f"topics: {name} is not in the bag (it holds {', '.join(sorted(in_bag))})")
    return {name: in_bag[name] for name in names}


def bag_span_ns(files: list[Path]) -> tuple[int, int]:
    """The first and last log time [ns] of the messages in ``files`` (their MCAP statistics)."""
    starts, ends = [], []
    for path in files:
        with open(path, "rb") as fh:
            stats = make_reader(fh).get_summary().statistics
        if stats is not None and stats.message_count:
            starts.append(stats.message_start_time)
            ends.append(stats.message_end_time)
    return (min(starts), max(ends)) if starts else (0, 0)


class PlayerNode(SuspNode):
    NODE_PARAMS = NODE_PARAMS

    def __init__(self) -> None:
        super().__init__("player")
        values = self.values
        if not values["bag"]:
            raise InputError("bag: parameter required (e.g. -p bag:=bags/run1)")
        self.rate = values["rate"]
        self.loop = values["loop"]
        self.min_subscribers = values["min_subscribers"]
        self.discovery_wait_s = values["discovery_wait"]
        self.bag = read_bag(Path(values["bag"]))  # BagError names the file and the problem
        topics = selected_topics(values["topics"], self.bag.topics)
        first_ns, last_ns = bag_span_ns(self.bag.files)
        self.start_ns = first_ns + round(values["start_offset"] * 1e9)
        if values["start_offset"] > 0 and self.start_ns > last_ns:
            raise InputError(f"start_offset: {values['start_offset']:g} s is past the bag's end "
                             f"({(last_ns - first_ns) / 1e9:g} s after its first message)")
        # keep-last DEPTH, reliable; the configuration topic latched, like its original publishers
        self.pubs = {name: publisher(self, name, t) for name, t in topics.items()}
        self.latched = {n for n in self.pubs if n in BY_NAME and BY_NAME[n].latched}
        self.sent = 0
        self.passes = 0
        self.paused = values["start_paused"]
        self.paused_at = time.monotonic() if self.paused else None
        self.messages: Iterator | None = None
        self.pending = None  # the next (topic, log_time, data), read but not yet due
        self.t0_wall = 0.0
        self.since_ack = 0
        self.created = time.monotonic()
        self.wait = self.graph_wait(self._missing)
        self.create_service(Trigger, "~/pause", lambda req, res: self._set_paused(True, res))
        self.create_service(Trigger, "~/resume", lambda req, res: self._set_paused(False, res))
        self.create_service(Trigger, "~/toggle_paused", lambda req, res: self._set_paused(not self.paused, res))
        self.timer = self.create_timer(0.01, self._start)
        offset = values["start_offset"]
        what = "all topics" if len(topics) == len(self.bag.topics) else ", ".join(topics)
        self.log_at_start(
            f"playing {self.bag.path} ({self.bag.message_count} messages; {what}) at rate {self.rate:g}"
            f"{f' from {offset:g} s' if offset else ''}"
            f"{' in a loop' if self.loop else ''}{' (paused)' if self.paused else ''}; waiting for subscribers"
        )

    def _set_paused(self, paused: bool, response):
        now = time.monotonic()
        if paused and not self.paused:
            self.paused_at = now
        elif not paused and self.paused:
            self.t0_wall += now - self.paused_at  # the pacing goes on where it stopped
            self.paused_at = None
        self.paused = paused
        response.success = True
        response.message = "paused" if paused else "playing"
        self.get_logger().info(f"{response.message} after {self.sent} messages")
        return response

    def _missing(self) -> list[str]:
        missing = []
        waited = time.monotonic() - self.created
        if waited < self.discovery_wait_s:
            missing.append(f"discovery ({waited:.1f} of {self.discovery_wait_s:g} s)")
        for name, pub in self.pubs.items():
            need = max(self.min_subscribers, self.count_subscribers(name))
            have = pub.get_subscription_count()
            if have < need:
                missing.append(f"{name}: {have} of {need} subscribers")
        return missing

    def _start(self) -> None:
        if not self.wait.check():
            return
        self.timer.cancel()
        self._begin_pass()
        self.timer = self.create_timer(TICK_S, self._tick)

    def _read(self) -> Iterator[tuple[str, int, bytes]]:
        """The selected messages in log-time order, from the start offset on; first the latched
        topics' samples from before it (sent at once)."""
        earlier: list[tuple[str, bytes]] = []
        for path in self.bag.files:
            with open(path, "rb") as fh:
                for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                    if channel.topic not in self.pubs:
                        continue
                    if message.log_time < self.start_ns:
                        if channel.topic in self.latched:
                            earlier.append((channel.topic, bytes(message.data)))
                        continue
                    for topic, data in earlier:
                        yield topic, self.start_ns, data
                    earlier.clear()
                    yield channel.topic, message.log_time, bytes(message.data)

    def _begin_pass(self) -> None:
        self.passes += 1
        self.messages = self._read()
        self.pending = None
        self.t0_wall = time.monotonic()
        if self.paused:
            self.paused_at = self.t0_wall

    def _tick(self) -> None:
        """Send what is due (at rate 0, up to ACK_EVERY messages), for at most BUDGET_S."""
        if self.paused:
            return
        tick_end = time.monotonic() + BUDGET_S
        while not stop_requested():
            if self.pending is None:
                self.pending = next(self.messages, None)
                if self.pending is None:
                    self._end_pass()
                    return
            topic, log_time, data = self.pending
            if self.rate > 0:
                delay = self.t0_wall + (log_time - self.start_ns) / 1e9 / self.rate - time.monotonic()
                if delay > 0:
                    if time.monotonic() + delay > tick_end:
                        return  # due later: the executor serves its services meanwhile
                    time.sleep(delay)
            self.pending = None
            self.pubs[topic].publish(data)
            self.sent += 1
            self.since_ack += 1
            if self.since_ack >= ACK_EVERY:
                self.since_ack = 0
                for p in self.pubs.values():
                    p.wait_for_all_acked(Duration(seconds=10.0))
                return
            if time.monotonic() > tick_end:
                return

    def _end_pass(self) -> None:
        if self.loop and not stop_requested():
            self.get_logger().info(f"end of the bag after {self.sent} messages; playing it again")
            self._begin_pass()
            return
        self.timer.cancel()
        self.get_logger().info(f"played {self.sent} messages")
        self.finish()

    def summary(self) -> str:
        passes = f" in {self.passes} passes" if self.passes > 1 else ""
        return f"player: sent {self.sent} of the {self.bag.message_count} messages of {self.bag.path}{passes}"

    def close(self) -> None:
        wait_acked(self.pubs.values(), 10.0)


def main(args: list[str] | None = None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
