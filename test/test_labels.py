"""A bag's label says what the bag holds: bag.labels.bag_label, as the recorder and --recover write it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from susp_ros.apps.report import main
from susp_ros.bag.labels import StateStamps, bag_label, header_stamp_ns, interrupted_status, seconds_text
from susp_ros.bag.reader import read_bag
from susp_ros.bag.recover import recover_bag
from susp_ros.ros.runtime import cdr
from susp_ros.wire import topics as tp

RESOURCES = Path(__file__).with_name("resources")
EXPECTED = json.loads((RESOURCES / "frozen_bag.json").read_text())
REPORTS = {"plant": {"mode": "lockstep", "duration": "2", "control_rate": "1000", "topology": "connected"},
           "road": {"scenario": "same_time"}, "controller": {"controller_type": "passive"}}


def test_the_stamp_of_a_serialized_state_is_read_without_decoding():
    for ns in (0, 1_000_000, 5_660_000_000, 123_456_789_012):
        assert header_stamp_ns(cdr.joint_states(ns, np.arange(8.0), (0.0, 0.0, 0.0, 0.0))) == ns
    with pytest.raises(ValueError, match="too short"):
        header_stamp_ns(b"\x00\x01\x00\x00")
    assert seconds_text(5_660_000_000) == "5.66" and seconds_text(0) == "0" and seconds_text(2_000_000_000) == "2"


def test_the_label_is_what_was_recorded_not_what_was_asked():
    stamps = StateStamps()
    for k in [*range(0, 5661), 17, 18]:  # 5.66 s of a 1 kHz state, two of its stamps seen twice
        stamps.add_cdr(cdr.joint_states(k * 1_000_000, np.zeros(8), (0.0, 0.0, 0.0, 0.0)))
    given = {"duration": "30", "status": "complete", "periods": "30001", "operator": "me"}
    label, notes = bag_label(REPORTS, given, stamps, interrupted_status(stamps.last_ns))
    assert label == {"operator": "me", "scenario": "same_time", "controller": "passive", "mode": "lockstep",
                     "duration_requested": "2", "control_rate": "1000", "topology": "connected",
                     "periods": "5661", "first_stamp": "0", "last_stamp": "5.66", "recorded_s": "5.66",
                     "duplicate_stamps": "2", "status": "interrupted at t=5.66"}
    assert any("status='complete'" in n and "replaced" in n for n in notes)
    assert any("duration_requested='30' disagrees" in n for n in notes)  # the plant ran 2 s
    assert bag_label(REPORTS, None, StateStamps(), interrupted_status(None))[0]["status"] == \
        "interrupted at t=none (no state recorded)"


@pytest.mark.parametrize("metadata_kept", [False, True])
def test_recover_writes_what_it_recovered(tmp_path, capsys, metadata_kept):
    """The frozen bag cut inside its middle chunk: --recover labels it from the states it recovered (the
    complete chunks' joint_states), the chunk it found torn, and keeps what ran."""
    bag = tmp_path / "cut"
    shutil.copytree(RESOURCES / "frozen_bag_truncated", bag)
    if metadata_kept:
        shutil.copy(RESOURCES / "frozen_bag" / "metadata.yaml", bag / "metadata.yaml")
    recover_bag(bag)
    label = read_bag(bag).metadata["custom_data"]
    states = EXPECTED["truncated"]["counts"][tp.JOINT_STATES.name]
    last = seconds_text((states - 1) * 1_000_000)  # the frozen run: 1 kHz from t = 0
    assert label["status"] == "recovered, 1 chunk lost"
    assert (label["periods"], label["first_stamp"], label["last_stamp"], label["recorded_s"]) == (
        str(states), "0", last, last)
    rec = EXPECTED["recorded"]
    assert (label["scenario"], label["controller"], label["mode"]) == (rec["scenario"], rec["controller"], rec["mode"])
    assert label["duration_requested"] == f"{rec['duration_s']:g}" and "duration" not in label
    capsys.readouterr()
    with pytest.raises(SystemExit) as done:
        main([str(bag), "--out", str(tmp_path / "r")])
    assert done.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "status 'recovered, 1 chunk lost', not 'complete'" in err
    assert f"the state ends at t={last} s of the {rec['duration_s']:g} s requested" in err


def test_a_recovered_label_says_the_chunks_and_the_sim_time_lost():
    stamps = StateStamps()
    for k in [*range(0, 10), *range(15, 20)]:  # 1 ms periods: 10..14 lost, and the end after 19
        stamps.add(k * 1_000_000)
    assert stamps.missing(1_000_000, 25_000_000) == [(10_000_000, 14_000_000), (20_000_000, 25_000_000)]
    label = {"control_rate": "1000", "duration_requested": "0.025", "lost_chunks": "from an older label"}
    data, notes = bag_label(None, label, stamps, "recovered, 1 chunk lost", ["chunk 3 (byte 100, ...)"])
    assert data["lost_chunks"] == "chunk 3 (byte 100, ...)"
    assert data["lost_sim_time"] == "0.01-0.014 s; 0.02-0.025 s"
    assert any("lost_chunks" in n for n in notes)
    complete, _ = bag_label(None, label, stamps, "complete")
    assert "lost_chunks" not in complete and "lost_sim_time" not in complete
