"""The DDS environment the docs tell a user to set keeps a plain rclpy node on loopback.

The Fast DDS 2.14 of the Jazzy wheels reads the profile from FASTRTPS_DEFAULT_PROFILES_FILE,
newer ones from FASTDDS_DEFAULT_PROFILES_FILE: every documented line and printed hint that sets
FASTDDS_DEFAULT_PROFILES_FILE sets FASTRTPS_DEFAULT_PROFILES_FILE too. The README's line for
``examples/skyhook_node.py`` (plain rclpy, no import of susp_ros) is run with exactly the
variables it assigns (plus PATH, HOME and LANG, which every shell has), and every UDP socket the
node opens must be bound to 127.0.0.1.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys

import pytest
from helpers import ROOT, next_domain, wait_for
from test_dds import Probe, _udp_sockets

from susp_ros.wire.conventions import DEFAULT_DOMAIN_ID

FASTDDS, FASTRTPS = "FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILE = ROOT / "config" / "fastdds_loopback.xml"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# Files whose printed hints or docstrings name the profile variables (not doc pages).
HINTS = [ROOT / "launch" / "suspension.launch.py", ROOT / "susp_ros" / "apps" / "run.py"]


def _doc_commands(path) -> list[str]:
    """Every shell line of ``path``'s code blocks, continuation lines joined."""
    text = path.read_text(encoding="utf-8")
    return [line for block in re.findall(r"```(?:bash|sh)?\n(.*?)```", text, re.S)
            for line in block.replace("\\\n", " ").splitlines()]


def test_every_documented_profile_line_sets_both_names():
    for path in DOCS:
        for line in _doc_commands(path):
            if FASTDDS in line:  # FASTRTPS alone is what the wheels read; FASTDDS alone is not
                assert FASTRTPS in line, f"{path.name}: {line.strip()}"
    for path in HINTS:
        lines = path.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            if FASTDDS in line:  # the other name within the same statement (two lines either side)
                near = "\n".join(lines[max(0, i - 2):i + 3])
                assert FASTRTPS in near, f"{path.relative_to(ROOT)}:{i + 1}: {line.strip()}"


def _readme_node_line() -> tuple[dict[str, str], list[str]]:
    """The README's line that starts the example node: (the variables it assigns, the argv after them)."""
    lines = [c for c in _doc_commands(ROOT / "README.md") if "examples/skyhook_node.py" in c]
    assert len(lines) == 1, lines
    words = shlex.split(lines[0].split(" #", 1)[0])
    assigned = {}
    while "=" in words[0]:
        key, value = words.pop(0).split("=", 1)
        assigned[key] = value
    return assigned, words


def test_readme_node_line_names_the_loopback_profile_under_both_names():
    assigned, argv = _readme_node_line()
    assert set(assigned) == {"ROS_DOMAIN_ID", FASTDDS, FASTRTPS}, assigned
    assert assigned["ROS_DOMAIN_ID"] == str(DEFAULT_DOMAIN_ID)  # where `run` puts the graph by default
    for key in (FASTDDS, FASTRTPS):
        assert assigned[key].replace("$PWD", str(ROOT)) == str(PROFILE), (key, assigned[key])
    assert argv[:2] == [".venv/bin/python", "examples/skyhook_node.py"], argv


@pytest.mark.ros
def test_readme_node_line_opens_loopback_sockets_only():
    """The example node with the README's environment (on a leased domain instead of 77): once a
    loopback probe on that domain sees it in the graph (its participant exists, so its sockets do),
    every UDP socket of its process is on 127.0.0.1."""
    assigned, argv = _readme_node_line()
    domain = next_domain()
    env = {k: os.environ[k] for k in ("PATH", "HOME", "LANG") if k in os.environ}
    env |= {k: v.replace("$PWD", str(ROOT)) for k, v in assigned.items()}
    env["ROS_DOMAIN_ID"] = str(domain)
    node = subprocess.Popen([sys.executable, *argv[1:]], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    probe = None
    try:
        probe = Probe("env_probe", domain)
        seen = wait_for(lambda: probe.sees({"skyhook_example"}) or node.poll() is not None, 60.0)
        assert seen and node.poll() is None, f"the node did not show up: exit {node.poll()}"
        sockets = _udp_sockets(node.pid)
        assert sockets, "the node holds no UDP socket"
        off = [s for s in sockets if not s.startswith("127.0.0.1:")]
        assert not off, f"the README's environment let the node bind {off}"
    finally:
        if probe is not None:
            probe.stop()
        node.kill()
        node.communicate(timeout=10)
