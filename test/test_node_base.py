"""The node base class (:class:`susp_ros.ros.runtime.node.SuspNode`) and its run loop
(:func:`susp_ros.ros.runtime.node_main.run_nodes`): a node's outcome (``finish()``, ``fail()``) and
the exit status it gives, the summary line every node ends with, the model groups a node declares,
and the check that a process's sockets are on loopback (fed given addresses; the only socket a test
opens is on 127.0.0.1)."""

from __future__ import annotations

import ipaddress
import json
import os
import signal
import socket
import subprocess
import sys

import pytest
from helpers import ROOT, cli_env, next_domain

from susp_ros.model.params import default_config_path
from susp_ros.ros.runtime import sockets
from susp_ros.ros.runtime.env import ros_env

# -- the loopback check, on given addresses -------------------------------------------------------


def _hex(address: str) -> str:
    """An address as the kernel prints it in /proc/net/{udp,tcp}[6]: each 32-bit word of the address
    bytes, read in host byte order, as %08X."""
    packed = ipaddress.ip_address(address).packed
    return "".join(f"{int.from_bytes(packed[i:i + 4], sys.byteorder):08X}" for i in range(0, len(packed), 4))


def _table(rows: list[tuple[str, int, int]]) -> str:
    """A /proc/net table holding ``rows`` of (local address, port, inode)."""
    head = "  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  timeout inode\n"
    lines = []
    for i, (addr, port, inode) in enumerate(rows):
        remote = _hex("0.0.0.0" if ":" not in addr else "::")
        lines.append(f"{i:4d}: {_hex(addr)}:{port:04X} {remote}:0000 07 00000000:00000000 00:00000000 "
                     f"00000000  1000        0 {inode} 2 0000000000000000 0")
    return head + "\n".join(lines) + "\n"


@pytest.mark.skipif(sys.byteorder != "little", reason="the literal below is a little-endian kernel's")
def test_a_kernel_line_reads_as_its_address():
    text = ("  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  timeout inode\n"
            "   0: 0100007F:1CE8 00000000:0000 07 00000000:00000000 00:00000000 00000000  1000        0 4242 2 "
            "0000000000000000 0\n")
    assert sockets.parse_table(text, "UDP") == {4242: ("UDP", "127.0.0.1", 7400)}


def test_only_the_process_own_sockets_beyond_loopback_are_reported():
    tables = {
        "udp": _table([("127.0.0.1", 7400, 11), ("0.0.0.0", 7410, 12), ("10.1.2.3", 7411, 13),
                       ("192.168.0.9", 7412, 99)]),  # 99: another process's socket of the namespace
        "udp6": _table([("::1", 7420, 21), ("::", 7421, 22), ("::ffff:127.0.0.1", 7422, 23)]),
        "tcp": _table([("127.0.0.5", 8765, 31)]),
        "tcp6": _table([("fe80::1", 8766, 41)]),
    }
    links = [f"socket:[{i}]" for i in (11, 12, 13, 21, 22, 23, 31, 41)] + ["pipe:[12]", "/dev/null", "anon_inode:[x]"]
    found = sockets.non_loopback(tables, links)
    assert found == [("TCP", "fe80::1", 8766), ("UDP", "0.0.0.0", 7410), ("UDP", "10.1.2.3", 7411), ("UDP", "::", 7421)]
    text = sockets.describe(found, limit=2)
    assert text == "TCP [fe80::1]:8766, UDP 0.0.0.0:7410 and 2 more"
    other = sockets.non_loopback({"udp": tables["udp"]}, ["socket:[11]", "socket:[99]"])
    assert other == [("UDP", "192.168.0.9", 7412)]
    assert sockets.non_loopback(tables, ["socket:[11]", "socket:[21]", "socket:[23]", "socket:[31]"]) == []


def test_a_loopback_socket_of_this_process_is_found_and_not_reported():
    if sockets.read_process_sockets() is None:
        pytest.skip("no /proc/self/net here")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        tables, links = sockets.read_process_sockets()
        inode = os.fstat(sock.fileno()).st_ino
        assert inode in sockets.socket_inodes(links)
        assert sockets.parse_table(tables["udp"], "UDP")[inode] == ("UDP", "127.0.0.1", port)
        assert not [s for s in sockets.non_loopback(tables, links) if s[2] == port]


# -- a node's outcome, exit status and summary line ----------------------------------------------

# A node of the base class that, once its loop runs, prints "started" and then does what argv[1] says:
# finish (done), fail (an error), wait (until a signal). Composed ("pair"): two such nodes, one of
# which fails while the other waits.
NODE = r'''
import sys
from susp_ros.errors import SuspRosError
from susp_ros.ros.runtime.node import SuspNode
from susp_ros.ros.runtime.node_main import run_node, run_nodes

class Probe(SuspNode):
    def __init__(self, name, what):
        super().__init__(name)
        self.what, self.ticks = what, 0
        self.log_at_start(f"{name} made")
        self.timer = self.create_timer(0.01, self.tick)

    def tick(self):
        self.ticks += 1
        if self.ticks == 1:
            print(f"{self.get_name()} started", flush=True)
        elif self.what == "finish" and self.ticks == 3:
            self.finish()
        elif self.what == "fail" and self.ticks == 3:
            self.fail(SuspRosError(f"{self.get_name()}: cannot go on"))

    def summary(self):
        return f"{self.get_name()} ticked"

what = sys.argv[1]
if what == "pair":
    raise SystemExit(run_nodes({"a": lambda: Probe("a", "wait"), "b": lambda: Probe("b", "fail")}, sys.argv))
raise SystemExit(run_node(lambda: Probe("probe", what), sys.argv))
'''


def _restore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # (a background shell job starts with SIGINT ignored)


