"""A recorded run back into the offline engine's columns (one row per control period).

Rows are matched by header stamp (sim time t_k), so the columns line up with
``python -m susp_ros.sim`` for the same scenario and controller. No rclpy: the
messages come decoded from the bag reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..ros import topics as tp
from .reader import Bag, BagError, read_bag


def _stamp(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _by_stamp(bag: Bag, topic: str) -> dict[int, object]:
    if topic not in bag.topics:
        raise BagError(f"{bag.path}: topic {topic} not recorded")
    return {_stamp(m.msg): m.msg for m in bag[topic]}


def run_info(bag: Bag) -> dict[str, str]:
    """The run's custom_data (scenario, controller, mode, duration) from metadata.yaml."""
    info = bag.metadata.get("custom_data") or {}
    return {str(k): str(v) for k, v in info.items()}


def bag_columns(bag: Bag | str | Path) -> dict[str, np.ndarray]:
    """Columns t, state, ddz_b, ddtheta, s_l, s_r, z_lr, z_rr, area_l, area_r, p_l, p_r, f_l, f_r,
    u1, u2, fallback for every period that has a state and an applied command.

    Raises
    ------
    BagError
        A topic of the graph is missing, or no period is complete.
    """
    if not isinstance(bag, Bag):
        bag = read_bag(bag)
    states = _by_stamp(bag, tp.JOINT_STATES.name)
    accel = _by_stamp(bag, tp.BODY_ACCEL.name)
    struts = _by_stamp(bag, tp.STRUTS.name)
    applied = _by_stamp(bag, tp.ORIFICE_APPLIED.name)
    road = _by_stamp(bag, tp.ROAD.name)
    p_left = _by_stamp(bag, tp.ACCUMULATOR_LEFT.name)
    p_right = _by_stamp(bag, tp.ACCUMULATOR_RIGHT.name)
    stamps = sorted(s for s in states if s in applied and s in accel and s in struts)
    if not stamps:
        raise BagError(f"{bag.path}: no complete control period recorded")
    rows = []
    for s in stamps:
        js, ac, st, ap = states[s], accel[s], struts[s], applied[s]
        idx = {name: i for i, name in enumerate(js.name)}
        x = []
        for joint in tp.JOINT_NAMES:
            i = idx[joint]
            x += [js.position[i], js.velocity[i]]
        rd = road.get(s)
        zl, zr = (rd.poses[0].position.z, rd.poses[1].position.z) if rd is not None else (np.nan, np.nan)
        rows.append(
            [s / 1e9, *x, ac.accel.linear.z, ac.accel.angular.x, st.position[0], st.position[1], zl, zr,
             ap.position[0], ap.position[1], p_left[s].fluid_pressure if s in p_left else np.nan,
             p_right[s].fluid_pressure if s in p_right else np.nan, st.effort[0], st.effort[1],
             ap.effort[0], ap.effort[1]]
        )  # fmt: skip
    names = (
        "t", "z_lw", "dz_lw", "z_rw", "dz_rw", "z_b", "dz_b", "theta", "dtheta", "ddz_b", "ddtheta",
        "s_l", "s_r", "z_lr", "z_rr", "area_l", "area_r", "p_l", "p_r", "f_l", "f_r", "u1", "u2",
    )  # fmt: skip
    data = np.asarray(rows, dtype=float)
    cols = {n: data[:, i] for i, n in enumerate(names)}
    cols["fallback"] = np.zeros(len(stamps))
    return cols
