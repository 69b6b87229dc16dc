"""config/foxglove_layout.json names only topics of the topic table and fields their messages have.

Every plot path is evaluated on a message the nodes' own builders make from known, distinct values:
the path must exist in the message type, and the plotted quantities must be exactly body
displacement, roll, the two body accelerations and the two applied orifice areas.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from helpers import ROOT

pytest.importorskip("rclpy")

from susp_ros.ros.runtime import convert as cv  # noqa: E402
from susp_ros.ros.runtime.topics import message_class  # noqa: E402
from susp_ros.wire import topics as tp  # noqa: E402

LAYOUT = ROOT / "config" / "foxglove_layout.json"
X = np.array([0.011, 0.012, 0.013, 0.014, 0.015, 0.016, 0.017, 0.018])  # a state of distinct values
ACCEL = (1.5, 2.5)
AREAS = (3.1e-6, 4.2e-5)
SAMPLES = {
    tp.JOINT_STATES.name: cv.state_to_joint_state(0, X, (1.0, 2.0, 3.0, 4.0)),
    tp.BODY_ODOM.name: cv.odometry_msg(0, X),
    tp.BODY_ACCEL.name: cv.accel_msg(0, *ACCEL),
    tp.ORIFICE_APPLIED.name: cv.orifice_msg(0, AREAS, (0.1, 0.2), (5.0, 6.0)),
}
#: What the layout must plot, as the values the paths give on SAMPLES.
PLOTTED = {"z_b": X[4], "theta": X[6], "ddz_b": ACCEL[0], "ddtheta": ACCEL[1], "area_l": AREAS[0], "area_r": AREAS[1]}
_STEP = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _layout() -> dict:
    return json.loads(LAYOUT.read_text())


def _panels(tree) -> list[str]:
    return [tree] if isinstance(tree, str) else _panels(tree["first"]) + _panels(tree["second"])


def _split(path: str) -> tuple[str, str]:
    """(topic, field path) of a Foxglove message path: the longest topic of the table it starts with."""
    topics = [name for name in tp.BY_NAME if path.startswith(name) and path[len(name) : len(name) + 1] in (".", "")]
    assert topics, f"{path}: names no topic of the topic table"
    topic = max(topics, key=len)
    return topic, path[len(topic) :]


def _evaluate(msg, fields: str):
    """The value a field path (``.a.b[2]``) gives on ``msg``; AttributeError/IndexError when it does not exist."""
    steps = _STEP.findall(fields)
    assert "".join(f".{a}" if a else f"[{i}]" for a, i in steps) == fields, f"{fields}: not a plain field path"
    value = msg
    for attr, index in steps:
        if attr:
            assert attr in type(value).get_fields_and_field_types(), f"{type(value).__name__} has no field {attr}"
            value = getattr(value, attr)
        else:
            value = value[int(index)]
    return value


def test_the_panels_of_the_tree_are_the_configured_ones():
    layout = _layout()
    assert sorted(_panels(layout["layout"])) == sorted(layout["configById"])


def test_the_3d_panel_shows_the_markers_in_frame_road():
    (three_d,) = [c for pid, c in _layout()["configById"].items() if pid.startswith("3D!")]
    assert three_d["followTf"] == tp.FRAME_ROAD
    assert set(three_d["topics"]) <= set(tp.BY_NAME)
    assert three_d["topics"][tp.MARKERS.name]["visible"] is True
    assert message_class(tp.MARKERS.type).__name__ == "MarkerArray"


def test_every_plot_path_exists_and_the_plots_are_the_quantities_named():
    values = []
    for pid, config in _layout()["configById"].items():
        if not pid.startswith("Plot!"):
            continue
        for entry in config["paths"]:
            topic, fields = _split(entry["value"])
            assert topic in SAMPLES, f"{entry['value']}: no sample message of {topic} in this test"
            msg = SAMPLES[topic]
            assert type(msg).__name__ == tp.BY_NAME[topic].type.rsplit("/", 1)[1]
            if entry.get("timestampMethod") == "headerStamp":
                assert "header" in type(msg).get_fields_and_field_types(), entry
            value = _evaluate(msg, fields)
            assert isinstance(value, float), (entry["value"], value)
            values.append(value)
    assert sorted(values) == sorted(PLOTTED.values())  # each quantity once, nothing else