def _run(tmp_path, what: str, *, interrupt: bool = False) -> tuple[int, list[str], list[str]]:
    """Run the probe node; (exit status, stdout lines, stderr lines). ``interrupt``: SIGINT once it
    says it started."""
    script = tmp_path / "probe_node.py"
    script.write_text(NODE)
    proc = subprocess.Popen([sys.executable, str(script), what], cwd=ROOT, env=cli_env(ros_env(next_domain())),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_restore_sigint)
    out = []
    try:
        for line in proc.stdout:
            out.append(line.strip())
            if interrupt and line.strip().endswith("started"):
                proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=60)
        err = [line for line in proc.stderr.read().splitlines() if line.strip()]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return code, out, err


def _summary(err: list[str], name: str) -> str:
    lines = [line for line in err if f"[{name}]: summary: " in line]
    assert len(lines) == 1, err
    return lines[0].split("summary: ", 1)[1]


@pytest.mark.ros
def test_a_node_that_finishes_exits_0_with_its_summary_line_last(tmp_path):
    code, out, err = _run(tmp_path, "finish")
    assert code == 0 and out == ["probe started"], err
    # its start-up line, when the loop starts: the first it says, but for the one line about shared-memory
    # ports a killed process left (node_main; there when an earlier test killed a node on this machine)
    said = [line for line in err if "shared memory: holding" not in line]
    assert "[probe]: probe made" in said[0], err
    assert err[-1].endswith("summary: " + _summary(err, "probe"))  # the last line it says
    what, ran, ending = _summary(err, "probe").split("; ")
    assert what == "probe ticked" and ending == "finished" and ran.endswith(" s") and float(ran[:-2]) >= 0.0
    assert not [line for line in err if line.startswith("error:")]


@pytest.mark.ros
def test_a_node_that_fails_exits_2_with_one_error_line_and_says_so_in_its_summary(tmp_path):
    code, _, err = _run(tmp_path, "fail")
    assert code == 2, err
    assert [line for line in err if line.startswith("error:")] == ["error: probe: cannot go on"]
    assert _summary(err, "probe").endswith("; failed (exit status 2)")
    assert "Traceback" not in "\n".join(err)


@pytest.mark.ros
def test_a_node_stopped_by_sigint_exits_0_and_says_what_stopped_it(tmp_path):
    code, _, err = _run(tmp_path, "wait", interrupt=True)
    assert code == 0, err
    assert _summary(err, "probe").endswith("; stopped by SIGINT")


@pytest.mark.ros
def test_in_a_composed_process_one_node_failing_ends_the_others(tmp_path):
    code, out, err = _run(tmp_path, "pair")
    assert code == 2 and sorted(out) == ["a started", "b started"], err
    assert [line for line in err if line.startswith("error:")] == ["error: b: cannot go on"]
    assert _summary(err, "b").endswith("; failed (exit status 2)")
    assert _summary(err, "a").endswith("; stopped: the b of this process failed")


# -- the model groups a node declares -------------------------------------------------------------

# Made in a context of its own from a params file whose control.q differs from the shipped one:
# the road declares its groups only, and takes the groups it does not read from that file.
GROUPS = r'''
import json, sys
import rclpy
from susp_ros.model.params import GROUP_NAMES
from susp_ros.ros.nodes.road import RoadNode
from susp_ros.ros.runtime.parameters import check_params_files, start_overrides

rclpy.init(args=["road", "--ros-args", "--params-file", sys.argv[1]])
start_overrides([], model=check_params_files([sys.argv[1]]))
node = RoadNode()
groups = {name.split(".")[0] for name in node.list_parameters([], 0).names}
declared = sorted(groups & set(GROUP_NAMES))
print(json.dumps({"declared": declared, "q": list(node.params.control.q), "speed": node.params.road.speed}))
node.destroy_node()
rclpy.shutdown()
'''


@pytest.mark.ros
def test_a_node_declares_only_the_model_groups_it_reads(tmp_path):
    from susp_ros.apps.config_edit import update_params_file
    from susp_ros.model.params import load_params

    params = tmp_path / "params.yaml"
    params.write_text(default_config_path().read_text())
    q = [3.0, 2.0, 1.0, 1.0, 1.0]
    update_params_file(params, {"control.q": q, "road.speed": 7.5})
    assert list(load_params(params).control.q) == q != list(load_params().control.q)
    env = cli_env(ros_env(next_domain()))
    proc = subprocess.run([sys.executable, "-c", GROUPS, str(params)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got == {"declared": ["road", "sim", "strut", "vehicle"], "q": q, "speed": 7.5}
    # a model parameter of a group the node does not read is a -p it does not take: one line, exit 2
    refused = subprocess.run([sys.executable, "-m", "susp_ros.ros.nodes.road", "--ros-args", "--params-file",
                              str(params), "-p", "control.skyhook_gain:=1.0"], cwd=ROOT, env=env,
                             capture_output=True, text=True, timeout=60)
    lines = [line for line in refused.stderr.splitlines() if line.strip()]
    assert refused.returncode == 2 and len(lines) == 1, refused.stderr
    assert lines[0] == "error: -p control.skyhook_gain:=1.0: road has no parameter control.skyhook_gain"


def test_docs_list_the_model_groups_each_node_declares():
    from susp_ros.ros.runtime.parameters import model_groups_markdown_table

    text = (ROOT / "docs" / "ros.md").read_text(encoding="utf-8")
    block = text.split("<!-- model_groups:begin -->\n", 1)[1].split("<!-- model_groups:end -->", 1)[0]
    assert block == model_groups_markdown_table() + "\n", "run python scripts/update_readme.py"
    assert "| road | `vehicle.*`, `strut.*`, `road.*`, `sim.*` | none (read-only) |" in block  # no controller weights
