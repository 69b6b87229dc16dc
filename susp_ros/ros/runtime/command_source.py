"""Who may command the plant: the run's own controller, told apart from every other publisher on
the command topic by the publisher's identity in the graph, message by message (docs/controller.md).

The run's controller is a node, named by its fully qualified name (``/controller``, the package's;
the node the user names to ``run --controller-node``), or, with no name, the node that first
answers x_0 (a command stamped t=0). Each message comes with the gid of the publisher that sent it
(:mod:`susp_ros.ros.runtime.gid_take`); the graph lists every publisher of the topic with its node
and its gid (``get_publishers_info_by_topic``). A gid of the controller's node is accepted, any
other is foreign: its messages are not applied, they are counted per node, and the node is named
once when it is first heard. A gid the graph does not list yet (a publisher matched a moment
before the graph heard of its node) is neither: the caller holds the message and asks again once
the graph is updated. A controller restarted under its name has a new gid and is accepted again.

The check per message is one dict lookup of 16 bytes. No rclpy here.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable

#: What the graph lists as the node of an endpoint discovered before its node's name was (rmw).
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
GID_BYTES = 16  # RMW_GID_STORAGE_SIZE of rmw (Jazzy); the graph's endpoint_gid is that long too
ACCEPTED, FOREIGN, UNKNOWN, UNBOUND = "accepted", "foreign", "unknown", "unbound"


def node_fqn(namespace: str, name: str) -> str:
    """The fully qualified node name of a graph entry: ``/ns/name`` (``/name`` in the root namespace)."""
    return f"{namespace.rstrip('/')}/{name}"


def header_stamp_ns(data: bytes) -> int:
    """header.stamp [ns] of a serialized JointState (the two 32-bit words after the 4-byte CDR
    encapsulation header, in the byte order it names); -1 for bytes too short to hold one."""
    if len(data) < 12:
        return -1
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def check_node_name(value: str, what: str) -> str:
    """A controller node's name as the graph writes it (``/name`` or ``/ns/name``; a leading ``/``
    is added), or ValueError naming ``what`` and the rule. ``""`` stays ``""`` (the first to answer x_0)."""
    if value == "":
        return ""
    name = value if value.startswith("/") else "/" + value
    parts = name[1:].split("/")
    if not all(p and (p[0].isalpha() or p[0] == "_") and all(c.isalnum() or c == "_" for c in p) for p in parts):
        raise ValueError(f"{what}: must be a ROS node name such as /my_controller or /ns/my_controller "
                         f"(letters, digits, underscores; got {value!r})")
    return name


class CommandSource:
    """The run's controller and the foreign publishers of the command topic (see the module).

    ``controller``: the controller node's fully qualified name, or ``""``: the first node to answer x_0.
    """

    def __init__(self, controller: str = "") -> None:
        self.controller = controller
        self.by_gid: dict[bytes, bool] = {}  # gid -> the controller's (True) or foreign (False)
        self.graph: dict[bytes, str] = {}  # gid -> its node, as the graph last listed it
        self.foreign: dict[str, int] = {}  # foreign node -> its messages not applied
        self.announced: list[str] = []  # foreign nodes in the order they were first heard

    def update(self, endpoints: Iterable[tuple[str, bytes]]) -> None:
        """The graph's publishers of the command topic: (fully qualified node name, gid) each."""
        graph = {}
        for node, gid in endpoints:
            if not node.endswith("/" + UNKNOWN_NODE):
                graph[bytes(gid[:GID_BYTES])] = node
        self.graph = graph
        for gid, node in graph.items():
            if gid not in self.by_gid and self.controller:
                self.by_gid[gid] = node == self.controller

    def verdict(self, gid: bytes, stamp_ns: int = -1) -> str:
        """:data:`ACCEPTED`, :data:`FOREIGN` (counted), :data:`UNKNOWN` (not in the graph yet: hold
        it) or :data:`UNBOUND` (no controller named, none has answered x_0 yet, and this message does
        not: not applied, not counted). ``stamp_ns``: the command's stamp (0 answers x_0)."""
        mine = self.by_gid.get(gid)
        if mine is None:
            node = self.graph.get(gid)
            if node is None:
                return UNKNOWN
            if not self.controller:
                if stamp_ns != 0:
                    return UNBOUND
                self.controller = node  # the first to answer x_0 is the run's controller
                for other, name in self.graph.items():
                    self.by_gid[other] = name == node
            mine = self.by_gid.setdefault(gid, node == self.controller)
        if mine:
            return ACCEPTED
        node = self.graph.get(gid, "an unnamed publisher")
        if node not in self.foreign:
            self.foreign[node] = 0
            self.announced.append(node)
        self.foreign[node] += 1
        return FOREIGN

    def announce_listed(self) -> None:
        """Once the controller is known, every other publisher the graph lists is foreign, heard or
        not yet: named from now on (:attr:`announced`), with no message counted."""
        if not self.controller:
            return
        for gid, node in self.graph.items():
            if node != self.controller:
                self.by_gid.setdefault(gid, False)
                if node not in self.foreign:
                    self.foreign[node] = 0
                    self.announced.append(node)

    def new_foreign(self, since: int) -> list[str]:
        """The foreign nodes first heard after the first ``since`` (``announced[since:]``)."""
        return self.announced[since:]

    def foreign_count(self) -> int:
        return sum(self.foreign.values())

    def foreign_text(self) -> str:
        """The foreign nodes, comma separated, in the order first heard (``""``: none)."""
        return ", ".join(self.announced)

    def controller_present(self) -> bool:
        """Whether the graph lists the run's controller among the publishers (with no controller
        named: any publisher, the first to answer x_0 will be it)."""
        if not self.controller:
            return bool(self.graph)
        return self.controller in self.graph.values()


def state_subscribers_missing(topic: str, listed: list[str], recording: set[str], matched: int, controller: str,
                              extra: int) -> list[str]:
    """What the plant's state topic still waits for before t_0, by node (empty: ready): the run's
    ``controller`` among its subscribers, ``extra`` other subscribers that record the run (nodes that
    also take /diagnostics: a recorder, the Foxglove bridge), and every subscription the graph lists
    matched by the plant's publisher. A node that subscribes the state and nothing the recorders
    take (a stray, a second controller) neither stands in for the controller or a recorder nor is
    waited for beyond being matched.

    ``listed``: the fully qualified node of each subscription of ``topic`` the graph lists;
    ``recording``: the nodes subscribing /diagnostics; ``matched``: the publisher's matched subscriptions.
    """
    missing = []
    nodes = set(listed)
    if controller not in nodes:
        missing.append(f"{topic}: {controller} not subscribed")
    others = len((nodes & recording) - {controller})
    if others < extra:
        missing.append(f"{topic}: {others} of {extra} recording subscribers")
    if matched < max(len(listed), extra + 1):
        missing.append(f"{topic}: {matched} of {max(len(listed), extra + 1)} subscribers matched")
    return missing
