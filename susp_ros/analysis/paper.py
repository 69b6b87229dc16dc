"""The paper's published results, in one place: its Tables 2 and 3 as printed, the reductions its
text reports, and the facts of its Figures 5 and 6.

The paper is "The Exact Linearization and LQR Control of Semiactive Connected Hydropneumatic
Suspension System" (docs/model.md section 9 lists its tables). Everything here is data, or follows
from the printed digits alone; comparing a run with it is :mod:`susp_ros.analysis.tables`. Imports
nothing of the package, so every layer may read it.
"""

from __future__ import annotations

from decimal import Decimal

__all__ = [
    "PAPER_DESCENT_M",
    "PAPER_FIGURES",
    "PAPER_INTERVALS",
    "PAPER_METRICS",
    "PAPER_PRINTED",
    "PAPER_REDUCTIONS",
    "TABLE_METRICS",
    "paper_change",
    "paper_change_interval",
    "printed_interval",
]

#: Which metrics each of the paper's tables reports, per scenario (Table 2: same_time, Table 3:
#: different_time); the names are the keys of :func:`susp_ros.model.metrics.compute_metrics`.
TABLE_METRICS: dict[str, tuple[str, ...]] = {
    "same_time": ("body_displacement", "body_acceleration", "suspension_deflection"),
    "different_time": (
        "body_displacement",
        "body_acceleration",
        "roll_angle",
        "roll_acceleration",
        "suspension_deflection",
    ),
}


def _pair(rms_text: str, max_text: str) -> dict[str, str]:
    return {"rms": rms_text, "max": max_text}


#: The paper's results as printed (paper Tables 2 and 3; docs/model.md section 9), SI units.
#: scenario -> metric -> {'semiactive' | 'passive'} -> {'rms', 'max'} -> the printed text: its
#: digits say how precise each value is (``0.001`` is any value in [0.0005, 0.0015)), see
#: :func:`printed_interval`. For 'different_time' the paper's "max" is the mean of the two
#: impacts' maxima.
PAPER_PRINTED: dict[str, dict[str, dict[str, dict[str, str]]]] = {
    "same_time": {
        "body_displacement": {
            "semiactive": _pair("0.0033", "0.007"),
            "passive": _pair("0.0036", "0.010"),
        },
        "body_acceleration": {
            "semiactive": _pair("1.2201", "17.206"),
            "passive": _pair("1.1713", "18.649"),
        },
        "suspension_deflection": {
            "semiactive": _pair("0.0023", "0.0057"),
            "passive": _pair("0.0026", "0.0087"),
        },
    },
    "different_time": {
        "body_displacement": {
            "semiactive": _pair("0.0028", "0.0033"),
            "passive": _pair("0.0030", "0.0048"),
        },
        "body_acceleration": {
            "semiactive": _pair("0.9382", "7.442"),
            "passive": _pair("0.8709", "8.718"),
        },
        "roll_angle": {
            "semiactive": _pair("0.001", "0.0048"),
            "passive": _pair("0.001", "0.0047"),
        },
        "roll_acceleration": {
            "semiactive": _pair("0.5790", "7.69"),
            "passive": _pair("0.6910", "10.44"),
        },
        "suspension_deflection": {
            "semiactive": _pair("0.0020", "0.0037"),
            "passive": _pair("0.0022", "0.0042"),
        },
    },
}


def printed_interval(text: str) -> tuple[float, float]:
    """The interval a printed number stands for: half a unit of its last digit either side
    (``"0.0030"`` -> (0.00295, 0.00305), ``"0.001"`` -> (0.0005, 0.0015))."""
    value = Decimal(text)
    half = Decimal(1).scaleb(value.as_tuple().exponent) / 2
    return float(value - half), float(value + half)


def _tables(f):
    return {s: {n: {c: {k: f(t) for k, t in kinds.items()} for c, kinds in cols.items()} for n, cols in names.items()}
            for s, names in PAPER_PRINTED.items()}


#: PAPER_PRINTED as numbers.
PAPER_METRICS: dict[str, dict[str, dict[str, dict[str, float]]]] = _tables(float)
#: PAPER_PRINTED as the intervals (lo, hi) the printed digits allow.
PAPER_INTERVALS: dict[str, dict[str, dict[str, dict[str, tuple[float, float]]]]] = _tables(printed_interval)


#: The reductions the paper reports in its text (semiactive vs passive, %): the targets a semiactive law
#: is held to (:func:`susp_ros.analysis.tables.target_verdicts`), keyed (scenario, metric, 'rms' | 'max').
PAPER_REDUCTIONS = {
    ("same_time", "body_displacement", "rms"): 8.3,
    ("same_time", "suspension_deflection", "rms"): 11.5,
    ("same_time", "body_acceleration", "max"): 7.7,
    ("different_time", "body_displacement", "rms"): 6.7,
    ("different_time", "suspension_deflection", "rms"): 9.1,
    ("different_time", "body_acceleration", "max"): 15.6,
    ("different_time", "roll_acceleration", "max"): 26.3,
}


def paper_change(scenario: str, name: str, kind: str) -> float:
    """The paper's change of one table entry, semiactive vs its passive [%]."""
    entry = PAPER_METRICS[scenario][name]
    return 100.0 * (entry["semiactive"][kind] / entry["passive"][kind] - 1.0)


def paper_change_interval(scenario: str, name: str, kind: str) -> tuple[float, float]:
    """The changes [%] the paper's printed digits allow for one entry: from the lowest semiactive
    value over the highest passive one to the highest over the lowest (roll RMS of situation 2,
    printed 0.001 and 0.001: -66.7 % to +200 %)."""
    (s_lo, s_hi), (p_lo, p_hi) = (PAPER_INTERVALS[scenario][name][c][kind] for c in ("semiactive", "passive"))
    return 100.0 * (s_lo / p_hi - 1.0), 100.0 * (s_hi / p_lo - 1.0)


#: The paper's figures of its two situations (section 5), and the one number its text gives for
#: their curves: "at the start, because of the gravity, the suspension body will descend about
#: 20 millimeters, which fits Figures 5(a) and 6(a)" (its runs start with unloaded tires).
PAPER_FIGURES = {"same_time": "Figure 5", "different_time": "Figure 6"}
PAPER_DESCENT_M = 0.020
