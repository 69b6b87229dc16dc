"""The Foxglove bridge: loopback only, the graph's channels advertised, a run's joint states as the bag holds them."""

from __future__ import annotations

import json
import signal
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import cli_env, next_domain, wait_for

from susp_ros.bag.reader import read_bag
from susp_ros.wire import topics as tp

pytestmark = pytest.mark.ros
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as /proc/net/tcp* writes them) of the sockets listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hexport = fields[1].split(":")
            if int(hexport, 16) == port and fields[3] == "0A":  # LISTEN
                found.append(address)
    return found


def _joint_states(bag: Path) -> list[bytes]:
    from mcap.reader import make_reader

    out = []
    for path in read_bag(bag).files:
        with open(path, "rb") as fh:
            for _, _channel, message in make_reader(fh).iter_messages(topics=[tp.JOINT_STATES.name]):
                out.append(bytes(message.data))
    return out


def test_bridge_serves_the_runs_joint_states_on_loopback_only(tmp_path):
    """`run --foxglove PORT` (lock-step, 300 s of sim time: far longer than any machine needs to have a
    client connected, and stopped with SIGINT once the client has 10 states; at 30 s a quick machine
    ended the run, about 18 s of wall time, before the client had subscribed): the
    server listens on 127.0.0.1 only, advertises the topic table, and the /suspension/joint_states
    messages a WebSocket client receives are, byte for byte, states the run's bag records."""
    from websockets.sync.client import connect

    port = _free_port()
    bag = tmp_path / "run"
    run = subprocess.Popen(
        [sys.executable, "-m", "susp_ros.run", "--scenario", "same_time", "--controller", "passive", "--bag",
         str(bag), "--duration", "300", "--domain-id", str(next_domain()), "--foxglove", str(port)],
        env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )
    received = []
    try:
        assert wait_for(lambda: _listening(port) or run.poll() is not None, 120), "no server"
        assert run.poll() is None
        assert _listening(port) == ["0100007F"]  # 127.0.0.1, and nothing else (no 0.0.0.0, no ::)
        with connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=30) as ws:
            channels = {}
            while len(channels) < len(tp.ALL_TOPICS):
                msg = json.loads(ws.recv(timeout=30))
                if msg.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert set(channels) == {t.name for t in tp.ALL_TOPICS}
            for t in tp.ALL_TOPICS:
                c = channels[t.name]
                assert (c["schemaName"], c["encoding"], c["schemaEncoding"]) == (t.type, "cdr", "ros2msg")
            js = channels[tp.JOINT_STATES.name]
            assert "float64[] position" in js["schema"]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": js["id"]}]}))
            while len(received) < 10 and run.poll() is None:
                try:
                    frame = ws.recv(timeout=5)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == 0x01:  # message data
                    sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                    assert sub_id == 7
                    received.append(frame[13:])
        assert run.poll() is None, "the run ended before the client had 10 states"
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)  # the run stops its nodes, the recorder closes the bag
        out, _ = run.communicate(timeout=120)
    recorded = _joint_states(bag)
    assert len(received) == 10, out
    assert len(recorded) > 10 and all(r in recorded for r in received), out  # states the bag records
    assert f"ws://127.0.0.1:{port}" in out


def test_a_run_with_the_bridge_waits_for_it_as_for_one_more_subscriber():
    from susp_ros.ros.spec import add_foxglove, graph_spec

    plain = {n.name: n.parameters for n in graph_spec("same_time", "passive", bag="b")}
    nodes = graph_spec("same_time", "passive", bag="b")
    bridge = add_foxglove(nodes, 9000)
    assert (bridge.name, bridge.parameters) == ("foxglove", {"port": 9000})
    for n in nodes:
        want = plain[n.name].get("min_subscribers")
        assert n.parameters.get("min_subscribers") == (None if want is None else want + 1), n.name
    assert {n.name for n in nodes if "min_subscribers" in n.parameters} == {"plant", "road", "controller"}


@pytest.mark.parametrize("port", ["0", "65536"])
def test_run_refuses_a_foxglove_port_out_of_range_before_starting_anything(tmp_path, port):
    from helpers import assert_one_line_error, run_cli

    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--controller", "passive", "--bag",
                   str(tmp_path / "b"), "--duration", "0.1", "--foxglove", port)
    assert proc.returncode == 2, proc.stderr
    assert_one_line_error(proc, "--foxglove")
    assert not (tmp_path / "b").exists()


def test_foxglove_launch_argument_is_false_true_or_a_port():
    from susp_ros.errors import InputError
    from susp_ros.wire.conventions import DEFAULT_FOXGLOVE_PORT, foxglove_port

    assert foxglove_port("false") is None and foxglove_port("") is None
    assert foxglove_port("true") == DEFAULT_FOXGLOVE_PORT == 8765
    assert foxglove_port("9000") == 9000
    for bad in ("0", "65536", "yes", "-1", "0.0.0.0:80"):
        with pytest.raises(InputError, match="foxglove: must be false, true or a port"):
            foxglove_port(bad)


def test_docs_list_every_channel_a_client_sees():
    text = (Path(__file__).resolve().parents[1] / "docs" / "ros.md").read_text()
    section = text[text.index("**Live in Foxglove without a system ROS.**"):text.index("## Building as a ROS user")]
    listed = section[section.index("A client sees"):section.index("each with message encoding")]
    import re

    assert re.findall(r"`(/[\w/]+)`", listed) == [t.name for t in tp.ALL_TOPICS]


def test_run_with_foxglove_serves_on_loopback_while_it_runs_and_stops_the_bridge(tmp_path):
    port = _free_port()
    bag = tmp_path / "run"
    run = subprocess.Popen(
        [sys.executable, "-m", "susp_ros.run", "--scenario", "same_time", "--controller", "passive", "--bag",
         str(bag), "--duration", "0.5", "--domain-id", str(next_domain()), "--foxglove", str(port)],
        env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        seen = wait_for(lambda: _listening(port) or run.poll() is not None, 120) and _listening(port)
        _, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 0, err
    assert seen == ["0100007F"], seen  # the bridge listened, on 127.0.0.1 only
    assert f"ws://127.0.0.1:{port}" in err
    assert read_bag(bag).counts[tp.JOINT_STATES.name] == 501  # the run itself is whole
    assert wait_for(lambda: not _listening(port), 30)  # the bridge ended with the run
