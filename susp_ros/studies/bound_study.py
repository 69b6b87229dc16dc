"""The bound study: every law of :data:`~susp_ros.control.CONTROLLERS` against the bound, case by case.

A bound study file (``config/studies/bound.yaml``) names ``grids`` in the robustness study's
format (:func:`susp_ros.engine.study.study_specs`: ``roads`` classes x seeds and/or ``scenarios``,
and ``set`` values; grids one after the other), but no controllers: every case is solved by
:func:`susp_ros.studies.bound.solve_case`, which runs every shipped law on it. Optional keys:
``starts`` (default passive, skyhook, best), ``max_iter`` (IPOPT's limit per start, default 1500),
and for the cases whose valve lags ``lagged_hold`` (default 1: the periods the starts hold each
command; docs/bound.md) and ``lagged_starts`` (default: ``starts``; such a case also starts from its
ideal-valve twin's bound sequence when that is stored).

A case's result is a record (:func:`run_case`, one Dask task), stored as one JSON file per case
in ``DIR/cases/`` as it comes in (:class:`CaseStore`): a study run again on the same folder
computes only the cases not stored. A case IPOPT cannot solve (:class:`~susp_ros.studies.bound.BoundUnsolved`)
is a record with status ``unsolved`` and the reason; any other failure is status ``error``: never a
lost case. :func:`summarize` makes ``summary.json`` from the records (counting what was solved,
unsolved, failed and not run), :func:`markdown` ``report.md``, :func:`plot_g_vs_speed` the plot.

The gap closure of a law on a case is G = (J_passive - J_law) / (J_passive - J_bound); it is left
undefined (None) when the bound improves on passive by less than :data:`GAP_MIN_REL` of J_passive,
where G would be the ratio of two small, noisy differences.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from susp_ros.analysis.road_targets import RATIO_TARGETS
from susp_ros.control import CONTROLLERS
from susp_ros.control.replay import ReplayController, check_commands, commands_csv, read_commands
from susp_ros.engine.study import INPUT_COLUMNS, study_specs
from susp_ros.errors import InputError, UserError
from susp_ros.files import json_safe, write_atomic
from susp_ros.model.params import Params, YamlValueLoader, model_section, with_overrides
from susp_ros.studies.bound import DEFAULT_STARTS, BoundUnsolved, Limits, law_table, solve_case

__all__ = ["GAP_MIN_REL", "BoundStudy", "CaseStore", "case_id", "load_bound_study", "markdown", "plot_g_vs_speed",
           "plan", "rescore_laws", "run_case", "summarize", "twin_id", "write_report"]

#: G is undefined on a case whose bound improves on passive by less than this fraction of J_passive.
GAP_MIN_REL = 1e-3
STUDY_KEYS = ("grids", "starts", "max_iter", "lagged_hold", "lagged_starts")
#: What a case record holds from the bound block (the rest of the block stays out of the summary).
SPEED, MASS, TAU = "road.speed", "vehicle.body_mass", "valve.time_constant"
#: The label of the twin's sequence among a lagged case's starts (``sequence ideal-valve twin``).
TWIN_START = "ideal-valve twin"


@dataclass(frozen=True)
class BoundStudy:
    """A bound study file, expanded: its cases (params overrides with the scenario), their input
    columns, the starts, IPOPT's iteration limit and the hold of a lagged case's starts."""

    path: str
    cases: list[dict]
    inputs: list[str]
    starts: tuple[str, ...]
    max_iter: int
    lagged_hold: int = 1
    lagged_starts: tuple[str, ...] | None = None

    @staticmethod
    def lags(params: Params, case: Mapping[str, Any]) -> bool:
        """Whether the case's valve has a time constant."""
        return _case_params(params, case).valve.time_constant > 0.0

    def hold_of(self, params: Params, case: Mapping[str, Any]) -> int:
        """The periods a case's starts hold each command: :attr:`lagged_hold` when its valve lags."""
        return self.lagged_hold if self.lags(params, case) else 1

    def starts_of(self, params: Params, case: Mapping[str, Any]) -> tuple[str, ...]:
        """A case's start laws: :attr:`lagged_starts` (when given) for a valve that lags, else :attr:`starts`
        (a lagged case starts from its ideal-valve twin's sequence as well, when that is stored)."""
        return self.lagged_starts if self.lagged_starts is not None and self.lags(params, case) else self.starts


def _count(path: Path, data: Mapping, key: str, default: int) -> int:
    """``data[key]`` (``default`` when absent), an integer >= 1; InputError naming the file and key."""
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{path}: {key}: must be an integer >= 1 (got {value!r})")
    return value


