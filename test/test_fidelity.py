"""The fidelity measures of the report (reporting.paper_fidelity), on metrics built from the paper's own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from susp_ros.analysis.paper import PAPER_FIGURES, PAPER_METRICS, TABLE_METRICS
from susp_ros.analysis.tables import fidelity_lines, paper_fidelity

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
                                                          "worst_pct": 0.0}
    assert paper_fidelity(runs, SCENARIOS, "law")["pattern_error_pp"] == pytest.approx(0.0, abs=1e-12)
    text = "\n".join(fidelity_lines(runs, SCENARIOS, ["law"]))
    assert "| law | 0.0 pp | 0.0 pp | 25 % / 25 % |" in text


def test_one_entry_off_by_a_known_amount():
    # passive roll RMS of situation 2 twice the paper's printed 0.001: that stands for [0.0005, 0.0015],
    # so the entry is off by 0.002 / 0.0015, ln(4/3)^2, and within +-50 %
    runs = _runs(passive_scale={("roll_angle", "rms"): 2.0})
    fid = paper_fidelity(runs, SCENARIOS, "passive")
    assert fid["sum_ln2"] == pytest.approx(math.log(4.0 / 3.0) ** 2) and fid["within_50"] == 16
    assert fid["worst_pct"] == pytest.approx(100.0 / 3.0)
    # 1.6 x the printed body displacement RMS, 0.0036 ([0.00355, 0.00365]) and 0.0030 ([0.00295, 0.00305]):
    # both entries beyond +-50 %
    runs = _runs(passive_scale={("body_displacement", "rms"): 1.6})
    fid = paper_fidelity(runs, SCENARIOS, "passive")
    expected = math.log(1.6 * 0.0036 / 0.00365) ** 2 + math.log(1.6 * 0.0030 / 0.00305) ** 2
    assert fid["sum_ln2"] == pytest.approx(expected) and fid["within_50"] == 14
    # the law's body-acceleration max 10 % above the paper's semiactive value (both situations), its
    # passive the paper's: each of those two entries' change is off by about 10 (ps / pp) percentage
    # points; the point measure exactly that, the printed-digit one that less the interval's half-width
    runs = _runs(semi_scale={("body_acceleration", "max"): 1.1})
    offs, widths = [], []
    for s in SCENARIOS:
        p = PAPER_METRICS[s]["body_acceleration"]
        offs.append(10.0 * p["semiactive"]["max"] / p["passive"]["max"])
        ps, pp = p["semiactive"]["max"], p["passive"]["max"]
        half = 0.0005  # both printed with three decimals
        widths.append(100.0 * ((ps + half) / (pp - half) - ps / pp))
    fid = paper_fidelity(runs, SCENARIOS, "law")
    assert fid["pattern_error_point_pp"] == pytest.approx(math.sqrt(sum(o * o for o in offs) / 16))
    expected = math.sqrt(sum((o - w) ** 2 for o, w in zip(offs, widths, strict=True)) / 16)
    assert fid["pattern_error_pp"] == pytest.approx(expected)


def test_a_change_inside_what_the_digits_allow_counts_zero():
    # the law's roll RMS of situation 2 is 1.5 x its passive (+50 %): the paper printed 0.001 and 0.001,
    # which allows -66.7 % to +200 %, so the entry is on the pattern; as exact values it is 50 pp off
    runs = _runs()
    passive_rms = PAPER_METRICS["different_time"]["roll_angle"]["passive"]["rms"]
    runs[("different_time", "law")][1]["roll_angle"]["rms"] = 1.5 * passive_rms
    fid = paper_fidelity(runs, SCENARIOS, "law")
    assert fid["pattern_error_pp"] == pytest.approx(0.0, abs=1e-12)
    assert fid["pattern_error_point_pp"] == pytest.approx(math.sqrt(50.0**2 / 16))


def test_start_descent_of_a_hand_built_drop():
    from susp_ros.analysis.tables import start_descent

    t = np.arange(0.0, 1.0, 0.001)
    # starts 21 mm above the equilibrium, lowest (-13 mm) at 0.3 s, a bump at 0.5 s throws it lower still
    z = 0.021 * np.cos(2 * np.pi * t / 0.6) * np.exp(-t) - np.where(t > 0.5, 0.05, 0.0)
    d = start_descent({"t": t, "z_b": z}, first_bump_s=0.5)
    i = int(np.argmin(z[t < 0.5]))
    assert d["settled_m"] == pytest.approx(0.021)
    assert d["lowest_m"] == pytest.approx(0.021 - z[i]) and d["lowest_at_s"] == pytest.approx(t[i])
    assert 0.25 < d["lowest_at_s"] < 0.35


def test_paper_figure_section_writes_both_figures(tmp_path):
    from susp_ros.analysis.tables import paper_figure_lines

    t = np.arange(0.0, 2.0, 0.01)
    cols = {k: 0.001 * np.sin(t + i) for i, k in enumerate(("z_b", "ddz_b", "theta", "ddtheta", "s_l", "s_r"))}
    cols["t"], cols["z_b"] = t, 0.02 * np.exp(-t)
    runs = {(s, c): (cols, {}) for s in PAPER_FIGURES for c in ("passive", "fl_lqr")}
    text = "\n".join(paper_figure_lines(runs, tmp_path, "fl_lqr", 0.5))
    assert "| Figure 5 | passive | 20.0 mm |" in text and "| Figure 6 | fl_lqr | 20.0 mm |" in text
    for name in ("paper_figure5_fl_lqr.png", "paper_figure6_fl_lqr.png"):
        assert (tmp_path / name).stat().st_size > 10_000 and f"({name})" in text
    # without both runs of a situation there is no section (and no figure)
    assert paper_figure_lines({("same_time", "passive"): (cols, {})}, tmp_path / "none", "fl_lqr", 0.5) == []
