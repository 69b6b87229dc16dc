"""A bag's label (metadata.yaml ``custom_data``): what ran, as the nodes reported it, and what
the bag holds, as it was recorded.

Every node publishes its configuration on the latched ``/suspension/config`` topic (one
``DiagnosticStatus`` named ``susp_ros: <node> configuration``): scenario, controller, mode,
the duration the plant was asked to run (``duration_requested``), control rate, topology.
What the bag holds comes from the per-period state it recorded (``/suspension/joint_states``):
its first and last stamp, the number of periods, the seconds of sim time between them
(``recorded_s``) and a ``status`` (``complete``, ``interrupted at t=<s>``, ``incomplete: ...``,
``recovered`` or ``recovered, <n> chunks lost``, then with ``lost_chunks`` and ``lost_sim_time``:
the chunks dropped and the sim time the state lacks); the per-topic message counts are rosbag2's
own (``topics_with_message_count``). The recorder and ``--recover`` both write the label with
:func:`bag_label`: a label handed to the recorder may add keys, never contradict what ran or
what was recorded. No rclpy here.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from susp_ros.wire.conventions import EXTERNAL, EXTERNAL_NODE_KEY
from susp_ros.wire.topics import CONFIG, JOINT_STATES

CONFIG_TOPIC = CONFIG.name
STATE_TOPIC = JOINT_STATES.name
STATUS_PREFIX, STATUS_SUFFIX = "susp_ros: ", " configuration"
# custom_data key <- (reporting node, its configuration key)
FACTS = {
    "scenario": ("road", "scenario"),
    "controller": ("controller", "controller_type"),
    "mode": ("plant", "mode"),
    "duration_requested": ("plant", "duration"),
    "control_rate": ("plant", "control_rate"),
    "topology": ("plant", "topology"),
    "clock": ("plant", "clock"),  # realtime only: timer or spin
}


# custom_data keys written from the recording itself, never from a label handed in
RECORDED = ("status", "periods", "first_stamp", "last_stamp", "recorded_s", "duplicate_stamps", "lost_chunks",
            "lost_sim_time")
COMPLETE = "complete"
RECOVERED = "recovered"
LEGACY_DURATION = "duration"  # the key of the asked duration in labels written before duration_requested


def interrupted_status(last_ns: int | None) -> str:
    """The status of a recording that ended before the plant reported its run complete."""
    return "interrupted at t=" + ("none (no state recorded)" if last_ns is None else seconds_text(last_ns))


def recovered_status(chunks_lost: int) -> str:
    """The status of a bag rebuilt by ``--recover``: ``recovered`` or ``recovered, <n> chunks lost``
    (``n``: the chunks found torn at the files' tails)."""
    if chunks_lost <= 0:
        return RECOVERED
    return f"recovered, {chunks_lost} chunk{'s' if chunks_lost != 1 else ''} lost"


def seconds_text(ns: int) -> str:
    """Integer nanoseconds as seconds, exactly and without trailing zeros: 5660000000 -> '5.66'."""
    sign, ns = ("-", -ns) if ns < 0 else ("", ns)
    whole, frac = divmod(ns, 1_000_000_000)
    return sign + str(whole) + (f".{frac:09d}".rstrip("0") if frac else "")


def header_stamp_ns(data: bytes) -> int:
    """header.stamp [ns] of a CDR-serialized message that starts with a std_msgs/Header (JointState):
    the two 32-bit words after the 4-byte encapsulation header, in the byte order it names."""
    if len(data) < 12:
        raise ValueError(f"{len(data)} bytes: too short for a CDR header stamp")
    order = "<" if data[1] & 1 else ">"  # encapsulation 0x0001 = CDR little endian, 0x0000 = big endian
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass
class StateStamps:
    """The stamps of the per-period state a recording holds, tallied as the messages come (in any order)."""

    first_ns: int | None = None
    last_ns: int | None = None
    messages: int = 0
    _seen: set[int] = field(default_factory=set, repr=False)

    def add(self, ns: int) -> None:
        self.messages += 1
        self._seen.add(ns)
        self.first_ns = ns if self.first_ns is None else min(self.first_ns, ns)
        self.last_ns = ns if self.last_ns is None else max(self.last_ns, ns)

    def add_cdr(self, data: bytes) -> None:
        """Tally one serialized ``joint_states`` message (one too short to hold a stamp is not a period)."""
        try:
            ns = header_stamp_ns(data)
        except ValueError:
            return
        self.add(ns)

    def missing(self, period_ns: int, until_ns: int | None = None) -> list[tuple[int, int]]:
        """The sim-time ranges [ns] (first and last missing stamp) of the periods the state lacks
        between its first and last stamp, and after its last one up to ``until_ns`` (the end asked)."""
        stamps = sorted(self._seen)
        out = [(a + period_ns, b - period_ns) for a, b in zip(stamps, stamps[1:], strict=False) if b - a > period_ns]
        if stamps and until_ns is not None and until_ns > stamps[-1]:
            out.append((stamps[-1] + period_ns, until_ns))
        return out

    @property
    def periods(self) -> int:
        """Distinct stamps: one per control period of one plant."""
        return len(self._seen)

    @property
    def duplicates(self) -> int:
        """Messages whose stamp another one had (two plants recorded into one bag, or a resent state)."""
        return self.messages - self.periods

    def facts(self) -> dict[str, str]:
        """The custom_data keys that say what the state holds (none when no state was recorded)."""
        if self.first_ns is None or self.last_ns is None:
            return {"periods": "0"}
        out = {"periods": str(self.periods), "first_stamp": seconds_text(self.first_ns),
               "last_stamp": seconds_text(self.last_ns), "recorded_s": seconds_text(self.last_ns - self.first_ns)}
        if self.duplicates:
            out["duplicate_stamps"] = str(self.duplicates)
        return out


def bag_label(
    reports: Mapping[str, Mapping[str, str]] | None,
    label: Mapping[str, str] | None,
    stamps: StateStamps,
    status: str,
    lost: Iterable[str] = (),
) -> tuple[dict[str, str], list[str]]:
    """(custom_data, notes): the one place a bag's label is made, by the recorder and by ``--recover``.

    ``label``'s keys, then every fact a node reported (:func:`label_from_reports`; ``reports`` None:
    the label's facts stand, as a recovered bag's earlier label), then what the recording holds
    (``stamps``: periods, first and last stamp, recorded_s) and its ``status``.
    A key of ``label`` that one of those replaces is described in ``notes``. The asked duration
    is ``duration_requested``; a ``duration`` key of an older label is that, and is renamed.
    ``lost``: the chunks a recovery dropped, described; with them the label also says the sim time
    the state lacks (``lost_sim_time``: its gaps at the control period, and its end short of the
    requested duration).
    """
    given = dict(label or {})
    notes = []
    if LEGACY_DURATION in given:
        asked = given.pop(LEGACY_DURATION)
        given.setdefault("duration_requested", asked)
    for key in RECORDED:
        if key in given:
            notes.append(f"custom_data {key}={given.pop(key)!r}: written from what was recorded; replaced")
    data, fact_notes = (given, []) if reports is None else label_from_reports(reports, given)
    data.update(stamps.facts())
    data["status"] = status
    lost = list(lost)
    if lost:
        data["lost_chunks"] = "; ".join(lost)
    if status.startswith(RECOVERED):
        ranges = _missing_text(stamps, data)
        if ranges:
            data["lost_sim_time"] = ranges
    return data, notes + fact_notes


def _missing_text(stamps: StateStamps, data: Mapping[str, str]) -> str:
    """``lost_sim_time``: the sim-time ranges the state lacks, as ``a-b s`` separated by ``; ``."""
    try:
        period_ns = round(1e9 / float(data["control_rate"]))
    except (KeyError, ValueError, ZeroDivisionError):
        return ""
    try:
        asked = round(float(data["duration_requested"]) * 1e9 / period_ns) * period_ns
    except (KeyError, ValueError):
        asked = None
    if period_ns <= 0:
        return ""
    return "; ".join(f"{seconds_text(a)}-{seconds_text(b)} s" for a, b in stamps.missing(period_ns, asked))


def with_external_controller(
    reports: Mapping[str, Mapping[str, str]], commanders: Iterable[str]
) -> tuple[dict[str, dict[str, str]], dict[str, str]]:
    """(reports, extra label keys) for a run whose orifice commands came from ``commanders``
    (fully qualified node names, as the graph lists the command topic's publishers).

    A run without the package's controller has no ``controller`` report: its controller is then
    :data:`~susp_ros.wire.conventions.EXTERNAL`, and :data:`~susp_ros.wire.conventions.EXTERNAL_NODE_KEY`
    names the node(s) that commanded. With a controller report (or no commander heard) nothing changes.
    """
    out = {node: dict(values) for node, values in reports.items()}
    names = sorted(set(commanders))
    if "controller" in out or not names:
        return out, {}
    out["controller"] = {"controller_type": EXTERNAL}
    return out, {EXTERNAL_NODE_KEY: ", ".join(names)}


def reports_from_statuses(statuses: Iterable, reports: dict[str, dict[str, str]] | None = None) -> dict:
    """``{node: {key: value}}`` from DiagnosticStatus-like objects (``name``, ``values``); the
    last report of a node wins (a controller re-reports after a runtime change)."""
    reports = {} if reports is None else reports
    for status in statuses:
        name = status.name
        if name.startswith(STATUS_PREFIX) and name.endswith(STATUS_SUFFIX):
            node = name[len(STATUS_PREFIX) : -len(STATUS_SUFFIX)]
            reports[node] = {kv.key: kv.value for kv in status.values}
    return reports


def label_from_reports(
    reports: Mapping[str, Mapping[str, str]], label: Mapping[str, str] | None = None
) -> tuple[dict[str, str], list[str]]:
    """(custom_data, notes): the label's keys, then every fact a node reported (a fact wins).

    A label key that contradicts a fact, or names a fact no node reported (it is dropped), is
    described in ``notes`` so that the caller can warn.
    """
    data = dict(label or {})
    notes = []
    for key, (node, reported) in FACTS.items():
        fact = reports.get(node, {}).get(reported)
        if fact is None:
            if key in data:
                notes.append(f"custom_data {key}={data.pop(key)!r}: no node reported it; dropped")
            continue
        if key in data and data[key] != fact:
            notes.append(f"custom_data {key}={data[key]!r} disagrees with what ran ({fact!r}); using {fact!r}")
        data[key] = fact
    return data, notes


def reports_in_mcap(path: str | Path) -> dict[str, dict[str, str]]:
    """The configuration reports recorded in one (complete) MCAP file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    reports: dict[str, dict[str, str]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=[CONFIG_TOPIC]):
            reports_from_statuses(msg.status, reports)
    return reports


def recorded_label(bag) -> dict[str, str]:
    """What a bag says it holds: its metadata.yaml ``custom_data``, and for every fact that lacks
    (a bag recorded without this project's recorder) the one its nodes' configuration reports on
    ``/suspension/config`` give, when the bag holds them.

    ``bag``: a :class:`susp_ros.bag.reader.Bag`.
    """
    label = {str(k): str(v) for k, v in (bag.metadata.get("custom_data") or {}).items()}
    if LEGACY_DURATION in label and "duration_requested" not in label:
        label["duration_requested"] = label.pop(LEGACY_DURATION)
    if all(key in label for key in FACTS) or CONFIG_TOPIC not in bag.topics:
        return label
    reports: dict[str, dict[str, str]] = {}
    for m in bag.messages([CONFIG_TOPIC]):
        reports_from_statuses(m.msg.status, reports)
    facts, _ = label_from_reports(reports)
    return {**facts, **label}
