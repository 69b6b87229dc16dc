"""The player's topic selection, start offset, loop and pause/resume, against the bag it plays."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import cli_env, next_domain, run_cli

from susp_ros.apps.run import node_command
from susp_ros.bag.reader import read_bag
from susp_ros.errors import InputError
from susp_ros.model.params import default_config_path
from susp_ros.ros.runtime.env import ros_env
from susp_ros.wire import topics as tp

PROBE = Path(__file__).with_name("player_probe.py")


def _bag(tmp_path: Path, duration: float) -> Path:
    bag = tmp_path / "source"
    proc = run_cli("susp_ros.run", "--scenario", "same_time", "--controller", "passive", "--bag", str(bag),
                   "--duration", str(duration), "--domain-id", str(next_domain()), timeout=300)
    assert proc.returncode == 0, proc.stderr
    return bag


def _recorded(bag: Path) -> list[tuple[str, int, str]]:
    """(topic, log time, data hex) of every message, in log-time order (read here with mcap)."""
    from mcap.reader import make_reader

    out = []
    for path in read_bag(bag).files:
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                out.append((channel.topic, message.log_time, bytes(message.data).hex()))
    return out


def _play(tmp_path: Path, bag: Path, player: dict, topics: list[str], steps: str, stop_player: bool = False):
    """Start the probe (subscribing to ``topics``, running ``steps``), then the player; its result."""
    env = cli_env(ros_env(next_domain()))
    out = tmp_path / "probe.json"
    probe = subprocess.Popen([sys.executable, str(PROBE), str(out), ",".join(topics), steps], env=env)
    play = subprocess.Popen(
        node_command("player", default_config_path(), {"bag": str(bag), "min_subscribers": 1, **player}),
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        assert probe.wait(timeout=240) == 0
        if stop_player:
            play.send_signal(signal.SIGINT)
        _, err = play.communicate(timeout=60)
    finally:
        for p in (probe, play):
            if p.poll() is None:
                p.kill()
                p.wait()
    return play.returncode, err, json.loads(out.read_text())


@pytest.mark.ros
def test_selected_topics_from_an_offset_are_the_bags_messages_after_it(tmp_path):
    bag = _bag(tmp_path, 0.3)
    recorded = _recorded(bag)
    first = recorded[0][1]
    clock_logs = [log for topic, log, _ in recorded if topic == tp.CLOCK.name]
    offset = round((clock_logs[len(clock_logs) // 2] - first) / 1e9, 3)  # half-way through the run
    start = first + round(offset * 1e9)
    chosen = [tp.CLOCK.name, tp.JOINT_STATES.name, tp.CONFIG.name]
    expected = {t: [d for topic, log, d in recorded if topic == t and log >= start] for t in chosen}
    assert 0 < len(expected[tp.CLOCK.name]) < len(clock_logs)  # the offset cut something
    # the latched configuration reports: those from before the offset first, so all of them
    expected[tp.CONFIG.name] = [d for topic, _, d in recorded if topic == tp.CONFIG.name]
    assert any(topic == tp.CONFIG.name and log < start for topic, log, _ in recorded)  # some from before it
    n = sum(len(v) for v in expected.values())
    code, err, got = _play(tmp_path, bag, {"rate": 0.0, "topics": ",".join(chosen), "start_offset": offset},
                           chosen, f"count:{n},idle:1.0")
    assert code == 0, err
    assert got["messages"] == expected
    assert f"played {n} messages" in err


@pytest.mark.ros
def test_paused_player_sends_nothing_until_resumed_and_loops_the_bag(tmp_path):
    bag = _bag(tmp_path, 0.1)
    clock = [d for topic, _, d in _recorded(bag) if topic == tp.CLOCK.name]
    n = len(clock)
    steps = f"idle:2.0,mark,resume,count:{3 * n},pause,idle:1.0,mark,idle:1.0,mark"
    code, err, got = _play(tmp_path, bag, {"rate": 0.0, "topics": tp.CLOCK.name, "loop": True,
                                           "start_paused": True}, [tp.CLOCK.name], steps, stop_player=True)
    assert code == 0, err
    received = got["messages"][tp.CLOCK.name]
    assert got["marks"][0] == 0  # paused from the start: nothing before ~/resume
    assert got["responses"] == [[True, "playing"], [True, "paused"]]
    assert got["marks"][1] == got["marks"][2] >= 3 * n  # paused again: nothing more
    passes = len(received) // n
    assert passes >= 3 and received[: passes * n] == clock * passes  # the bag again and again, in order


def test_topic_selection_names_a_topic_the_bag_lacks():
    from susp_ros.ros.nodes.player import selected_topics

    bag = {"/clock": "rosgraph_msgs/msg/Clock", "/x": "std_msgs/msg/Empty"}
    assert selected_topics("", bag) == bag
    assert selected_topics(" /x ", bag) == {"/x": "std_msgs/msg/Empty"}
    with pytest.raises(InputError, match=r"topics: /y is not in the bag \(it holds /clock, /x\)"):
        selected_topics("/x,/y", bag)
