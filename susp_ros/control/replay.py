"""Replay: a law that plays a given sequence of commanded orifice areas, one per control period.

``python -m susp_ros.sim --commands FILE`` drives the plant with it instead of a feedback law, and
``python -m susp_ros.bound`` replays its optimal sequence through it, so an open-loop sequence
runs through the same engine, stepper and metrics as every law.

The commands file is a CSV (header line) or a Parquet file with the columns ``t, area_l,
area_r``: t_k = k / ``sim.control_rate`` [s] from 0, one row per control period, and the
commanded areas [m^2] for [t_k, t_k+1), each inside [``valve.orifice_area_min``,
``valve.orifice_area_max``]. A run of n periods takes n or n + 1 rows (the row of t_n, the last
one, records outputs only: without it the last command is repeated there). With a valve time
constant the applied areas follow these commands with the lag, as they follow a law's.

The law keeps the period index itself: its k-th call of :meth:`ReplayController.command` answers
period k (every closed loop asks once per period, :mod:`susp_ros.engine.stepper`); :meth:`reset`
starts again from period 0. It has no compiled kernel, so runs take the Python loop.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from susp_ros.control.base import Command, Controller
from susp_ros.errors import InputError
from susp_ros.model.params import Params
from susp_ros.model.plant import Plant

__all__ = ["COMMAND_COLUMNS", "ReplayController", "check_commands", "commands_csv", "read_commands"]

#: The columns of a commands file, in this order.
COMMAND_COLUMNS = ("t", "area_l", "area_r")


def commands_csv(times: np.ndarray, areas: np.ndarray) -> str:
    """The CSV text of a command sequence: :data:`COMMAND_COLUMNS`, one row per control period
    (``areas`` (n, 2) [m^2]), every value as Python's repr (read back exactly)."""
    lines = [",".join(COMMAND_COLUMNS)]
    lines += [f"{t!r},{a_l!r},{a_r!r}" for t, (a_l, a_r) in zip(np.asarray(times).tolist(),
                                                               np.asarray(areas).tolist(), strict=True)]
    return "\n".join(lines) + "\n"


def read_commands(path: str | os.PathLike, option: str = "--commands") -> dict[str, np.ndarray]:
    """The columns :data:`COMMAND_COLUMNS` of a CSV (header line) or Parquet (``.parquet``, ``.pq``)
    file as float64 arrays; InputError naming ``option`` and the file for one that cannot be read or
    lacks a column."""
    p = Path(path)
    what = f"{option} {p}"
    if not p.is_file():
        raise InputError(f"{what}: no such file")
    if p.suffix.lower() in (".parquet", ".pq"):
        try:
            import pyarrow.parquet as pq

            table = pq.read_table(p)
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a bad file
            raise InputError(f"{what}: not a readable Parquet file ({exc})") from None
        names = table.column_names
        missing = [c for c in COMMAND_COLUMNS if c not in names]
        if missing:
            raise InputError(f"{what}: lacks the column(s) {', '.join(missing)} (needs {', '.join(COMMAND_COLUMNS)})")
        try:
            return {c: np.asarray(table.column(c).to_numpy(), dtype=np.float64) for c in COMMAND_COLUMNS}
        except (TypeError, ValueError) as exc:
            raise InputError(f"{what}: a column is not numeric ({exc})") from None
    try:
        with open(p, encoding="utf-8") as f:
            header = f.readline()
            names = [n.strip() for n in header.strip().split(",")]
            missing = [c for c in COMMAND_COLUMNS if c not in names]
            if missing:
                raise InputError(
                    f"{what}: the header lacks the column(s) {', '.join(missing)} (needs {', '.join(COMMAND_COLUMNS)})"
                )
            data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
    except UnicodeDecodeError:
        raise InputError(f"{what}: not a text CSV file (a Parquet file must end in .parquet)") from None
    except ValueError as exc:
        raise InputError(f"{what}: a row is not {len(names)} numbers ({exc})") from None
    if data.size and data.shape[1] != len(names):
        raise InputError(f"{what}: rows of {data.shape[1]} numbers under a header of {len(names)}")
    if data.size == 0:
        return {c: np.empty(0) for c in COMMAND_COLUMNS}
    return {c: data[:, names.index(c)].copy() for c in COMMAND_COLUMNS}


