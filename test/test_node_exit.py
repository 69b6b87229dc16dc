"""A node that is signalled while it finishes keeps its exit status (node_main.run_nodes).

Launch sends SIGINT to every node when the launch ends, also to one that is closing (the plant
waiting for acknowledgements, the recorder writing its summary) or already exiting: that must
not turn a clean end into "process has died [... exit code -2]".
"""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest
from helpers import ROOT, cli_env, next_domain

from susp_ros.ros.runtime.env import ros_env

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

# A node that finishes its run at once; its close() and the interpreter's exit each take a while
# (as a plant's acknowledgement wait and DDS's teardown do) and say when they start.
NODE = '''
import sys, time
from susp_ros.ros.runtime.node import SuspNode
from susp_ros.ros.runtime.node_main import run_node

class Finishing(SuspNode):
    def __init__(self):
        super().__init__("finishing")
        self.create_timer(0.01, self.finish)

    def close(self):
        print("closing", flush=True)
        time.sleep(1.0)
        print("closed", flush=True)

class SlowExit:
    def __del__(self):
        print("exiting", flush=True)
        time.sleep(1.0)

slow_exit = SlowExit()
raise SystemExit(run_node(Finishing, sys.argv))
'''


def test_sigint_while_closing_and_while_exiting_keeps_exit_status_0(tmp_path):
    script = tmp_path / "finishing_node.py"
    script.write_text(NODE)
    proc = subprocess.Popen([sys.executable, str(script)], cwd=ROOT, env=cli_env(ros_env(next_domain())),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    try:
        for line in proc.stdout:
            seen.append(line.strip())
            if seen[-1] in ("closing", "exiting"):  # during close(), then during the interpreter's exit
                proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0, (seen, proc.stderr.read())
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert seen == ["closing", "closed", "exiting"]
