"""What a bag holds, as ``ros2 bag info`` prints it, plus its label (no rclpy).

:func:`bag_info` gathers it from ``metadata.yaml``, the MCAP file's size and the label
(:func:`~susp_ros.bag.labels.recorded_label`); :func:`info_text` lays it out the way rosbag2's
``ros2 bag info`` does (files, size, storage id, distro, duration, start, end, messages, one line
per topic with its type, count, serialization format and offered QoS), then the run: its id,
status, controller, scenario, mode and the sim time the state covers.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from susp_ros.bag.labels import recorded_label, seconds_text
from susp_ros.bag.reader import Bag

LABEL_KEYS = ("run_id", "status", "scenario", "controller", "controller_node", "mode", "duration_requested",
              "control_rate", "periods", "first_stamp", "last_stamp", "recorded_s", "lost_chunks", "lost_sim_time")


def bag_info(bag: Bag) -> dict[str, Any]:
    """The facts ``ros2 bag info`` prints, and the bag's label (``label``: custom_data as recorded)."""
    meta = bag.metadata
    count = bag.message_count
    start = bag.starting_time_ns if count else None
    topics = []
    for t in meta["topics_with_message_count"]:
        md = t["topic_metadata"]
        qos = md.get("offered_qos_profiles") or []
        topics.append({"name": md["name"], "type": md["type"], "count": int(t["message_count"]),
                       "serialization_format": md.get("serialization_format", ""),
                       "qos": [_qos_text(q) for q in qos if isinstance(q, dict)]})
    return {
        "files": [p.name for p in bag.files],
        "size_bytes": sum(p.stat().st_size for p in bag.files),
        "storage_id": meta["storage_identifier"],
        "ros_distro": meta.get("ros_distro", ""),
        "duration_ns": bag.duration_ns if count else 0,
        "start_ns": start,
        "end_ns": None if start is None else start + bag.duration_ns,
        "messages": count,
        "topics": topics,
        "label": recorded_label(bag),
    }


def _qos_text(q: dict) -> str:
    history = q.get("history", "unknown")
    depth = q.get("depth", 0)
    keep = f"{history} {depth}" if history not in ("unknown", "system_default") else history
    return f"{keep}, {q.get('reliability', '?')}, {q.get('durability', '?')}"


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"  # pragma: no cover


def _time(ns: int | None) -> str:
    if ns is None:
        return "-"
    stamp = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC).strftime("%b %d %Y %H:%M:%S")
    return f"{stamp}.{ns % 10**9:09d} UTC ({ns // 10**9}.{ns % 10**9:09d})"  # nine digits, as ros2 bag info


def info_text(bag: Bag) -> str:
    """The lines of :func:`bag_info`, laid out as ``ros2 bag info`` prints them, then the label."""
    info = bag_info(bag)
    pad = " " * 19
    lines = [
        f"Files:             {info['files'][0]}",
        *(pad + f for f in info["files"][1:]),
        f"Bag size:          {_size(info['size_bytes'])}",
        f"Storage id:        {info['storage_id']}",
        f"ROS Distro:        {info['ros_distro']}",
        f"Duration:          {seconds_text(info['duration_ns'])}s",
        f"Start:             {_time(info['start_ns'])}",
        f"End:               {_time(info['end_ns'])}",
        f"Messages:          {info['messages']}",
    ]
    for i, t in enumerate(info["topics"]):
        head = "Topic information: " if i == 0 else pad
        qos = "; ".join(t["qos"]) or "-"
        lines.append(f"{head}Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
                     f"Serialization Format: {t['serialization_format']} | QoS: {qos}")
    label = info["label"]
    shown = [key for key in LABEL_KEYS if key in label] + sorted(k for k in label if k not in LABEL_KEYS)
    for i, key in enumerate(shown):
        lines.append(f"{'Run:' if i == 0 else '':19}{key}: {label[key]}")
    if not shown:
        lines.append("Run:               no label (custom_data) and no configuration report recorded")
    return "\n".join(lines)


__all__ = ["LABEL_KEYS", "bag_info", "info_text"]
