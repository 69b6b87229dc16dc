"""Calibrate the passive model against the paper's passive columns of Tables 2 and 3.

The paper gives neither the check-valve area A_d nor the speed over the bump, and the
roll inertia it prints (J = 4000 "Nm^2") is exactly m_b (2a)^2 / 12: a slender bar 2 m
wide, not a crane body. This program fits them to the 16 passive entries of both tables:

    objective = sum over the 16 entries of ln(model / paper)^2

where "paper" is the interval the printed digits allow (``0.0030`` is [0.00295, 0.00305], roll
RMS ``0.001`` is [0.0005, 0.0015]) and an entry inside it counts 0 (Table 3's maxima are the
mean of the two impacts' maxima, as the paper's situation 2 has two), by a deterministic grid
refined with Nelder-Mead. Three variants:

* ``fitted``: speed, A_d and J, with J inside the physical range of :func:`roll_inertia_range`;
  written to the params file (``--config``), the config's comments saying what is fitted.
* ``orifice``: the passive orifice area A_nominal fitted too (the control range A_min, A_max at
  docs/model.md 7's multiples of it); reported, not written.
* ``paper_j``: J held at the paper's printed 4000 kg m^2, speed and A_d fitted; written as
  ``config/params_paper_j.yaml`` beside it (``--paper-config``), the paper's J one switch away
  (``--config config/params_paper_j.yaml`` for sim, compare, run).

Both fits, entry by entry, go to ``report/calibration.md`` and ``.json``.

    python -m susp_ros.calibrate [--config config/params.yaml] [--out report] [--no-write]
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from susp_ros.analysis.paper import PAPER_PRINTED, TABLE_METRICS, printed_interval
from susp_ros.analysis.tables import passive_fit_error
from susp_ros.apps.cli import ArgumentParser, check_run_size, user_errors
from susp_ros.apps.config_edit import update_params_file
from susp_ros.engine.experiment import run
from susp_ros.files import check_output_dir, check_writable, write_atomic
from susp_ros.model.params import default_config_path, load_params, with_overrides

SCENARIOS = (("same_time", "Table 2"), ("different_time", "Table 3"))
SPEED_RANGE = (1.0, 30.0)  # m/s
AREA_RANGE = (0.0, 5.0e-5)  # m^2
PAPER_ROLL_INERTIA = 4000.0  # kg m^2, paper Table 1
# The envelope of an all-terrain crane's carrier body for the J range: 2.5 m wide (road
# vehicle limit 2.55 m), 2 m high.
BODY_WIDTH_M, BODY_HEIGHT_M = 2.5, 2.0
# The passive orifice area: the paper gives none; 1.41e-5 m^2 is the sister study's (docs/model.md 7).
# Fitted from a quarter to three times that. The control range follows it, as docs/model.md 7 states it:
# A_min = 0.2 A_nominal, A_max = 3 A_nominal.
SISTER_NOMINAL_AREA = 1.41e-5  # m^2
NOMINAL_AREA_RANGE = (0.25 * SISTER_NOMINAL_AREA, 3.0 * SISTER_NOMINAL_AREA)  # m^2
ORIFICE_RANGE_FACTORS = (0.2, 3.0)
KEYS = ("road.speed", "valve.check_valve_area", "vehicle.roll_inertia")
#: The ``orifice`` variant fits A_nominal too (reported, not written: with its smaller valve range the
#: best controller no longer meets every target, see the report).
ORIFICE_KEYS = (*KEYS, "valve.nominal_orifice_area")
#: Searched in ln coordinates (the grid geometric); the others linear.
LOG_KEYS = ("road.speed", "valve.nominal_orifice_area")


def with_orifice_range(values: dict) -> dict:
    """``values`` plus A_min and A_max at docs/model.md 7's multiples of A_nominal when it is among them."""
    if "valve.nominal_orifice_area" not in values:
        return dict(values)
    area = values["valve.nominal_orifice_area"]
    lo, hi = ORIFICE_RANGE_FACTORS
    return {**values, "valve.orifice_area_min": lo * area, "valve.orifice_area_max": hi * area}


