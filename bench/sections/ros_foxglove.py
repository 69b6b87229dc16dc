"""ros_foxglove: what the Foxglove bridge costs the control loop. The realtime graph of
``ros_realtime`` (separate processes, default timer clock, 1 kHz, recorder on) run without and with
the bridge (``run --foxglove PORT``, and a WebSocket client on 127.0.0.1 subscribed to every channel
it advertises), interleaved: without, with, without, with, 10 s each (``--quick``: one pair of 3 s).

Per run: commands in time, latency p99 and max, missed plant ticks, late commands, fallback periods
and recorder drops, from the plant's ``run complete`` diagnostic and the bag, and what the client
received (channels advertised, messages). Per arm (without / with): the runs' mean in-time fraction,
their largest p99 and their missed ticks summed. A run with the bridge whose client received nothing
did not measure the bridge at work: the section fails then.
"""

from __future__ import annotations

import json
import socket
import threading
import time

from .common import Output
from .rosgraph import drops, graph_run

NAME = "ros_foxglove"
FIGURES = (
    "foxglove_without_in_time_fraction",
    "foxglove_with_in_time_fraction",
    "foxglove_without_latency_p99_ms",
    "foxglove_with_latency_p99_ms",
)
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


class Client:
    """A Foxglove WebSocket client on ``ws://127.0.0.1:port`` in a thread: it connects as soon as the
    bridge listens, subscribes to every channel advertised and counts the binary messages."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.channels: dict[int, dict] = {}
        self.messages = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        from websockets.sync.client import connect

        while not self._stop.is_set():
            try:
                ws = connect(f"ws://127.0.0.1:{self.port}", subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=2)
                break
            except OSError:
                self._stop.wait(0.2)
        else:
            return
        with ws:
            while not self._stop.is_set():
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except Exception:  # noqa: BLE001 - the bridge went away at the end of the run
                    return
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "advertise":
                        new = {c["id"]: c for c in msg["channels"] if c["id"] not in self.channels}
                        self.channels.update(new)
                        subs = [{"id": i, "channelId": i} for i in new]
                        if subs:
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                else:
                    self.messages += 1

    def __enter__(self) -> Client:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=10)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one(bridge: bool, duration: float) -> dict:
    t0 = time.perf_counter()
    if bridge:
        port = _free_port()
        with Client(port) as client:
            diag, counts = graph_run("realtime", duration, foxglove=port)
        extra = {"port": port, "client_channels": sorted(c["topic"] for c in client.channels.values()),
                 "client_messages": client.messages}
        if not client.messages:
            raise RuntimeError(f"the Foxglove client on port {port} received no message: the bridge was not measured")
    else:
        diag, counts = graph_run("realtime", duration)
        extra = {}
    return {
        "bridge": bridge, "duration_s": duration, "steps": int(diag["steps"]),
        "in_time_fraction": float(diag["in_time_fraction"]),
        "latency_p99_ms": float(diag.get("latency_p99_ms", "nan")),
        "latency_max_ms": float(diag.get("latency_max_ms", "nan")),
        "missed_ticks": int(diag["missed_ticks"]), "late_commands": int(diag["late_commands"]),
        "fallback_periods": int(diag["fallback_periods"]), "drops": drops(diag, counts),
        "wall_s": time.perf_counter() - t0, **extra,
    }


def _arm(runs: list[dict]) -> dict:
    return {
        "runs": len(runs),
        "in_time_fraction_mean": sum(r["in_time_fraction"] for r in runs) / len(runs),
        "latency_p99_ms_max": max(r["latency_p99_ms"] for r in runs),
        "latency_max_ms_max": max(r["latency_max_ms"] for r in runs),
        "missed_ticks_sum": sum(r["missed_ticks"] for r in runs),
        "fallback_periods_sum": sum(r["fallback_periods"] for r in runs),
        "drops_sum": sum(r["drops"] for r in runs),
    }


def run(quick: bool, out: Output) -> dict:
    duration = 3.0 if quick else 10.0
    order = [False, True] if quick else [False, True, False, True]
    runs = [_one(bridge, duration) for bridge in order]
    arms = {"without": _arm([r for r in runs if not r["bridge"]]), "with": _arm([r for r in runs if r["bridge"]])}
    for r in runs:
        what = "with the bridge" if r["bridge"] else "without the bridge"
        client = f", client got {r['client_messages']} msgs on {len(r['client_channels'])} channels" \
            if r["bridge"] else ""
        out.row(f"{duration:g} s realtime 1 kHz {what}: in time / p99 / missed ticks",
                f"{r['in_time_fraction']:.4f} / {r['latency_p99_ms']:.3g} ms / {r['missed_ticks']}{client}")
    for name, arm in arms.items():
        out.row(f"{name} the bridge, {arm['runs']} runs: mean in time / largest p99 / missed ticks",
                f"{arm['in_time_fraction_mean']:.4f} / {arm['latency_p99_ms_max']:.3g} ms / {arm['missed_ticks_sum']}")
    for name, arm in arms.items():
        out.figure(f"foxglove_{name}_in_time_fraction", arm["in_time_fraction_mean"])
        out.figure(f"foxglove_{name}_latency_p99_ms", arm["latency_p99_ms_max"])
    return {"duration_s": duration, "order": ["with" if b else "without" for b in order], "runs": runs, **arms}
