"""The road ahead a controller node hands its law: the samples of ``/suspension/road`` kept by period.

The road node sends the road heights under both tires ahead of the plant's clock, several periods
per message (:mod:`susp_ros.ros.nodes.road`). A law that reads the road ahead (``road_ahead_periods``
= N > 0) takes, at period k, the heights at t_k, t_k + T, ..., t_k + N T (the offline engine's
``road_ahead``, :mod:`susp_ros.engine.simulate`). :class:`RoadAhead` keeps the samples it was sent
by period index (stamp / T) in a ring that grows when the road runs further ahead than it holds,
and gives the N + 1 heights of a period once all of them have arrived (:meth:`RoadAhead.window`).
No rclpy: it is the node's bookkeeping, tested without a graph.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


class RoadAhead:
    """Road samples by period, from period :attr:`floor` on (older ones are not kept).

    ``period_ns``: the control period T [ns]; a sample whose stamp is not a multiple of it is not
    a period's and is counted in :attr:`off_grid`.
    """

    def __init__(self, period_ns: int, capacity: int = 1024) -> None:
        self.period_ns = int(period_ns)
        size = 1
        while size < max(2, capacity):
            size *= 2
        self._alloc(size)
        self.floor = 0  # the oldest period kept
        self.newest = -1  # the newest period received (-1: none)
        self.complete = -1  # every period from floor to this one is held (floor - 1: not floor itself)
        self.off_grid = 0

    def _alloc(self, size: int) -> None:
        self.size = size
        self.periods = np.full(size, -1, dtype=np.int64)  # the period each slot holds (-1: none)
        self.zl = np.zeros(size)
        self.zr = np.zeros(size)

    def _grow(self, span: int) -> None:
        """Room for periods floor .. floor + span - 1, keeping what is held."""
        size = self.size
        while size < span:
            size *= 2
        held = self.periods >= self.floor
        periods, zl, zr = self.periods[held], self.zl[held], self.zr[held]
        self._alloc(size)
        slots = periods & (size - 1)
        self.periods[slots], self.zl[slots], self.zr[slots] = periods, zl, zr

    def add(self, samples: Iterable[tuple[int, tuple[float, float]]]) -> int:
        """Keep ``samples`` [(stamp [ns], (z_lr, z_rr)), ...] (a road message's, in any order; a
        period sent again replaces the one held); the number kept."""
        kept = 0
        for ns, (zl, zr) in samples:
            k, rest = divmod(int(ns), self.period_ns)
            if rest:
                self.off_grid += 1
                continue
            if k < self.floor:
                continue
            if k - self.floor >= self.size:
                self._grow(k - self.floor + 1)
            slot = k & (self.size - 1)
            self.periods[slot], self.zl[slot], self.zr[slot] = k, zl, zr
            if k > self.newest:
                self.newest = k
            kept += 1
        self._extend()
        return kept

    def _extend(self) -> None:
        """Move :attr:`complete` up over the periods held from there on."""
        mask, periods = self.size - 1, self.periods
        nxt = max(self.complete + 1, self.floor)
        while nxt <= self.newest and periods[nxt & mask] == nxt:
            nxt += 1
        self.complete = nxt - 1

    def forget_before(self, k: int) -> None:
        """Periods before ``k`` are no longer needed (the state of period k has arrived). A ``k``
        before :attr:`floor` (the clock went back: a restarted plant) starts again from nothing."""
        if k < self.floor:
            self.clear(k)
        else:
            self.floor = k
            self._extend()

    def clear(self, floor: int = 0) -> None:
        """Nothing held; periods from ``floor`` on are kept from now."""
        self.periods[:] = -1
        self.floor = floor
        self.newest = -1
        self.complete = floor - 1

    def window(self, k: int, n: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(z_lr, z_rr) at periods k, ..., k + n (each n + 1 heights [m], contiguous), or None when
        one of them has not arrived."""
        if k < self.floor or k + n > self.newest or self.complete >= k > self.complete - n:
            return None  # (the last: periods held from k on, but not up to k + n)
        first, last = k & (self.size - 1), (k + n) & (self.size - 1)
        if k > self.complete:  # a gap before k (the node asks at its floor, where complete is kept)
            idx = np.arange(k, k + n + 1, dtype=np.int64)
            if not np.array_equal(self.periods[idx & (self.size - 1)], idx):
                return None
        zl, zr = self.zl, self.zr
        if first <= last:  # (copies: the ring's slots are written again later)
            return zl[first:last + 1].copy(), zr[first:last + 1].copy()
        return np.concatenate((zl[first:], zl[:last + 1])), np.concatenate((zr[first:], zr[:last + 1]))