def roll_inertia_range(params) -> tuple[float, float]:
    """[J_min, J_max] in kg m^2 for the body mass m_b: from the paper's slender bar across the
    struts, m_b (2a)^2 / 12, to all of m_b at the corners of a 2.5 m x 2 m body section,
    m_b ((w/2)^2 + (h/2)^2). A uniform box of that section, m_b (w^2 + h^2) / 12, sits inside."""
    m, a = params.vehicle.body_mass, params.vehicle.half_track
    return m * (2.0 * a) ** 2 / 12.0, m * ((BODY_WIDTH_M / 2) ** 2 + (BODY_HEIGHT_M / 2) ** 2)


def table_entries(metrics: dict, scenario: str) -> list[tuple[str, str, float, str]]:
    """(metric, rms|max, model, paper as printed) for each entry of the paper's passive column."""
    out = []
    for name in TABLE_METRICS[scenario]:
        paper = PAPER_PRINTED[scenario][name]["passive"]
        model_max = metrics[name]["max_mean_of_impacts" if scenario == "different_time" else "max"]
        out.append((name, "rms", metrics[name]["rms"], paper["rms"]))
        out.append((name, "max", model_max, paper["max"]))
    return out


def all_entries(params, values: dict) -> list[tuple[str, str, str, float, str]]:
    """(table, metric, kind, model, paper as printed) over both tables for the model with ``values`` set."""
    p = with_overrides(params, with_orifice_range(values))
    return [
        (table, *entry)
        for scenario, table in SCENARIOS
        for entry in table_entries(run(p, scenario, "passive")[1], scenario)
    ]


def entry_error(entry: tuple[str, str, str, float, str]) -> float:
    """ln(model / paper) of one entry of :func:`all_entries` (reporting.passive_fit_error: 0 inside the
    interval the printed digits allow)."""
    table, name, kind, model, _ = entry
    return passive_fit_error(model, next(s for s, t in SCENARIOS if t == table), name, kind)


def objective(params, values: dict) -> float:
    return float(sum(entry_error(e) ** 2 for e in all_entries(params, values)))


class _Fit:
    """The free parameters in the optimizer's coordinates: ln speed, A_d in mm^2, J in 10^4 kg m^2,
    ln A_nominal."""

    def __init__(self, params, fixed: dict, keys: tuple[str, ...]) -> None:
        self.params, self.fixed = params, fixed
        self.free = [k for k in keys if k not in fixed]
        j_lo, j_hi = roll_inertia_range(params)
        self.bounds = {"road.speed": SPEED_RANGE, "valve.check_valve_area": AREA_RANGE,
                       "vehicle.roll_inertia": (j_lo, j_hi),
                       "valve.nominal_orifice_area": NOMINAL_AREA_RANGE}
        self.scale = {"road.speed": None, "valve.check_valve_area": 1e-6, "vehicle.roll_inertia": 1e4,
                      "valve.nominal_orifice_area": None}
        self.evals = 0

    def to_z(self, values: dict) -> np.ndarray:
        return np.array([math.log(values[k]) if self.scale[k] is None else values[k] / self.scale[k]
                         for k in self.free])

    def from_z(self, z) -> dict:
        return {k: math.exp(v) if self.scale[k] is None else float(v) * self.scale[k]
                for k, v in zip(self.free, z, strict=True)}

    def value(self, values: dict) -> float:
        if any(not (self.bounds[k][0] <= v <= self.bounds[k][1]) for k, v in values.items()):
            return 1e3
        self.evals += 1
        return objective(self.params, {**self.fixed, **values})


