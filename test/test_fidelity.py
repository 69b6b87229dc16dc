"""The fidelity measures of the report (reporting.paper_fidelity), on metrics built from the paper's own numbers."""

from __future__ import annotations

import math

import pytest

from susp_ros.core.metrics import PAPER_METRICS, TABLE_METRICS
from susp_ros.reporting import fidelity_lines, paper_fidelity

SCENARIOS = ["same_time", "different_time"]


def _metrics(scenario: str, column: str, scale: dict | None = None) -> dict:
    """Metrics whose table entries are the paper's ``column`` (passive | semiactive), entry (name, kind)
    multiplied by scale[(name, kind)]."""
    out = {}
    for name in TABLE_METRICS[scenario]:
        v = PAPER_METRICS[scenario][name][column]
        f = {kind: (scale or {}).get((name, kind), 1.0) for kind in ("rms", "max")}
        # the table's max in situation 2 is the mean of the impacts' maxima
        out[name] = {"rms": v["rms"] * f["rms"], "max": v["max"] * f["max"], "max_mean_of_impacts": v["max"] * f["max"]}
    return out


def _runs(passive_scale=None, semi_scale=None, saturated=0.25):
    runs = {}
    for s in SCENARIOS:
        runs[(s, "passive")] = ({}, _metrics(s, "passive", passive_scale))
        m = _metrics(s, "semiactive", semi_scale)
        m["saturated_fraction"] = saturated
        runs[(s, "law")] = ({}, m)
    return runs


def test_the_papers_own_numbers_fit_exactly():
    runs = _runs()
    assert paper_fidelity(runs, SCENARIOS, "passive") == {"entries": 16, "sum_ln2": 0.0, "within_50": 16,
                                                          "worst_pct": 0.0}  # fmt: skip
    assert paper_fidelity(runs, SCENARIOS, "law")["pattern_error_pp"] == pytest.approx(0.0, abs=1e-12)
    text = "\n".join(fidelity_lines(runs, SCENARIOS, ["law"]))
    assert "| law | 0.0 pp | 25 % / 25 % |" in text


def test_one_entry_off_by_a_known_amount():
    # passive roll RMS of situation 2 twice the paper's: ln(2)^2, one entry beyond +-50 %
    runs = _runs(passive_scale={("roll_angle", "rms"): 2.0})
    fid = paper_fidelity(runs, SCENARIOS, "passive")
    assert fid["sum_ln2"] == pytest.approx(math.log(2.0) ** 2) and fid["within_50"] == 15
    assert fid["worst_pct"] == pytest.approx(100.0)
    # the law's body-acceleration max 10 % above the paper's semiactive value (both situations), its
    # passive the paper's: each of those two entries' change is off by 10 (ps / pp) percentage points
    runs = _runs(semi_scale={("body_acceleration", "max"): 1.1})
    offs = [10.0 * p["semiactive"]["max"] / p["passive"]["max"]
            for p in (PAPER_METRICS[s]["body_acceleration"] for s in SCENARIOS)]  # fmt: skip
    expected = math.sqrt(sum(o * o for o in offs) / 16)
    assert paper_fidelity(runs, SCENARIOS, "law")["pattern_error_pp"] == pytest.approx(expected)
