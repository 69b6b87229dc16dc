"""A recorded run back into the offline engine's columns (one row per control period).

Rows are matched by header stamp (sim time t_k), so the columns line up with
``python -m susp_ros.sim`` for the same scenario and controller. No rclpy: the
messages come decoded from the bag reader.

From a bag to a table: :func:`read_frame` (a ``pandas.DataFrame``, one row per recorded plant
state, the columns of ``sim --csv`` plus the commanded areas), :func:`export_columns` (the same
as numpy arrays), :func:`topic_frame` (any topics as a long table: one row per numeric field
of each message). ``python -m susp_ros.bags export`` writes them as CSV or Parquet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from susp_ros.bag.labels import recorded_label
from susp_ros.bag.reader import Bag, BagError, read_bag
from susp_ros.model.layout import COMMAND_COLUMNS, ROW_COLUMNS, SIM_CSV_COLUMNS, STATE_NAMES
from susp_ros.wire import topics as tp
from susp_ros.wire.conventions import FOREIGN_KEY
from susp_ros.wire.decode import road_from_msg, stamp_ns

if TYPE_CHECKING:
    import pandas as pd


def run_info(bag: Bag) -> dict[str, str]:
    """The run's custom_data (scenario, controller, mode, duration) from metadata.yaml."""
    info = bag.metadata.get("custom_data") or {}
    return {str(k): str(v) for k, v in info.items()}


def _state_values(js) -> list[float]:
    idx = {name: i for i, name in enumerate(js.name)}
    out = []
    for joint in tp.JOINT_NAMES:
        i = idx[joint]
        out += [js.position[i], js.velocity[i]]
    return out


def _applied_values(m) -> list[float]:
    fallback = 1.0 if m.header.frame_id == tp.FRAME_PASSIVE_FALLBACK else 0.0  # the plant's own flag
    return [m.position[0], m.position[1], m.effort[0], m.effort[1], fallback]


# Per topic: the row columns (:data:`ROW_COLUMNS` names) one message gives, and the floats it gives
# for them, in that order (the message itself is not kept). A period without one of the _REQUIRED
# topics is left out; the others' missing values (and the road's) are NaN.
_FIELDS = {
    tp.JOINT_STATES.name: (STATE_NAMES, _state_values),
    tp.BODY_ACCEL.name: (("ddz_b", "ddtheta"), lambda m: [m.accel.linear.z, m.accel.angular.x]),
    tp.STRUTS.name: (("s_l", "s_r", "ds_l", "ds_r", "f_l", "f_r"), lambda m: [
        m.position[0], m.position[1], m.velocity[0], m.velocity[1], m.effort[0], m.effort[1]]),
    tp.ORIFICE_APPLIED.name: (("area_l", "area_r", "u1", "u2", "fallback"), _applied_values),
    tp.ACCUMULATOR_LEFT.name: (("p_l",), lambda m: [m.fluid_pressure]),
    tp.ACCUMULATOR_RIGHT.name: (("p_r",), lambda m: [m.fluid_pressure]),
}
_ROAD_FIELDS = ("z_lr", "z_rr")
_COMMAND_FIELDS = COMMAND_COLUMNS  # the controller's commanded areas [m^2] (before clamping)
#: The columns of :func:`export_columns` / :func:`read_frame`: ``sim --csv``'s, then the commanded areas.
EXPORT_COLUMNS = SIM_CSV_COLUMNS
_REQUIRED = (tp.JOINT_STATES.name, tp.BODY_ACCEL.name, tp.STRUTS.name, tp.ORIFICE_APPLIED.name)


