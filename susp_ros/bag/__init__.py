"""Bags: rosbag2 MCAP bags written (:mod:`~susp_ros.bag.writer`), read (:mod:`~susp_ros.bag.reader`),
labelled, recovered, and a recorded run back as columns (:mod:`~susp_ros.bag.series`).

The Python entry from a bag to a table::

    from susp_ros.bag import read_frame
    df = read_frame("bags/latest/different_time_fl_lqr")   # a pandas.DataFrame

:func:`read_frame` is :func:`susp_ros.bag.series.read_frame`: one row per recorded plant state, the
columns of ``python -m susp_ros.sim --csv`` plus the commanded areas. It is imported on first use, so
that a node importing the writer does not load the reader, numpy and pandas with it.
``python -m susp_ros.bag info|export`` (also ``python -m susp_ros.bags``) are the bag tools.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from susp_ros.bag.series import read_frame

__all__ = ["read_frame"]


def __getattr__(name: str):
    if name == "read_frame":
        from susp_ros.bag.series import read_frame

        return read_frame
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