def load_bound_study(path: str | Path, params: Params) -> BoundStudy:
    """The study file ``path``; InputError (one line naming the file and the key) for what the
    sweep would refuse, a key of its own out of range, or a case the bound refuses (its control
    rate below 400 Hz, ``valve.friction_model: reynolds``)."""
    path = Path(path)
    try:
        data = yaml.load(path.read_text(), Loader=YamlValueLoader)
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not YAML ({' '.join(str(exc).split())[:160]})") from None
    if not isinstance(data, Mapping):
        raise InputError(f"{path}: must be a mapping with the key grids (and optionally starts, max_iter)")
    extra = [str(k) for k in data if k not in STUDY_KEYS]
    if extra:
        raise InputError(f"{path}: {extra[0]}: unknown key (allowed: {', '.join(STUDY_KEYS)}; the laws are "
                         "every shipped law)")
    if "grids" not in data:
        raise InputError(f"{path}: grids: missing")
    try:
        specs, inputs = study_specs({"controllers": ["passive"], "grids": data["grids"]}, params)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    allowed = ("best", *CONTROLLERS)
    starts = data.get("starts", list(DEFAULT_STARTS))
    lagged_starts = data.get("lagged_starts")
    for key, value in (("starts", starts), ("lagged_starts", lagged_starts)):
        if value is None and key == "lagged_starts":
            continue
        if (not isinstance(value, list) or not value
                or any(not isinstance(s, str) or s not in allowed for s in value)):
            raise InputError(f"{path}: {key}: must be a non-empty list of {', '.join(allowed)}")
    max_iter = _count(path, data, "max_iter", 1500)
    lagged_hold = _count(path, data, "lagged_hold", 1)
    cases = []
    for spec in specs:
        case = {k: v for k, v in spec.items() if k != "controller"}
        p = _case_params(params, case)
        if p.sim.control_rate < 400.0:
            raise InputError(f"{path}: case {case_id(case)}: sim.control_rate {p.sim.control_rate:g} Hz: "
                             "the bound needs >= 400 Hz")
        if p.valve.friction_model == "reynolds":
            raise InputError(f"{path}: case {case_id(case)}: valve.friction_model reynolds has no smooth model "
                             "in the bound")
        cases.append(case)
    ids = [case_id(c) for c in cases]
    if len(set(ids)) < len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InputError(f"{path}: the case {dup} comes twice")
    return BoundStudy(path=str(path), cases=cases, inputs=[k for k in inputs if k != "controller"],
                      starts=tuple(starts), max_iter=int(max_iter), lagged_hold=int(lagged_hold),
                      lagged_starts=None if lagged_starts is None else tuple(lagged_starts))


def _case_params(params: Params, case: Mapping[str, Any]) -> Params:
    overrides = {k: v for k, v in case.items() if k not in INPUT_COLUMNS}
    return with_overrides(params, overrides) if overrides else params


def case_id(case: Mapping[str, Any]) -> str:
    """A file name for a case, made of its inputs (the same case gives the same name)."""
    parts = [str(case["scenario"])] + [f"{k}={v if isinstance(v, str) else repr(v)}" for k, v in case.items()
                                       if k != "scenario"]
    return re.sub(r"[^A-Za-z0-9._=+-]", "-", "__".join(parts))


def twin_id(case: Mapping[str, Any]) -> str | None:
    """The case id of a lagged case's ideal-valve twin: the same inputs with ``valve.time_constant``
    0.0 (None for a case that sets no time constant above 0)."""
    tau = case.get(TAU)
    if tau is None or not float(tau) > 0:
        return None
    return case_id({**case, TAU: 0.0})


def plan(todo: Sequence[Mapping[str, Any]], selected: Sequence[Mapping[str, Any]],
         stored: Mapping[str, Mapping]) -> tuple[list[dict], list[dict]]:
    """The two rounds of a study run: (first, then). A case of ``todo`` whose ideal-valve twin
    (:func:`twin_id`) is a selected case goes in the second round, started also from the twin's
    bound sequence (:data:`TWIN_START`); its twin goes in the first round if it is to be run, or
    if its stored record is solved but has no sequence file (a record from before they were kept)."""
    by_id = {case_id(c): dict(c) for c in selected}
    todo_ids = [case_id(c) for c in todo]
    then = [dict(c) for c in todo if twin_id(c) in by_id]
    then_ids = {case_id(c) for c in then}
    first_ids = [i for i in todo_ids if i not in then_ids]
    for c in then:
        tw = twin_id(c)
        rec = stored.get(tw)
        if tw not in todo_ids and rec is not None and rec.get("status") == "solved" and not rec.get("commands"):
            first_ids.append(tw)
    first = set(first_ids)
    return [c for i, c in by_id.items() if i in first], then  # both rounds in the study's order


def run_case(params: Params, case: Mapping[str, Any], starts: Sequence[str], max_iter: int,
             twin_areas: Sequence[Sequence[float]] | None = None, hold: int = 1) -> dict:
    """One case's record (one Dask task): its inputs, status (``solved``, ``unsolved``: IPOPT from
    no start, or no solution keeping the constraints; ``error``: anything else, with its reason),
    the bound block of :func:`~susp_ros.studies.bound.solve_case` and the wall time. ``twin_areas``:
    the ideal-valve twin's bound sequence ((periods + 1) x 2 commanded areas), one more start
    (:data:`TWIN_START`). ``hold``: the periods the starts hold each command (not refined;
    :func:`~susp_ros.studies.bound.solve_case`). A solved record carries its bound's
    sequence under ``sequence`` (t, areas), which :meth:`CaseStore.write` puts in the case's
    commands file."""
    import os

    record: dict[str, Any] = {"case": case_id(case), "inputs": dict(case), "status": None, "reason": None,
                              "bound": None, "pid": os.getpid(),
                              "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    t0 = time.perf_counter()
    try:
        sequences = None if twin_areas is None else {TWIN_START: np.asarray(twin_areas, dtype=float)}
        result = solve_case(_case_params(params, case), str(case["scenario"]), None, starts=starts,
                            max_iter=max_iter, sequences=sequences, hold=hold)
        record["status"] = "solved"
        record["bound"] = result.block
        record["sequence"] = {"t": np.asarray(result.result["t"]).tolist(), "areas": result.areas.tolist()}
        m = result.metrics
        record["replay"] = {"wk_rms_body_acceleration": float(m["wk_rms_body_acceleration"]),
                            "dynamic_tire_load_rms_ratio_max": float(m["dynamic_tire_load_rms_ratio"]["max"]),
                            "peak_strut_travel_ratio": float(m["peak_strut_travel_ratio"])}
    except BoundUnsolved as exc:
        record["status"], record["reason"] = "unsolved", " ".join(str(exc).split())
        record["starts"] = exc.starts  # each start's status, iterations, wall time, last iterate's J
    except Exception as exc:  # a failed case is a record, never a lost one
        record["status"] = "error"
        record["reason"] = f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:500]
    record["wall_s"] = time.perf_counter() - t0
    return record