def check_commands(
    columns: dict[str, np.ndarray], params: Params, n_periods: int, what: str = "--commands"
) -> np.ndarray:
    """The (n_periods + 1, 2) commanded areas of a run of ``n_periods`` periods, checked.

    The rules (InputError naming ``what`` and the first row that breaks one): n_periods or
    n_periods + 1 rows; every value finite; t_k = k / control_rate within 1e-6 of a period;
    areas inside [A_min, A_max] (within 1e-12 relative, then clipped onto the box). With
    n_periods rows the last command is repeated on the last row (outputs only).
    """
    t = np.asarray(columns["t"], dtype=np.float64)
    areas = np.column_stack([np.asarray(columns["area_l"], float), np.asarray(columns["area_r"], float)])
    n = t.shape[0]
    if n not in (n_periods, n_periods + 1):
        raise InputError(
            f"{what}: {n} rows for a run of {n_periods} control periods (needs {n_periods} or {n_periods + 1})"
        )
    if n == 0:
        raise InputError(f"{what}: no rows")
    bad = np.flatnonzero(~(np.isfinite(t) & np.all(np.isfinite(areas), axis=1)))
    if bad.size:
        raise InputError(f"{what}: row {int(bad[0]) + 1} is not finite")
    period = params.control_period_s
    off = np.flatnonzero(np.abs(t - np.arange(n) * period) > 1e-6 * period)
    if off.size:
        k = int(off[0])
        raise InputError(
            f"{what}: row {k + 1} has t = {t[k]!r}, must be {k * period!r} (one row per control period from 0)"
        )
    lo, hi = params.valve.orifice_area_min, params.valve.orifice_area_max
    tol = 1e-12 * hi
    out = np.flatnonzero(np.any((areas < lo - tol) | (areas > hi + tol), axis=1))
    if out.size:
        k = int(out[0])
        raise InputError(
            f"{what}: row {k + 1} has areas {areas[k].tolist()}, must be inside "
            f"[valve.orifice_area_min, valve.orifice_area_max] = [{lo!r}, {hi!r}]"
        )
    areas = np.clip(areas, lo, hi)
    if n == n_periods:
        areas = np.vstack([areas, areas[-1:]])
    return np.ascontiguousarray(areas)


class ReplayController(Controller):
    """Plays ``areas`` [m^2] ((n + 1, 2): left, right per period) as its commands, period by period.

    Parameters
    ----------
    params, plant : as every controller.
    areas : the commanded areas, one row per period (:func:`check_commands` makes them from a file).
    """

    name = "replay"

    def __init__(self, params: Params, plant: Plant | None = None, areas: np.ndarray | None = None) -> None:
        super().__init__(params, plant)
        if areas is None:
            raise InputError("replay: needs the commanded areas (--commands FILE)")
        areas = np.asarray(areas, dtype=np.float64)
        if areas.ndim != 2 or areas.shape[1] != 2 or areas.shape[0] == 0:
            raise InputError(f"replay: areas must be (periods, 2), got shape {areas.shape}")
        if not np.all(np.isfinite(areas)):
            raise InputError("replay: the areas must be finite")
        self.areas = areas
        self._k = 0

    def reset(self) -> None:
        """Start again from period 0."""
        self._k = 0

    def command(self, x: np.ndarray) -> Command:
        """The command of the next period (the non-finite guard of every law still applies).

        Raises
        ------
        InputError
            More periods asked for than the sequence holds.
        """
        k = self._k
        if k >= self.areas.shape[0]:
            raise InputError(f"replay: asked for period {k}, the sequence holds {self.areas.shape[0]}")
        self._k = k + 1
        self._current = k
        return super().command(x)

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        a_l, a_r = self.areas[self._current]
        return float(a_l), float(a_r)