def calibrate(params, fixed: dict | None = None, keys: tuple[str, ...] = KEYS, grid: int | None = None,
              maxfev: int = 400) -> tuple[dict, float, int]:
    """Fit the parameters of ``keys`` not in ``fixed`` ({key: value}); (values incl. fixed and, with
    A_nominal fitted, the orifice range of :func:`with_orifice_range`, objective, model evaluations).
    Deterministic: a grid of ``grid`` points per free parameter (default 6, 5 for four; speed and
    A_nominal geometric, A_d and J linear inside their ranges), then Nelder-Mead from its best point."""
    fixed = dict(fixed or {})
    fit = _Fit(params, fixed, keys)
    grid = grid or (6 if len(fit.free) <= 3 else 5)
    axes = []
    for k in fit.free:
        lo, hi = fit.bounds[k]
        axes.append(np.geomspace(lo, hi, grid) if k in LOG_KEYS else np.linspace(lo, hi, grid))
    best_val, best = math.inf, None
    for point in np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T:
        values = dict(zip(fit.free, (float(v) for v in point), strict=True))
        val = fit.value(values)
        if val < best_val:
            best_val, best = val, values
    res = minimize(lambda z: fit.value(fit.from_z(z)), fit.to_z(best), method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-7, "maxfev": maxfev})
    if res.fun < best_val:
        best_val, best = float(res.fun), fit.from_z(res.x)
    return with_orifice_range({**fixed, **best}), best_val, fit.evals


_ORIFICE_NOT_WRITTEN = (
    "Not written: the valve's control range follows A_nominal (docs/model.md 7), and on that smaller range the best "
    "controller no longer meets every target of the tables (docs/calibration.md); the shipped model keeps the "
    "sister study's A_nominal."
)


def _table(entries) -> list[str]:
    rows = ["| table | metric | kind | model | paper (printed) | its interval | vs printed | vs interval |",
            "|---|---|---|---|---|---|---|---|"]
    for entry in entries:
        table, name, kind, model, printed = entry
        lo, hi = printed_interval(printed)
        rel = 100.0 * (model / float(printed) - 1.0)
        rows.append(f"| {table} | {name} | {kind} | {model:.4g} | {printed} | [{lo:.6g}, {hi:.6g}] | {rel:+.1f} % "
                    f"| {100.0 * math.expm1(entry_error(entry)):+.1f} % |")
    return rows


