"""rclpy publishers and subscriptions of the graph's topics, with the graph's QoS.

The topic table itself (names, types, latching, ``DEPTH``) is :mod:`susp_ros.wire.topics`.
rclpy is imported only inside the functions, so that importing this module needs no ROS.
"""

from __future__ import annotations

from susp_ros.wire.topics import BY_NAME, DEPTH, Topic


def data_qos(keep_all: bool = False, latched: bool = False):
    """The rclpy QoSProfile of the graph (reliable, volatile; keep last DEPTH, or keep all).

    ``latched``: transient local, keep last 1 for a publisher (each node's last report) or
    keep all for a subscriber (every node's report).
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if latched:
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def publisher(node, topic: Topic | str, type_name: str | None = None):
    """A publisher of the graph's QoS, without QoS event handlers (each one would be added to
    every wait set of the executor: measurable overhead at 1 kHz)."""
    from rclpy.event_handler import PublisherEventCallbacks

    name = topic.name if isinstance(topic, Topic) else topic
    known = topic if isinstance(topic, Topic) else BY_NAME.get(name)
    msg_type = message_class(type_name or known.type)
    qos = data_qos(latched=known is not None and known.latched)
    return node.create_publisher(
        msg_type, name, qos, event_callbacks=PublisherEventCallbacks(use_default_callbacks=False)
    )


def subscription(node, topic: Topic, callback, *, raw: bool = False, latest: int | None = None):
    """A subscription of the graph's QoS, without QoS event handlers (see :func:`publisher`).

    ``latest=n``: keep only the newest n samples (keep-last). For inputs where an old sample is
    worthless (a controller's state, a plant's command), so that a consumer that falls behind
    (realtime mode, a restart) neither grows its queue without bound nor holds the publisher
    back. Lock-step never has more than a couple in flight, so nothing it needs is dropped.
    The recorder keeps all.
    """
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import HistoryPolicy

    qos = data_qos(keep_all=latest is None, latched=topic.latched)
    if latest is not None and not topic.latched:
        qos.history = HistoryPolicy.KEEP_LAST
        qos.depth = latest
    return node.create_subscription(
        message_class(topic.type), topic.name, callback, qos, raw=raw,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
    )


def message_class(type_name: str):
    """The Python message class of ``pkg/msg/Type``."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)
