"""Realtime 1 kHz, 10 s, different_time/fl_lqr: interleaved runs without and with the Foxglove bridge
(``run --foxglove``, a WebSocket client subscribed to every channel); one JSON line per run with the
plant's ``run complete`` figures and the messages the client received.

    .venv/bin/python bench/foxglove_pair.py [0|1 ...]     # 1 = with the bridge; default 0 1 0 1
"""

import json
import shutil
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from sections.rosgraph import drops, final_diag  # noqa: E402

from susp_ros.apps.run import run_graph  # noqa: E402
from susp_ros.bag.reader import read_bag  # noqa: E402
from susp_ros.testing.domains import DomainLease  # noqa: E402


def client(port, stop, counter):
    from websockets.sync.client import connect
    while not stop.is_set():
        try:
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=2)
            break
        except OSError:
            time.sleep(0.2)
    else:
        return
    with ws:
        chans = {}
        while not stop.is_set():
            try:
                f = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:
                return
            if isinstance(f, str):
                m = json.loads(f)
                if m.get("op") == "advertise":
                    chans.update({c["id"]: c for c in m["channels"]})
                    subs = [{"id": i, "channelId": i} for i in chans]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            else:
                counter[0] += 1


def one(fox):
    bag = Path(tempfile.mkdtemp(prefix="foxpair_")) / "rt"
    stop, counter = threading.Event(), [0]
    port = None
    if fox:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        threading.Thread(target=client, args=(port, stop, counter), daemon=True).start()
    with DomainLease() as lease:
        st = run_graph("different_time", "fl_lqr", bag, mode="realtime", duration_s=10.0, domain_id=lease.domain_id,
                       quiet=True, foxglove=port)
    stop.set()
    d, counts = final_diag(bag), read_bag(bag).counts
    shutil.rmtree(bag.parent, ignore_errors=True)
    return dict(fox=fox, status=st, in_time=float(d["in_time_fraction"]), p99=float(d.get("latency_p99_ms", "nan")),
                maxl=float(d.get("latency_max_ms", "nan")), missed=int(d["missed_ticks"]), late=int(d["late_commands"]),
                fallback=int(d["fallback_periods"]), drops=drops(d, counts), client_msgs=counter[0])


order = [a == "1" for a in sys.argv[1:]] or [False, True, False, True]
for fox in order:
    try:
        print(json.dumps(one(fox)), flush=True)
    except RuntimeError as exc:
        print(json.dumps(dict(fox=fox, error=str(exc))), flush=True)
