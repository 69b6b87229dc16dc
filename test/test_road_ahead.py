"""The road ahead a controller node keeps (susp_ros/ros/runtime/road_ahead.py): the heights of periods
k..k+N once all have arrived, whatever the order and size of the road messages, none before."""

from __future__ import annotations

import numpy as np

from susp_ros.ros.runtime.road_ahead import RoadAhead

T = 1_000_000  # 1 ms [ns]


def _samples(first: int, n: int) -> list[tuple[int, tuple[float, float]]]:
    return [(k * T, (0.001 * k, -0.002 * k)) for k in range(first, first + n)]


def test_window_is_the_samples_of_periods_k_to_k_plus_n_once_all_arrived():
    road = RoadAhead(T, capacity=4)
    assert road.window(0, 0) is None
    road.add(_samples(0, 7))
    assert road.window(0, 7) is None  # period 7 not there yet
    road.add(_samples(12, 5))  # a gap: 7..11 missing, and the ring grows past its 4 slots
    assert road.size >= 17
    assert road.window(5, 3) is None and road.window(12, 4) is not None
    road.add(reversed(_samples(7, 5)))  # the gap filled, in any order
    zl, zr = road.window(3, 13)
    np.testing.assert_array_equal(zl, 0.001 * np.arange(3, 17))
    np.testing.assert_array_equal(zr, -0.002 * np.arange(3, 17))
    assert zl.flags.c_contiguous and zl.dtype == np.float64
    assert road.window(3, 14) is None  # one past the newest


def test_periods_before_the_floor_are_dropped_and_a_clock_that_goes_back_starts_again():
    road = RoadAhead(T, capacity=8)
    road.add(_samples(0, 40))
    road.forget_before(30)
    assert road.window(29, 1) is None and road.window(30, 9) is not None
    assert road.add(_samples(0, 5)) == 0  # a backlog of periods already past: not kept
    road.add([(45 * T, (9.0, 9.0))])  # far ahead of the slots held: kept, nothing held overwritten
    np.testing.assert_array_equal(road.window(30, 9)[0], 0.001 * np.arange(30, 40))
    road.forget_before(2)  # the clock went back (a restarted plant): nothing held
    assert road.window(30, 0) is None and road.newest == -1
    road.add(_samples(2, 3))
    assert road.window(2, 2) is not None


def test_a_sample_off_the_period_grid_is_counted_not_kept():
    road = RoadAhead(T)
    assert road.add([(T + 1, (1.0, 1.0)), (2 * T, (2.0, 2.0))]) == 1
    assert road.off_grid == 1 and road.window(1, 0) is None and road.window(2, 0)[0][0] == 2.0


def test_window_equals_a_plain_dict_of_the_samples_over_random_messages():
    """Messages of random size, order, gaps and repeats, states moving the floor on: the window is
    the heights a plain {period: heights} of every sample kept gives, or None exactly when one is missing."""
    rng = np.random.default_rng(7)
    road, held = RoadAhead(T, capacity=4), {}
    floor = 0
    for _ in range(400):
        first = floor + int(rng.integers(-5, 60))
        size = int(rng.integers(1, 25))
        chunk = [(k * T, (float(rng.normal()), float(rng.normal()))) for k in range(first, first + size)]
        if rng.random() < 0.3:
            chunk.reverse()
        road.add(chunk)
        held.update({ns // T: z for ns, z in chunk if ns // T >= floor})
        floor += int(rng.integers(0, 4))
        road.forget_before(floor)
        held = {k: z for k, z in held.items() if k >= floor}
        for k in (floor, floor + int(rng.integers(0, 10))):
            n = int(rng.integers(0, 40))
            want = [held.get(j) for j in range(k, k + n + 1)]
            got = road.window(k, n)
            if any(w is None for w in want):
                assert got is None, (k, n)
            else:
                assert got is not None, (k, n)
                np.testing.assert_array_equal(np.stack(got, axis=1), np.array(want))
