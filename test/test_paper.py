"""The paper's data (susp_ros.analysis.paper): its tables as printed, the intervals their digits allow, and
the distance of a value from such an interval (reporting.interval_log_error)."""

import numpy as np
import pytest

from susp_ros.analysis.paper import PAPER_INTERVALS, PAPER_METRICS, PAPER_PRINTED, TABLE_METRICS, printed_interval
from susp_ros.analysis.tables import interval_log_error


def test_paper_table_constants_match_model_md():
    assert TABLE_METRICS["same_time"] == ("body_displacement", "body_acceleration", "suspension_deflection")
    assert len(TABLE_METRICS["different_time"]) == 5
    for scenario, names in TABLE_METRICS.items():
        assert set(PAPER_METRICS[scenario]) == set(names)
    assert PAPER_METRICS["same_time"]["body_acceleration"]["semiactive"] == {"rms": 1.2201, "max": 17.206}
    assert PAPER_METRICS["different_time"]["roll_acceleration"]["passive"] == {"rms": 0.6910, "max": 10.44}
    assert PAPER_METRICS["different_time"]["suspension_deflection"]["semiactive"]["max"] == 0.0037


@pytest.mark.parametrize(
    "text, lo, hi",
    [("0.001", 0.0005, 0.0015), ("0.0030", 0.00295, 0.00305), ("0.010", 0.0095, 0.0105), ("18.649", 18.6485, 18.6495),
     ("10.44", 10.435, 10.445), ("0.5790", 0.57895, 0.57905)],
)
def test_printed_interval_is_half_a_unit_of_the_last_digit(text, lo, hi):
    got = printed_interval(text)
    assert got == pytest.approx((lo, hi), rel=1e-12, abs=0.0)


def test_paper_tables_as_printed():
    # the digits of the paper's tables, and the intervals they stand for (roll RMS: printed 0.001)
    assert PAPER_PRINTED["same_time"]["body_displacement"]["passive"] == {"rms": "0.0036", "max": "0.010"}
    assert PAPER_PRINTED["different_time"]["body_displacement"]["passive"]["rms"] == "0.0030"
    assert PAPER_INTERVALS["different_time"]["roll_angle"]["passive"]["rms"] == pytest.approx((0.0005, 0.0015))
    for scenario, names in PAPER_PRINTED.items():
        for name, cols in names.items():
            for col, kinds in cols.items():
                for kind, text in kinds.items():
                    lo, hi = PAPER_INTERVALS[scenario][name][col][kind]
                    assert lo < PAPER_METRICS[scenario][name][col][kind] == float(text) < hi


def test_interval_log_error():
    assert interval_log_error(1.0, (0.5, 1.5)) == 0.0
    assert interval_log_error(0.5, (0.5, 1.5)) == 0.0 and interval_log_error(1.5, (0.5, 1.5)) == 0.0
    assert interval_log_error(3.0, (0.5, 1.5)) == pytest.approx(np.log(2.0))
    assert interval_log_error(0.25, (0.5, 1.5)) == pytest.approx(-np.log(2.0))