class Columns(dict):
    """Row columns by name (numpy arrays), with the time each one was recorded at.

    A lock-step bag holds every quantity in every period: one time base, ``self["t"]``. A realtime
    bag holds the state every period and the other views at the plant's telemetry rate: each of
    those columns has its own times in :attr:`times` (:meth:`time_of`).
    """

    def __init__(self, *args, times: dict[str, np.ndarray] | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.times: dict[str, np.ndarray] = dict(times or {})

    def time_of(self, name: str) -> np.ndarray:
        """The times [s] of column ``name``'s samples."""
        return self.times.get(name, self["t"])


@dataclass
class RecordedSeries:
    """What a bag's per-period topics hold, read in one pass: per topic, the values of each stamp
    (:data:`_FIELDS` order); the state's stamps as they came, duplicates included; the road samples."""

    path: Path
    values: dict[str, dict[int, list[float]]]
    state_stamps: list[int]
    road: dict[int, list[float]]
    commands: dict[int, list[float]] = field(default_factory=dict)  # read only when asked

    def stamps(self, topic: str) -> np.ndarray:
        """The distinct stamps [ns] of ``topic``, sorted."""
        return np.array(sorted(self.values[topic]), dtype=np.int64)

    def block(self, topic: str, stamps: np.ndarray) -> dict[str, np.ndarray]:
        """``topic``'s columns at ``stamps`` (NaN where it has no value)."""
        if topic == tp.ROAD.name:
            names, got = _ROAD_FIELDS, self.road
        elif topic == tp.ORIFICE_COMMAND.name:
            names, got = _COMMAND_FIELDS, self.commands
        else:
            names, got = _FIELDS[topic][0], self.values[topic]
        missing = [math.nan] * len(names)
        block = np.array([got.get(int(s), missing) for s in stamps], dtype=float).reshape(len(stamps), len(names))
        return dict(zip(names, block.T, strict=True))

    def every_period(self) -> bool:
        """Whether the views were recorded at the state's rate (a lock-step bag, or realtime at
        telemetry_rate 0): each one's median spacing is the state's. A bag cut short may lack
        the views of its last period and still be one."""
        spacing = {topic: np.median(np.diff(self.stamps(topic))) if len(self.values[topic]) > 1 else None
                   for topic in _REQUIRED}
        return len(set(spacing.values())) == 1

    def columns(self) -> Columns:
        """The row columns of every period that has each _REQUIRED topic (:func:`bag_columns`)."""
        stamps = sorted(set.intersection(*(set(self.values[topic]) for topic in _REQUIRED)))
        if not stamps:
            raise BagError(f"{self.path}: no complete control period recorded")
        arr = np.array(stamps, dtype=np.int64)
        cols = {"t": arr / 1e9}
        for topic in (*_FIELDS, tp.ROAD.name):
            cols.update(self.block(topic, arr))
        return Columns({name: cols[name] for name in ROW_COLUMNS if name in cols})

    def columns_at_their_rates(self) -> Columns:
        """The state and the road at every state stamp, every other view at the stamps it was
        recorded at (its own times in :attr:`Columns.times`)."""
        state = self.stamps(tp.JOINT_STATES.name)
        if not state.size:
            raise BagError(f"{self.path}: no state recorded ({tp.JOINT_STATES.name})")
        cols = {"t": state / 1e9, **self.block(tp.JOINT_STATES.name, state), **self.block(tp.ROAD.name, state)}
        times = {}
        for topic in _FIELDS:
            if topic == tp.JOINT_STATES.name:
                continue
            at = self.stamps(topic)
            for name, values in self.block(topic, at).items():
                cols[name], times[name] = values, at / 1e9
        return Columns({name: cols[name] for name in ROW_COLUMNS if name in cols}, times=times)


def read_series(bag: Bag | str | Path, *, commands: bool = False) -> RecordedSeries:
    """One pass over a bag's per-period topics (:class:`RecordedSeries`); ``commands``: also the
    orifice commands (by the stamp of the state they answer; a stamp answered with two different
    commands, as when a foreign publisher sent on the command topic too, has NaN areas).

    Raises
    ------
    BagError
        A topic of the graph is missing, or a road message is malformed.
    """
    if not isinstance(bag, Bag):
        bag = read_bag(bag)
    topics = (*_FIELDS, tp.ROAD.name)
    for topic in topics:
        if topic not in bag.topics:
            raise BagError(f"{bag.path}: topic {topic} not recorded")
    values: dict[str, dict[int, list[float]]] = {topic: {} for topic in _FIELDS}
    road: dict[int, list[float]] = {}
    state_stamps: list[int] = []
    commanded: dict[int, list[float]] = {}
    if commands and tp.ORIFICE_COMMAND.name in bag.topics:
        topics = (*topics, tp.ORIFICE_COMMAND.name)
    ambiguous: set[int] = set()
    for m in bag.messages(topics):
        if m.topic == tp.ORIFICE_COMMAND.name:
            areas = [float(a) for a in m.msg.position[:2]]
            areas += [math.nan] * (2 - len(areas))
            ns = stamp_ns(m.msg)
            if ns in commanded and commanded[ns] != areas:
                ambiguous.add(ns)
            commanded[ns] = areas
        elif m.topic == tp.ROAD.name:  # a preview: the samples of several periods
            try:
                samples = road_from_msg(m.msg)
            except ValueError as exc:
                raise BagError(f"{bag.path}: {exc}") from None
            road.update((ns, list(heights)) for ns, heights in samples)
        else:
            ns = stamp_ns(m.msg)
            values[m.topic][ns] = _FIELDS[m.topic][1](m.msg)
            if m.topic == tp.JOINT_STATES.name:
                state_stamps.append(ns)
    for ns in ambiguous:  # two publishers answered one state (a foreign one among them): not the controller's alone
        commanded[ns] = [math.nan, math.nan]
    return RecordedSeries(path=bag.path, values=values, state_stamps=state_stamps, road=road, commands=commanded)


def bag_columns(bag: Bag | str | Path) -> dict[str, np.ndarray]:
    """The row columns (:data:`ROW_COLUMNS`, in that order) a recorded run holds: t, the state,
    ddz_b, ddtheta, s_l, s_r, ds_l, ds_r, p_l, p_r, f_l, f_r, z_lr, z_rr, area_l, area_r, u1, u2
    and fallback, for every period that has a state and an applied command.

    One pass over the bag, keeping only the numbers a row needs (a 10-minute run holds
    millions of messages). Road heights or pressures a period lacks are NaN.

    Raises
    ------
    BagError
        A topic of the graph is missing, or no period is complete.
    """
    return read_series(bag).columns()


def export_columns(bag: Bag | str | Path, *, allow_foreign: bool = False) -> dict[str, np.ndarray]:
    """:data:`EXPORT_COLUMNS` at every recorded plant state (its distinct stamps, sorted): ``sim --csv``'s
    columns as the bag holds them (NaN where a view or the road was not recorded at that state: a
    realtime bag's views at their telemetry rate) and the areas its controller commanded.

    A bag whose label names foreign publishers on the command topic (their commands were recorded
    beside the controller's, the plant did not apply them) is refused unless ``allow_foreign``; then
    the commanded areas of a state answered by two different commands are NaN.

    Raises
    ------
    BagError
        A topic of the graph is missing, no state is recorded, or foreign publishers without
        ``allow_foreign``.
    """
    if not isinstance(bag, Bag):
        bag = read_bag(bag)
    foreign = recorded_label(bag).get(FOREIGN_KEY)
    if foreign and not allow_foreign:
        raise BagError(f"{bag.path}: foreign publisher(s) {foreign} on {tp.ORIFICE_COMMAND.name} during the run, "
                       "besides its controller (their commands are in the bag; the plant did not apply them): "
                       "allow_foreign (--allow-foreign) exports it anyway")
    series = read_series(bag, commands=True)
    stamps = series.stamps(tp.JOINT_STATES.name)
    if not stamps.size:
        raise BagError(f"{series.path}: no state recorded ({tp.JOINT_STATES.name})")
    cols = {"t": stamps / 1e9}
    for topic in (*_FIELDS, tp.ROAD.name, tp.ORIFICE_COMMAND.name):
        cols.update(series.block(topic, stamps))
    return {name: cols[name] for name in EXPORT_COLUMNS}


def read_frame(path: Bag | str | Path, *, allow_foreign: bool = False) -> pd.DataFrame:
    """A recorded run as a ``pandas.DataFrame``: one row per recorded plant state, the columns
    :data:`EXPORT_COLUMNS` (``t`` [s] of sim time, the state, ``sim --csv``'s other columns, the
    commanded areas); see :func:`export_columns` (and its ``allow_foreign``). The bag is verified as
    it is read."""
    import pandas as pd

    return pd.DataFrame(export_columns(path, allow_foreign=allow_foreign))


def _numbers(value, prefix: str):
    """(field path, number) of every numeric leaf of a decoded message."""
    if isinstance(value, bool):
        yield prefix, float(value)
    elif isinstance(value, (int, float)):
        yield prefix, float(value)
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _numbers(item, f"{prefix}[{i}]")
    elif hasattr(value, "__slots__"):
        for name in value.__slots__:
            yield from _numbers(getattr(value, name), f"{prefix}.{name}" if prefix else name)


def topic_frame(bag: Bag | str | Path, topics: list[str]) -> pd.DataFrame:
    """The messages of ``topics`` as one long ``pandas.DataFrame``: a row per numeric field of each
    message (columns topic, log_time_ns, sequence, field, value; strings are left out).

    Raises
    ------
    BagError
        A topic the bag does not hold.
    """
    import pandas as pd

    if not isinstance(bag, Bag):
        bag = read_bag(bag)
    unknown = [t for t in topics if t not in bag.topics]
    if unknown:
        raise BagError(f"{bag.path}: no topic {', '.join(unknown)} (it holds {', '.join(bag.topics)})")
    rows = [(m.topic, m.log_time_ns, m.sequence, name, value)
            for m in bag.messages(topics) for name, value in _numbers(m.msg, "")]
    return pd.DataFrame(rows, columns=["topic", "log_time_ns", "sequence", "field", "value"])