def report(params, fits: dict, configs: tuple[str, str] = ("config/params.yaml", "config/params_paper_j.yaml"),
           written: bool = True) -> tuple[str, dict]:
    """calibration.md and .json for the fits {variant: (values, objective, evals)}; ``configs``: where
    the fitted and the paper-J values go (``written`` False: where they would have gone)."""
    j_lo, j_hi = roll_inertia_range(params)
    m, a = params.vehicle.body_mass, params.vehicle.half_track
    doc: dict = {"objective": "sum of ln(model/paper)^2 over the 16 passive entries of Tables 2 and 3, paper = the "
                              "interval of its printed digits (0 inside)",
                 "roll_inertia_range_kg_m2": [j_lo, j_hi], "variants": {}}
    lines = [
        "# Calibration of the passive model",
        "",
        "Generated by `python -m susp_ros.calibrate`. Objective: the sum of ln(model/paper)^2 over the 16 passive "
        "entries of the paper's Tables 2 (situation 1, `same_time`) and 3 (situation 2, `different_time`; its "
        "maxima are the mean of the two impacts' maxima). Each printed value stands for the interval its last digit "
        "allows (`0.0030` is [0.00295, 0.00305]; Table 3's roll RMS, printed `0.001`, is [0.0005, 0.0015]), and an "
        "entry inside its interval counts 0; the tables below give both the residual against the printed value "
        "and against its interval. Fitted: the speed over the bump and the check-valve area A_d, which the paper "
        "does not give, and in the `fitted` and `orifice` variants the roll inertia J; the `orifice` variant "
        f"fits the passive orifice area A_nominal too (inside {NOMINAL_AREA_RANGE[0]:.3g}..{NOMINAL_AREA_RANGE[1]:.3g}"
        f" m^2, a quarter to three times the sister study's {SISTER_NOMINAL_AREA:g} m^2, with the control range "
        "A_min = 0.2, A_max = 3 times it, docs/model.md 7). Deterministic (a grid, then Nelder-Mead from its best "
        "point): the same inputs give the same values.",
        "",
        "## Why J is fitted",
        "",
        f"The paper prints J = {PAPER_ROLL_INERTIA:g} \"Nm^2\" (Table 1). That is exactly m_b (2a)^2 / 12 = "
        f"{m:g} x {2 * a:g}^2 / 12: the inertia of a slender bar {2 * a:g} m long, as wide as the struts are apart. "
        f"A crane carrier body is {BODY_WIDTH_M:g} m wide and about {BODY_HEIGHT_M:g} m high: as a uniform box "
        f"m_b (w^2 + h^2) / 12 = {m * (BODY_WIDTH_M**2 + BODY_HEIGHT_M**2) / 12:.0f} kg m^2. The fit keeps J inside "
        f"[{j_lo:.0f}, {j_hi:.0f}] kg m^2, from the paper's bar to all of m_b at the corners of that section. With "
        "the paper's J the roll entries of Table 3 come out two to three times the paper's (variant `paper_j` "
        "below): the model rolls as if the body were far lighter in roll than a crane is. No other parameter, "
        "reading of the paper or unit slip was found that does this; a half-track a = 0.5 m fits "
        "worse.",
        "",
    ]
    for variant, title, where in (
        ("fitted", f"Fitted J (`{configs[0]}`)", configs[0]),
        ("orifice", "Fitted J and A_nominal (not written)", None),
        ("paper_j", f"The paper's J (`{configs[1]}`)", configs[1]),
    ):
        if variant not in fits:
            continue
        values, value, evals = fits[variant]
        area = values.get("valve.nominal_orifice_area", params.valve.nominal_orifice_area)
        entries = all_entries(params, values)
        rel = [100.0 * math.expm1(entry_error(e)) for e in entries]
        worst_i = max(range(len(entries)), key=lambda i: abs(rel[i]))
        worst, within = entries[worst_i], sum(abs(r) <= 50.0 for r in rel)
        within_25 = sum(abs(r) <= 25.0 for r in rel)
        point = sum(math.log(e[3] / float(e[4])) ** 2 for e in entries)  # the printed values taken as exact
        point_within = sum(abs(e[3] / float(e[4]) - 1.0) <= 0.5 for e in entries)
        lines += [
            f"## {title}",
            "",
            f"speed = {values['road.speed']:.4g} m/s ({values['road.speed'] * 3.6:.1f} km/h), "
            f"A_d = {values['valve.check_valve_area']:.4g} m^2, A_nominal = {area:.4g} m^2 "
            f"({area / SISTER_NOMINAL_AREA:.2f} x the sister study's"
            f"{', fitted' if 'valve.nominal_orifice_area' in values else ', held'}), "
            f"J = {values['vehicle.roll_inertia']:.5g} kg m^2"
            f"{' (the paper, held)' if variant == 'paper_j' else ' (fitted)'}; objective {value:.4g} after {evals} "
            f"runs of both scenarios; {within} of 16 entries within +-50 % of the paper's interval ({within_25} within "
            f"+-25 %); worst {worst[0]} {worst[1]} {worst[2]} {rel[worst_i]:+.0f} %. With the printed values taken "
            f"as exact: {point:.4g}, {point_within} of 16 within +-50 %. "
            + (_ORIFICE_NOT_WRITTEN if where is None else f"Written to `{where}`." if written
               else f"Not written (--no-write; would go to `{where}`)."),
            "",
            *_table(entries),
            "",
        ]
        doc["variants"][variant] = {
            "values": values, "objective": value, "evaluations": evals, "within_50pct": within, "config": where,
            "within_25pct": within_25, "objective_point_values": point, "within_50pct_point_values": point_within,
            "residuals": [{"table": t, "metric": n, "kind": k, "model": mo, "paper_printed": pa,
                           "paper_interval": list(printed_interval(pa)), "relative_pct": 100.0 * (mo / float(pa) - 1.0),
                           "interval_relative_pct": r}
                          for (t, n, k, mo, pa), r in zip(entries, rel, strict=True)],
        }
    return "\n".join(lines), doc


