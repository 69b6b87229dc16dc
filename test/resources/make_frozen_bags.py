"""Regenerate the frozen bags of ``test/test_frozen_bag.py``: ``python test/resources/make_frozen_bags.py``.

Records one short lock-step run of the real graph (``iso8608:C:1`` with ``fl_lqr``, 0.05 s of sim
time, small MCAP chunks so that the file has several) with today's recorder, and writes, next to
this file:

``frozen_bag/``
    the whole bag (``metadata.yaml`` and its ``.mcap``), as the recorder left it;
``frozen_bag_truncated/``
    the same ``.mcap`` cut in the middle of a chunk, without ``metadata.yaml``: what a recorder
    killed by SIGKILL leaves;
``frozen_bag.json``
    what both hold, read with readers other than the project's: message counts and a few
    messages' values decoded by ``rosbags``, and the messages of the truncated file's complete
    chunks counted by the ``mcap`` package's own stream reader.

Run it only when the bag format is meant to change (a new field, a new topic): the point of the
frozen files is that bags recorded before a change of the writer or the reader still read.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))

from susp_ros.apps.run import node_command  # noqa: E402
from susp_ros.model.params import default_config_path  # noqa: E402
from susp_ros.ros.runtime.env import ros_env  # noqa: E402
from susp_ros.ros.spec import graph_spec  # noqa: E402
from susp_ros.testing.domains import DomainLease  # noqa: E402

SCENARIO, CONTROLLER, DURATION_S = "iso8608:C:1", "fl_lqr", 0.05
CHUNK_BYTES = 8 * 1024
WHOLE, TRUNCATED, EXPECTED = HERE / "frozen_bag", HERE / "frozen_bag_truncated", HERE / "frozen_bag.json"
# Messages whose decoded values the JSON keeps: (topic, index in the topic's log-time order).
SAMPLES = (
    ("/clock", 0), ("/clock", 30), ("/suspension/joint_states", 0), ("/suspension/joint_states", 30),
    ("/suspension/joint_states", -1), ("/suspension/orifice/command", 0), ("/suspension/orifice/command", 30),
    ("/suspension/road", 1), ("/suspension/body/odom", 30),
)


def record(bag: Path) -> None:
    """One lock-step run of the graph recorded to ``bag`` (the nodes as separate processes)."""
    with DomainLease() as lease:
        env = {**os.environ, **ros_env(lease.domain_id), "PYTHONPATH": str(ROOT)}
        specs = graph_spec(SCENARIO, CONTROLLER, "lockstep", DURATION_S, bag, cpus="off")
        procs = {}
        for spec in specs:
            params = dict(spec.parameters)
            if spec.name == "recorder":
                params["chunk_size"] = CHUNK_BYTES
            procs[spec.name] = subprocess.Popen(
                node_command(spec.name, default_config_path(), params), env=env, cwd=ROOT, start_new_session=True
            )
        try:
            for name in ("plant", "recorder"):
                if procs[name].wait(timeout=300) != 0:
                    raise SystemExit(f"{name} failed")
        finally:
            for proc in procs.values():
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + 20
            for proc in procs.values():
                try:
                    proc.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    proc.kill()


def _plain(value):
    """A decoded rosbags message as JSON data (numpy arrays as lists, nested messages as dicts)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "__dataclass_fields__"):
        return {k: _plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    return value


def expected_whole(bag: Path) -> dict:
    from rosbags.highlevel import AnyReader

    by_topic: dict[str, list] = {}
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    samples = [
        {"topic": topic, "index": i, "value": _plain(by_topic[topic][i])} for topic, i in SAMPLES
    ]
    return {
        "counts": {t: len(v) for t, v in sorted(by_topic.items())},
        "types": dict(sorted(types.items())),
        "samples": samples,
    }


def truncate(src: Path, dst: Path) -> dict:
    """Cut ``src`` in the middle of its middle chunk into ``dst``; the messages kept per topic."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader

    data = src.read_bytes()
    chunk_ends = []
    with src.open("rb") as fh:
        reader = StreamReader(fh, emit_chunks=True)
        for rec in reader.records:
            if isinstance(rec, Chunk):
                chunk_ends.append(fh.tell())
    if len(chunk_ends) < 4:
        raise SystemExit(f"only {len(chunk_ends)} chunks: lower CHUNK_BYTES")
    middle = len(chunk_ends) // 2
    cut = (chunk_ends[middle - 1] + chunk_ends[middle]) // 2  # inside the middle chunk
    dst.write_bytes(data[:cut])
    counts: dict[str, int] = {}
    topics: dict[int, str] = {}
    try:
        with dst.open("rb") as fh:
            for rec in StreamReader(fh).records:  # messages of the complete chunks, then the torn tail raises
                if isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    counts[topics[rec.channel_id]] = counts.get(topics[rec.channel_id], 0) + 1
    except (McapError, EOFError, ValueError):
        pass
    return {"bytes": cut, "of_bytes": len(data), "complete_chunks": middle,
            "counts": dict(sorted(counts.items()))}


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "frozen_bag"
        record(bag)
        for d in (WHOLE, TRUNCATED):
            shutil.rmtree(d, ignore_errors=True)
        shutil.copytree(bag, WHOLE)
    mcap = next(WHOLE.glob("*.mcap"))
    TRUNCATED.mkdir()
    doc = {
        "recorded": {"scenario": SCENARIO, "controller": CONTROLLER, "mode": "lockstep", "duration_s": DURATION_S,
                     "chunk_bytes": CHUNK_BYTES},
        "whole": expected_whole(WHOLE),
        "truncated": truncate(mcap, TRUNCATED / mcap.name),
    }
    EXPECTED.write_text(json.dumps(doc, indent=1) + "\n")
    size = sum(p.stat().st_size for p in (*WHOLE.iterdir(), *TRUNCATED.iterdir()))
    print(f"wrote {WHOLE.name}/, {TRUNCATED.name}/ ({size / 1024:.0f} KiB) and {EXPECTED.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