def rescore_laws(params: Params, study: BoundStudy, store: CaseStore,
                 selected: Sequence[Mapping[str, Any]] | None = None, same_model: bool = True) -> int:
    """Every law of :data:`~susp_ros.control.CONTROLLERS` run again, with this code and ``params``,
    on each stored solved case (of ``selected``, default all): the record's ``laws`` block (J, G,
    whether it keeps the limits, its ratios) replaced and ``laws_scored_utc`` set; the bound itself
    (J_bound, its sequence, the limits, the starts) is left as it was solved. Seconds per case (no
    optimisation). The number of records rescored. Each case is checked first: passive's run must
    still give the stored J_passive and limits, and the bound's stored sequence (when the record has
    one) its J_bound and ratios, within 1e-9; under a config whose model differs from the study's, or
    is not known to be the same (``same_model`` False), a case without a stored sequence is refused
    (a change that passive does not see, the area box for one, would go unnoticed).

    Raises
    ------
    UserError
        A case whose passive run no longer gives the stored J_passive and limits (within 1e-9): the
        model or the case changed since its bound was solved, so the bound is not this case's.
    """
    from susp_ros.engine.experiment import run

    records = store.records()
    updated: list[dict] = []
    for case in selected if selected is not None else study.cases:
        rec = records.get(case_id(case))
        if rec is None or rec["status"] != "solved":
            continue
        p = _case_params(params, case)
        scenario = str(case["scenario"])
        b = rec["bound"]
        limits = Limits(**b["limits"])
        areas = store.sequence(params, case, rec)
        if areas is None and not same_model:
            raise UserError(f"--rescore-laws: case {rec['case']}: solved under a config with another model (or "
                            "one not recorded) and no stored sequence to check its bound against this one (run "
                            "the study again)")
        metrics = {name: run(p, scenario, name)[1] for name in CONTROLLERS}
        checks = [("passive", metrics["passive"], b["j_passive"], limits)]
        if areas is not None:  # the bound's own sequence must still give the bound
            checks.append(("the bound's sequence", run(p, scenario, ReplayController(p, areas=areas))[1],
                           b["j_bound"], Limits(**{k: rec["replay"][f] for k, f in (
                               ("tire_rms_ratio", "dynamic_tire_load_rms_ratio_max"),
                               ("travel_ratio", "peak_strut_travel_ratio"))})))
        for what, m, j_stored, lim_stored in checks:
            got = Limits.of(m)
            j = float(m["wk_rms_body_acceleration"])
            if not all(abs(a - b_) <= 1e-9 * abs(b_) for a, b_ in ((j, j_stored),
                                                                  (got.tire_rms_ratio, lim_stored.tire_rms_ratio),
                                                                  (got.travel_ratio, lim_stored.travel_ratio))):
                raise UserError(f"--rescore-laws: case {rec['case']}: {what} gives J {j:.9g}, tire load and travel "
                                f"ratios {got.tire_rms_ratio:.9g}, {got.travel_ratio:.9g} against the stored "
                                f"{j_stored:.9g}, {lim_stored.tire_rms_ratio:.9g}, {lim_stored.travel_ratio:.9g}: "
                                "the model or the case changed since the bound was solved (run the study again)")
        b["laws"] = law_table(metrics, b["j_passive"], b["j_bound"], limits)
        rec["laws_scored_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        updated.append(rec)
    for rec in updated:  # written once every case passed its checks: a refusal rewrites nothing
        store.write(rec)
    return len(updated)


def config_digest(config_text: str) -> str:
    """sha256 of a params file's text: the config a study folder was solved under."""
    return hashlib.sha256(config_text.encode()).hexdigest()


def model_digest(config_text: str) -> str | None:
    """sha256 of a params file's values but its ``control`` group: every value a case's bound depends
    on (the plant, the valve, the road, the run; the laws' keys are all in ``control``, and the bound's
    problem reads none of them). None for a text that is not a params mapping."""
    try:
        data = yaml.load(config_text, Loader=YamlValueLoader)
    except yaml.YAMLError:
        return None
    section = model_section(data) or data
    if not isinstance(section, Mapping):
        return None
    model = {k: v for k, v in section.items() if k != "control"}
    return hashlib.sha256(json.dumps(model, sort_keys=True, default=str).encode()).hexdigest()


class CaseStore:
    """The per-case records of a study folder: ``DIR/cases/<case id>.json``, and ``DIR/study.json``
    (the cases, starts, iteration limit and the config's digest: a folder holds one study)."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.cases_dir = self.out / "cases"
        self.manifest = self.out / "study.json"

    @staticmethod
    def identity(study: BoundStudy, config_text: str) -> dict:
        """What must be equal for stored records to belong to ``study``."""
        return {"cases": [case_id(c) for c in study.cases], "starts": list(study.starts), "max_iter": study.max_iter,
                "config_sha256": config_digest(config_text)}

    def open(self, study: BoundStudy, config_text: str, config_name: str, same_config: bool = True) -> dict:
        """Create the folder, or check that it holds this study; the manifest's content.
        ``same_config`` False: a folder of the same cases, starts and limit solved under another
        config is accepted (what :func:`rescore_laws` then checks case by case)."""
        ident = self.identity(study, config_text)
        if not same_config and self.manifest.exists():
            ident.pop("config_sha256")
        if self.out.exists() and not self.manifest.exists():
            if any(self.out.iterdir()):
                raise UserError(f"--out {self.out}: exists and is not a bound study folder (no study.json); "
                                "nothing is overwritten")
        if self.manifest.exists():
            try:
                old = json.loads(self.manifest.read_text())
            except (OSError, ValueError) as exc:
                raise UserError(f"--out {self.out}: study.json unreadable ({exc})") from None
            for key, value in ident.items():
                if old.get(key) != value:
                    raise UserError(f"--out {self.out}: holds another study ({key} differs from {study.path} and "
                                    f"the config); a new --out, or remove the folder")
            return old
        self.cases_dir.mkdir(parents=True, exist_ok=True)
        doc = {"study": study.path, "config": config_name, **ident, "inputs": study.inputs,
               "case_inputs": study.cases, "runs": []}
        write_atomic(self.manifest, json.dumps(doc, indent=1) + "\n")
        return doc

    def note_model(self, config_text: str) -> bool:
        """Record in the manifest the :func:`model_digest` of the config its study was solved under
        (``config_text``, whose digest must be the manifest's), if it has none: what lets
        ``--rescore-laws`` under a config that changes only laws' keys score a case whose record has
        no sequence to replay. True when written."""
        doc = json.loads(self.manifest.read_text())
        digest = model_digest(config_text)
        if (digest is None or "model_sha256" in doc
                or doc.get("config_sha256") != config_digest(config_text)):
            return False
        doc["model_sha256"] = digest
        write_atomic(self.manifest, json.dumps(doc, indent=1) + "\n")
        return True

    def same_model(self, config_text: str) -> bool:
        """Whether ``config_text`` has the model (:func:`model_digest`) the folder's study was solved
        under; False when the manifest does not record it."""
        doc = json.loads(self.manifest.read_text()) if self.manifest.exists() else {}
        return doc.get("model_sha256") is not None and doc["model_sha256"] == model_digest(config_text)

    def adopt_config(self, study: BoundStudy, config_text: str, config_name: str) -> None:
        """Make the folder's study that of this config (after :func:`rescore_laws` checked every
        solved case under it): the manifest's config digest, model digest and name replaced, the
        change listed."""
        doc = json.loads(self.manifest.read_text())
        new = self.identity(study, config_text)["config_sha256"]
        doc.setdefault("config_changes", []).append({
            "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "from_sha256": doc.get("config_sha256"),
            "to_sha256": new, "config": config_name, "why": "--rescore-laws checked every solved case under it"})
        doc["config_sha256"], doc["config"], doc["model_sha256"] = new, config_name, model_digest(config_text)
        write_atomic(self.manifest, json.dumps(doc, indent=1) + "\n")

    def add_run(self, entry: dict) -> None:
        """Append one invocation's timing to the manifest."""
        doc = json.loads(self.manifest.read_text())
        doc.setdefault("runs", []).append(entry)
        write_atomic(self.manifest, json.dumps(doc, indent=1) + "\n")

    def runs(self) -> list[dict]:
        return json.loads(self.manifest.read_text()).get("runs", []) if self.manifest.exists() else []

    def write(self, record: dict) -> None:
        """Store a record: ``cases/<id>.json``, and a solved one's bound sequence as the commands file
        ``cases/<id>.commands.csv`` (``t, area_l, area_r``, what ``sim --commands`` replays; the record
        names it under ``commands``)."""
        record = dict(record)
        seq = record.pop("sequence", None)
        if seq is not None:
            name = f"{record['case']}.commands.csv"
            write_atomic(self.cases_dir / name, commands_csv(np.asarray(seq["t"]), np.asarray(seq["areas"])))
            record["commands"] = name
        write_atomic(self.cases_dir / f"{record['case']}.json", json.dumps(json_safe(record), indent=1) + "\n")

    def sequence(self, params: Params, case: Mapping[str, Any], record: Mapping) -> np.ndarray | None:
        """A stored solved record's bound sequence ((periods + 1) x 2 commanded areas, checked as
        ``sim --commands`` checks a file), or None when the record has none."""
        name = record.get("commands") if record.get("status") == "solved" else None
        if not name:
            return None
        n_periods = int(record["bound"]["periods"])
        cols = read_commands(self.cases_dir / name, "bound study")
        return check_commands(cols, _case_params(params, case), n_periods, f"bound study: {self.cases_dir / name}")

    def records(self) -> dict[str, dict]:
        """Every stored record by case id."""
        out = {}
        if self.cases_dir.is_dir():
            for p in sorted(self.cases_dir.glob("*.json")):
                rec = json.loads(p.read_text())
                out[rec["case"]] = rec
        return out



def gap_closure(j_passive: float, j_bound: float, j_law: float) -> float | None:
    """G of a law on a case, None when the bound's gain is below :data:`GAP_MIN_REL` of J_passive."""
    gap = j_passive - j_bound
    if not gap > GAP_MIN_REL * j_passive:
        return None
    return (j_passive - j_law) / gap


def _case_row(rec: Mapping) -> dict:
    """A case of the summary: inputs, status and, when solved, J_passive, J_bound, the starts and
    every law's J, G and whether it keeps the constraints."""
    inputs = rec["inputs"]
    scenario = str(inputs["scenario"])
    parts = scenario.split(":")
    row: dict[str, Any] = {
        "case": rec["case"], "scenario": scenario,
        "road_class": parts[1] if parts[0] == "iso8608" and len(parts) > 1 else None,
        "speed": inputs.get(SPEED), "mass": inputs.get(MASS), "tau": inputs.get(TAU),
        "inputs": inputs, "status": rec["status"], "reason": rec.get("reason"), "wall_s": rec.get("wall_s"),
    }
    b = rec.get("bound")
    if rec["status"] != "solved" or not b:
        row["starts"] = [{"start": s["start"], "status": s["status"], "iterations": s["iterations"],
                          "wall_s": s["wall_s"], "last_iterate_j": s.get("last_iterate_j"),
                          "hold_periods": s.get("hold_periods", 1)}
                         for s in rec.get("starts") or []]
        return row
    jp, jb = float(b["j_passive"]), float(b["j_bound"])
    row.update({
        "j_passive": jp, "j_bound": jb, "gap_rel": (jp - jb) / jp if jp > 0 else None,
        "g_defined": gap_closure(jp, jb, jp) is not None, "source": b.get("source"),
        "periods": b.get("periods"), "problem_build_s": b.get("problem_build_s"),
        "hold_periods": b.get("hold_periods", 1),  # (records from before holds: a command per period)
        "starts": [{"start": s["start"], "status": s["status"], "iterations": s["iterations"],
                    "hold_periods": s.get("hold_periods", 1),
                    "wall_s": s["wall_s"], "replayed_j": s.get("replayed_j"),
                    "prediction_error": s.get("prediction_error"),
                    "keeps_constraints": s.get("keeps_constraints")} for s in b["starts"]],
        "starts_spread_j": b.get("starts_spread_j"),
        "laws": {name: {"j": float(law["j"]), "keeps_constraints": bool(law["keeps_constraints"]),
                        "g": gap_closure(jp, jb, float(law["j"]))}
                 for name, law in b["laws"].items()},
    })
    return row


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def summarize(study: BoundStudy, records: Mapping[str, Mapping], runs: Sequence[Mapping] = (),
              selected: int | None = None) -> dict:
    """The content of ``summary.json``: the counts (cases of the study file, stored, solved,
    unsolved, failed, not run), per law the mean and worst (least) G over the solved cases where G
    is defined (all of them; and those where the law keeps the constraints), the cases where it
    breaks them, and any case where a law keeps them with a J below the bound's (the bound is then
    not the best); whether the bound itself reaches the Wk road target (J_bound <= 0.85 J_passive:
    the largest ratio and the cases where it does not, whose Wk target for a law becomes "within 10 %
    of J_bound"); and every case's row."""
    ids = [case_id(c) for c in study.cases]
    rows = [_case_row(records[i]) for i in ids if i in records]
    solved = [r for r in rows if r["status"] == "solved"]
    defined = [r for r in solved if r["g_defined"]]
    laws = list(dict.fromkeys([*CONTROLLERS, *(n for r in solved for n in r["laws"])]))
    per_law: dict[str, dict] = {}
    for name in laws:
        have = [r for r in defined if name in r["laws"]]
        gs = [r["laws"][name]["g"] for r in have]
        kept = [r["laws"][name]["g"] for r in have if r["laws"][name]["keeps_constraints"]]
        per_law[name] = {
            "cases": len(gs), "mean_g": _mean(gs), "worst_g": min(gs) if gs else None,
            "best_g": max(gs) if gs else None,
            "breaks_constraints": sum(not r["laws"][name]["keeps_constraints"] for r in solved if name in r["laws"]),
            "cases_keeping": len(kept), "mean_g_keeping": _mean(kept), "worst_g_keeping": min(kept) if kept else None,
            "below_bound_keeping": [r["case"] for r in solved if name in r["laws"]
                                    and r["laws"][name]["keeps_constraints"]
                                    and r["laws"][name]["j"] < r["j_bound"] * (1.0 - 1e-9)],
        }
    wk_limit = dict(RATIO_TARGETS)["wk_rms_body_acceleration"]
    ratios = {r["case"]: r["j_bound"] / r["j_passive"] for r in solved if r["j_passive"] > 0}
    spreads = [r["starts_spread_j"] for r in solved if r["starts_spread_j"] is not None]
    walls = [float(r["wall_s"]) for r in rows if r.get("wall_s") is not None]
    return {
        "study": study.path,
        "starts": list(study.starts),
        "max_iter": study.max_iter,
        "lagged_hold": study.lagged_hold,
        "lagged_starts": None if study.lagged_starts is None else list(study.lagged_starts),
        "cases_in_study": len(ids),
        "cases_selected": len(ids) if selected is None else min(selected, len(ids)),
        "cases_stored": len(rows),
        "solved": len(solved),
        "unsolved": sum(r["status"] == "unsolved" for r in rows),
        "errors": sum(r["status"] == "error" for r in rows),
        "not_run": len(ids) - len(rows),
        "whole_study": len(rows) == len(ids),
        "g_defined_cases": len(defined),
        "g_undefined_cases": [r["case"] for r in solved if not r["g_defined"]],
        "gap_min_rel": GAP_MIN_REL,
        "g_rule": "G = (J_passive - J_law) / (J_passive - J_bound); undefined when J_passive - J_bound < "
                  f"{GAP_MIN_REL:g} J_passive; worst = the least G",
        "starts_spread_j": {"max": max(spreads) if spreads else None, "mean": _mean(spreads)},
        "wk_target": {"ratio": wk_limit, "j_bound_ratio_max": max(ratios.values()) if ratios else None,
                      "out_of_reach": [c for c, q in ratios.items() if q > wk_limit]},
        "case_wall_s": {"sum": sum(walls), "mean": _mean(walls), "max": max(walls) if walls else None},
        "runs": list(runs),
        "laws": per_law,
        "cases": rows,
    }


def _g(value) -> str:
    return "-" if value is None else f"{value:+.3f}"


def _pct(value) -> str:
    return "-" if value is None else f"{value:+.2f} %"


def _case_label(r: Mapping) -> str:
    bits = [r["scenario"]]
    if r["speed"] is not None:
        bits.append(f"{float(r['speed']):g} m/s")
    if r["mass"] is not None:
        bits.append(f"{float(r['mass']) / 1000:g} t")
    if r["tau"] is not None:
        bits.append(f"tau {1000 * float(r['tau']):g} ms")
    dur = r["inputs"].get("road.duration")
    if dur is not None:
        bits.append(f"{float(dur):g} s")
    return ", ".join(bits)


def markdown(summary: Mapping, png: str | None) -> str:
    """``report.md`` from :func:`summarize`'s content."""
    s = summary
    laws = s["laws"]
    runs = s["runs"]
    label = {r["case"]: _case_label(r) for r in s["cases"]}
    wall = sum(float(r.get("wall_s", 0.0)) for r in runs)
    lines = [
        "# The bound study: every law against the best command sequence found",
        "",
        f"Study `{s['study']}`: **{s['cases_stored']} of its {s['cases_in_study']} cases** "
        + ("(the whole study file)" if s["whole_study"] else "(**not the whole study file**: "
           f"{s['not_run']} cases not run)")
        + f"; {s['solved']} solved, {s['unsolved']} that IPOPT could not solve, {s['errors']} failed. "
        f"Starts {', '.join(s['starts'])}; IPOPT at most {s['max_iter']} iterations per start."
        + ("" if s.get("lagged_hold", 1) == 1 and not s.get("lagged_starts") else
           f" A case whose valve lags: starts {', '.join(s.get('lagged_starts') or s['starts'])} and its "
           f"ideal-valve twin's bound sequence, each command held over {s.get('lagged_hold', 1)} periods "
           "(what each stored case was solved with is in its row below)."),
        "",
        f"{s['g_rule']}. G = 1: the law reaches the bound; 0: passive; < 0: worse than passive. "
        "The bound is a local optimiser's best sequence (replayed through the engine), not a proof of optimality; "
        "the constraints are passive's dynamic tire load RMS (either tire) and peak strut travel on the same case. "
        "A law marked `*` breaks them on that case: its G is shown but it buys comfort the bound may not.",
        "",
        f"Wall time: {wall:.0f} s over {len(runs)} invocation(s) "
        + ", ".join(f"{r.get('cases_run', 0)} cases on {r.get('workers', '?')} workers in "
                    f"{float(r.get('wall_s', 0)):.0f} s (from {r.get('started_utc', '?')})" for r in runs)
        + f"; per case {s['case_wall_s']['mean'] or 0:.0f} s on average, {s['case_wall_s']['max'] or 0:.0f} s at most "
        "(one worker, one thread; the machine is shared with other sessions, so these are not clean timings).",
        "",
        "## Per law, over the cases where G is defined",
        "",
        f"{s['g_defined_cases']} of the {s['solved']} solved cases have G defined"
        + (f" (undefined, the bound within {100 * s['gap_min_rel']:g} % of J_passive, on "
           f"{'; '.join(label[c] for c in s['g_undefined_cases'])})" if s["g_undefined_cases"] else "") + ".",
        "",
        "| law | cases | mean G | worst G | best G | breaks the constraints in | mean / worst G where it keeps them |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, e in laws.items():
        lines.append(f"| `{name}` | {e['cases']} | {_g(e['mean_g'])} | {_g(e['worst_g'])} | {_g(e['best_g'])} "
                     f"| {e['breaks_constraints']}/{s['solved']} | {_g(e['mean_g_keeping'])} / "
                     f"{_g(e['worst_g_keeping'])} ({e['cases_keeping']} cases) |")
    wrong = {n: e["below_bound_keeping"] for n, e in laws.items() if e["below_bound_keeping"]}
    lines += ["", ("**The bound is not the best on some cases**: a law keeps the constraints with a lower J: "
                   + "; ".join(f"`{n}` on {'; '.join(label[x] for x in c)}" for n, c in wrong.items())) if wrong else
              "No law keeps the constraints with a J below the bound's on any solved case.", ""]
    sp = s["starts_spread_j"]
    if sp["max"] is not None:
        lines += [f"Spread of the starts' replayed J (max - min over the starts' replayed sequences, a start "
                  f"stopped at its iteration limit included) per case: "
                  f"mean {sp['mean']:.3g}, largest {sp['max']:.3g} m/s^2.", ""]
    wk = s["wk_target"]
    if wk["j_bound_ratio_max"] is not None:
        out = wk["out_of_reach"]
        lines += [f"The Wk road target (Wk RMS <= {wk['ratio']:g} x passive) against the bound: J_bound / J_passive "
                  f"at most {wk['j_bound_ratio_max']:.3f}; "
                  + (f"out of the bound's reach on {len(out)} cases ({'; '.join(label[c] for c in out)}), where a "
                     "law's Wk target becomes within 10 % of J_bound." if out else
                     "within the bound's reach on every solved case."), ""]
    if png:
        lines += ["## G against speed", "", f"![G against speed per ISO 8608 class]({png})", ""]
    bumps = s.get("bumps") or []
    if bumps:
        lines += ["## The bumps: can any sequence meet the paper's 16 targets?", "",
                  "The worst margin of the 16 targets of the paper's Tables 2 and 3 minimised over commanded-area "
                  "sequences held over blocks (`python -m susp_ros.bound bumps`, `bash scripts/bound_bumps.sh`; "
                  "< 0: all met), replayed through the engine. A local optimiser: the best found.", "",
                  "| run | valve tau | tire | run length | hold | best worst margin | all met | blocked by | starts: "
                  "status, iterations, own margin -> replayed |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for b in bumps:
            starts = "; ".join(f"{x['start']}: {x['status']}, {x['iterations']}, "
                               f"{_pct(x['start_margin_pct'])} -> {_pct(x['replayed_margin_pct'])}"
                               for x in b["starts"])
            result = (f"{b['best_margin_pct']:+.2f} % | {'yes' if b['all_met'] else 'no'} | {', '.join(b['blocking'])}"
                      if b["status"] == "solved" else "**unsolved** (IPOPT converged from no start) | - | -")
            lines.append(f"| `{b['name']}` | {1000 * b['valve_time_constant_s']:g} ms | {b['tire_contact']} | "
                         f"{b['duration_s']:g} s | {b['hold_periods']} periods | {result} | {starts} |")
        lines.append("")
    curves = s.get("preview") or []
    if curves:
        lines += ["## The value of the road ahead", "",
                  "The receding-horizon sequence with h seconds of road known (`python -m susp_ros.bound preview`, "
                  "`bash scripts/bound_preview.sh`; each case's folder has its table, plot and sequences): "
                  "G = (J_passive - J_h) / (J_passive - J_bound), `*` where its replay breaks passive's limits.", "",
                  "| case | " + " | ".join(f"h {h:g} s" for h in PREVIEW_HORIZONS) + " | folder |",
                  "|---|" + "---|" * len(PREVIEW_HORIZONS) + "---|"]
        for c in curves:
            by_h = {r["horizon_s"]: r for r in c["horizons"]}
            cells = ["not run" if h not in by_h else
                     f"{_g(by_h[h]['gap_closure'])}{'' if by_h[h]['keeps_constraints'] else ' *'}"
                     for h in PREVIEW_HORIZONS]
            i = c["inputs"]
            label = c["case"] if not i else _case_label({"inputs": i, "scenario": i["scenario"], "speed": i.get(SPEED),
                                                         "mass": i.get(MASS), "tau": i.get(TAU)})
            lines.append(f"| {label} | " + " | ".join(cells) + f" | `preview/{c['case']}/` |")
        lines.append("")
    lines += ["## Per case", "",
              "J in m/s^2 (Wk-weighted RMS body acceleration); each law's cell is J / G, `*` when it breaks the "
              "constraints; spread = max - min of the starts' replayed J.", ""]
    names = list(laws)
    lines += ["| case | status | J_passive | J_bound | spread | " + " | ".join(f"`{n}`" for n in names) + " |",
              "|---|---|---|---|---|" + "---|" * len(names)]
    for r in s["cases"]:
        if r["status"] != "solved":
            lines.append(f"| {_case_label(r)} | **{r['status']}**: {r['reason']} | | | |" + " |" * len(names))
            continue
        cells = []
        for n in names:
            law = r["laws"].get(n)
            cells.append("-" if law is None else
                         f"{law['j']:.4g} / {_g(law['g'])}{'' if law['keeps_constraints'] else ' *'}")
        spread = "-" if r["starts_spread_j"] is None else f"{r['starts_spread_j']:.2g}"
        lines.append(f"| {_case_label(r)} | solved: {r['source']} | {r['j_passive']:.4g} | {r['j_bound']:.4g} "
                     f"| {spread} | "
                     + " | ".join(cells) + " |")
    lines += ["", "## Starts and timings per case", "",
              "| case | periods | hold | build [s] | starts: status, iterations, wall [s], replayed J "
              "| case wall [s] |",
              "|---|---|---|---|---|---|"]
    for r in s["cases"]:
        if r["status"] != "solved":
            st = "; ".join(f"{x['start']}: {x['status']}, {x['iterations']}, {x['wall_s']:.0f}, last iterate J "
                           + ("-" if x["last_iterate_j"] is None else f"{x['last_iterate_j']:.5g}")
                           for x in r.get("starts") or [])
            hold = max((x["hold_periods"] for x in r.get("starts") or []), default=1)
            lines.append(f"| {_case_label(r)} | | {hold} | | {r['status']}{': ' + st if st else ''} "
                         f"| {r['wall_s'] or 0:.0f} |")
            continue
        st = "; ".join(f"{x['start']}: {x['status']}, {x['iterations']}, {x['wall_s']:.0f}, "
                       + ("-" if x["replayed_j"] is None else f"{x['replayed_j']:.5g}") for x in r["starts"])
        lines.append(f"| {_case_label(r)} | {r['periods']} | {r['hold_periods']} | {r['problem_build_s']:.0f} | {st} "
                     f"| {r['wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


def plot_g_vs_speed(summary: Mapping, path: Path) -> bool:
    """G against speed, a column per ISO 8608 class and a row per valve time constant, a line per law
    (mean over the cases at that speed: loads, seeds); hollow markers where the law breaks the
    constraints on some of them. False (no file) when no solved road case has G defined."""
    rows = [r for r in summary["cases"] if r["status"] == "solved" and r["g_defined"] and r["road_class"]
            and r["speed"] is not None]
    if not rows:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    classes = sorted({r["road_class"] for r in rows})
    taus = sorted({r["tau"] for r in rows}, key=lambda t: -1.0 if t is None else float(t))
    laws = [n for n in summary["laws"] if n != "passive"]
    fig, axes = plt.subplots(len(taus), len(classes), figsize=(3.8 * len(classes) + 1.5, 3.2 * len(taus) + 0.8),
                             squeeze=False, sharex=True, sharey=True)
    cmap = plt.get_cmap("tab10")
    low = 0.0
    for i, tau in enumerate(taus):
        for j, cls in enumerate(classes):
            ax = axes[i][j]
            for k, name in enumerate(laws):
                sel = [r for r in rows if r["road_class"] == cls and r["tau"] == tau and name in r["laws"]]
                speeds = sorted({float(r["speed"]) for r in sel})
                if not speeds:
                    continue
                mean = [_mean([r["laws"][name]["g"] for r in sel if float(r["speed"]) == v]) for v in speeds]
                broken = [any(not r["laws"][name]["keeps_constraints"] for r in sel if float(r["speed"]) == v)
                          for v in speeds]
                low = min(low, *mean)
                color = cmap(k % 10)
                ax.plot(speeds, mean, color=color, lw=1, label=name)
                ax.scatter(speeds, mean, s=18, edgecolors=color,
                           facecolors=["none" if b else color for b in broken], zorder=3)
            ax.axhline(1.0, color="k", lw=0.6, ls="--")
            ax.axhline(0.0, color="k", lw=0.4)
            ax.grid(True, lw=0.3)
            if i == 0:
                ax.set_title(f"ISO 8608 class {cls}", fontsize=9)
            if j == 0:
                label = "config" if tau is None else f"{1000 * float(tau):g} ms"
                ax.set_ylabel(f"G, valve tau {label}", fontsize=8)
            if i == len(taus) - 1:
                ax.set_xlabel("speed [m/s]", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0][0].set_ylim(max(low, -3.0) - 0.1, 1.15)
    axes[0][-1].legend(fontsize=6, loc="lower right")
    fig.suptitle("Gap closure G against speed (mean over loads and seeds; hollow: breaks the constraints on "
                 "some case; below -3 off the plot)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return True


#: The horizons of the preview table of report.md (bash scripts/bound_preview.sh's) [s]
PREVIEW_HORIZONS = (0.1, 0.25, 0.5, 1.0)


def preview_curves(folder: Path, records: Mapping[str, Mapping]) -> list[dict]:
    """The ``bound preview`` runs stored under ``folder`` (``<case id>/preview.json``): per case its
    id, the study inputs its settings name (from the case's record in ``records``, when the folder
    is a study case's) and per horizon h, G, whether it keeps passive's limits and the tire load ratio."""
    out = []
    for p in sorted(Path(folder).glob("*/preview.json")):
        doc = json.loads(p.read_text())
        record = records.get(p.parent.name)
        inputs = record["inputs"] if record is not None else None
        rows = [{"horizon_s": r["horizon_s"], "gap_closure": r["gap_closure"], "j": r["j"],
                 "keeps_constraints": r["keeps_constraints"], "tire_price": r["tire_price"],
                 "tire_rms_ratio": r["tire_rms_ratio"] / doc["limits"]["tire_rms_ratio"]} for r in doc["horizons"]]
        out.append({"case": p.parent.name, "inputs": inputs, "j_passive": doc["j_passive"], "j_bound": doc["j_bound"],
                    "every": doc["every"], "tail_s": doc["tail_s"], "tire_price": doc["tire_price"],
                    "complete": doc["complete"], "horizons": rows})
    return out


def bump_results(folder: Path) -> list[dict]:
    """The ``bound bumps`` results stored under ``folder`` (``<name>/bumps.json``, by
    ``scripts/bound_bumps.sh``): per run its name, status (``unsolved``: IPOPT converged from no
    start, no result), valve time constant, tire contact, hold, the best worst margin found [%],
    whether all 16 targets are met, what blocks it and each start's status and replayed margin."""
    out = []
    for p in sorted(Path(folder).glob("*/bumps.json")):
        doc = json.loads(p.read_text())
        solved = doc.get("status", "solved") == "solved"
        out.append({"name": p.parent.name, "status": doc.get("status", "solved"), "reason": doc.get("reason"),
                    "valve_time_constant_s": doc["valve_time_constant_s"],
                    "tire_contact": doc["tire_contact"], "duration_s": doc["duration_s"],
                    "hold_periods": doc["hold_periods"], "best_margin_pct": doc["best_margin_pct"] if solved else None,
                    "all_met": doc["all_met"] if solved else None, "blocking": doc.get("blocking", []),
                    "best_source": doc.get("best_source"),
                    "starts": [{k: s.get(k) for k in ("start", "status", "iterations", "wall_s", "start_margin_pct",
                                                      "replayed_margin_pct")} for s in doc["starts"]]})
    return out


def write_report(study: BoundStudy, store: CaseStore, selected: int | None = None, plot: bool = True) -> dict:
    """``summary.json``, ``report.md`` and ``g_vs_speed.png`` of the stored records in the store's
    folder; returns the summary."""
    records = store.records()
    summary = summarize(study, records, store.runs(), selected)
    summary["preview"] = preview_curves(store.out / "preview", records)
    summary["bumps"] = bump_results(store.out / "bumps")
    png = None
    if plot and plot_g_vs_speed(summary, store.out / "g_vs_speed.png"):
        png = "g_vs_speed.png"
    write_atomic(store.out / "summary.json", json.dumps(json_safe(summary), indent=1, allow_nan=False) + "\n")
    write_atomic(store.out / "report.md", markdown(summary, png))
    return summary