def _orifice_comments(how: str) -> dict[str, str]:
    lo, hi = ORIFICE_RANGE_FACTORS
    return {
        "valve.nominal_orifice_area": f"A_nominal [m^2]; {how}, inside {NOMINAL_AREA_RANGE[0]:.4g}.."
                                      f"{NOMINAL_AREA_RANGE[1]:.4g} (the sister study has {SISTER_NOMINAL_AREA:g})",
        "valve.orifice_area_min": f"A_min [m^2] = {lo:g} A_nominal; assumption (valve design), docs/model.md 7",
        "valve.orifice_area_max": f"A_max [m^2] = {hi:g} A_nominal; assumption (valve design), docs/model.md 7",
    }


def write_paper_variant(config: Path, target: Path, values: dict) -> None:
    """``target``: a copy of the params file ``config`` with the paper_j values (the controller
    settings stay those of ``config``, tuned for the fitted model)."""
    target.write_text(
        f"# Variant of {config.name} written by python -m susp_ros.calibrate: the paper's printed roll inertia\n"
        "# (J = 4000) with the speed and the valve areas refitted for it; everything else, the controller\n"
        f"# settings included (tuned for the fitted J), as in {config.name}.\n" + config.read_text()
    )
    update_params_file(target, values, {
        "vehicle.roll_inertia": "J [kg m^2]; the paper's printed value (Table 1, \"Nm^2\"), held by "
                                "python -m susp_ros.calibrate (variant paper_j)",
        "road.speed": f"[m/s] ({values['road.speed'] * 3.6:.1f} km/h); fitted with the paper's J by "
                      "python -m susp_ros.calibrate",
        "valve.check_valve_area": "A_d [m^2]; assumption, fitted with the paper's J by python -m susp_ros.calibrate",
    })


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m susp_ros.calibrate", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(default_config_path()))
    ap.add_argument("--paper-config", default=None,
                    help="where the paper-J variant goes (default: params_paper_j.yaml beside --config)")
    ap.add_argument("--out", default="report", help="folder for calibration.md/.json")
    ap.add_argument("--no-write", action="store_true", help="report only; leave the params files alone")
    args = ap.parse_args(argv)
    with user_errors():
        # everything that can be refused, before the first of about 600 runs
        params = load_params(args.config)
        config = Path(args.config)
        paper_config = Path(args.paper_config) if args.paper_config else config.with_name("params_paper_j.yaml")
        out = check_output_dir(args.out, "--out")
        if not args.no_write:  # the chosen values are written back into the params files
            check_writable(config, "--config")
            check_writable(paper_config, "--paper-config")
        check_run_size(params.road.duration, params.sim.control_rate, f"road.duration of {args.config}")
        out.mkdir(parents=True, exist_ok=True)
        fits = {"fitted": calibrate(params), "orifice": calibrate(params, keys=ORIFICE_KEYS),
                "paper_j": calibrate(params, {"vehicle.roll_inertia": PAPER_ROLL_INERTIA})}
        shown = tuple(os.path.relpath(c) if not os.path.relpath(c).startswith("..") else str(c)
                      for c in (config, paper_config))
        text, doc = report(params, fits, shown, written=not args.no_write)
        if not args.no_write:
            values = fits["fitted"][0]
            update_params_file(config, values, {
                "road.speed": f"[m/s] ({values['road.speed'] * 3.6:.1f} km/h) over the bump; fitted by "
                              "python -m susp_ros.calibrate (Tables 2 and 3)",
                "valve.check_valve_area": "A_d [m^2]; assumption, fitted by python -m susp_ros.calibrate "
                                          "(docs/model.md 7)",
                "vehicle.roll_inertia": "J [kg m^2]; fitted by python -m susp_ros.calibrate inside the physical range "
                                        "of a crane body; the paper prints 4000: config/params_paper_j.yaml",
            })
            write_paper_variant(config, paper_config, fits["paper_j"][0])
        write_atomic(out / "calibration.md", text + "\n")
        write_atomic(out / "calibration.json", json.dumps(doc, indent=2) + "\n")
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
