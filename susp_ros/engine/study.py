"""Studies over many runs: a grid of (scenario, controller, parameter values), one row per run.

Pure (no Dask): :mod:`susp_ros.sweep` maps :func:`run_batch` over a Dask cluster, ``sim --set``
and ``python -m susp_ros.tune`` use the same parsing and the same rows, so one set of inputs gives one
set of numbers wherever it runs.

A row holds the inputs under the names they were given (``scenario``, ``controller``, each
``--set`` key such as ``road.speed``), every metric of the metrics JSON flattened with dotted
names (``body_acceleration.rms``, ..., ``wk_rms_body_acceleration``), ``wall_s`` (the run's own
wall time) and ``error`` (None, or the one-line reason a run was refused or failed: such a run
is a row, not a lost study).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from susp_ros.control import CONTROLLERS
from susp_ros.engine.experiment import run
from susp_ros.errors import InputError, SuspRosError
from susp_ros.model.params import Params, YamlValueLoader, with_overrides
from susp_ros.model.scenarios import make_road

INPUT_COLUMNS = ("scenario", "controller")


def parse_value(text: str) -> Any:
    """A ``--set`` value as the params file would read it (YAML scalar or flow list; a finite number in
    any decimal or exponent form: ``3e6``, ``3.0e6``, ``3.0e+6``)."""
    try:
        return yaml.load(text, Loader=YamlValueLoader)
    except yaml.YAMLError:
        return text


def _split_values(text: str) -> list[str]:
    """``V1,V2,...`` split on commas outside brackets (a value may be a list: ``[1, 2]``)."""
    out, depth, cur = [], 0, ""
    for ch in text:
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
            continue
        depth += ch == "["
        depth -= ch == "]"
        cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def parse_sets(items: Iterable[str], params: Params, *, single: bool = False) -> dict[str, list]:
    """``KEY=V1,V2,...`` items -> {key: [values]}, each value checked against the params rules.

    ``single``: one value per key (``sim --set``). Raises InputError (one line naming the item,
    the key or the value and the rule) for a malformed item, a repeated or unknown key, or a
    value the config would refuse.
    """
    sets: dict[str, list] = {}
    for item in items:
        key, eq, rest = str(item).partition("=")
        key = key.strip()
        if not eq or not key or not rest.strip():
            raise InputError(f"--set {item!r}: must be KEY=VALUE{'' if single else '[,VALUE...]'} (e.g. road.speed=12)")
        if key in sets:
            raise InputError(f"--set {key}: given twice")
        texts = [rest.strip()] if single else _split_values(rest)
        if any(t == "" for t in texts):
            raise InputError(f"--set {item!r}: empty value")
        values = [parse_value(t) for t in texts]
        for value in values:
            with_overrides(params, {key: value})  # ConfigError names the key and the rule
        sets[key] = values
    return sets


def check_names(scenarios: Sequence[str], controllers: Sequence[str], params: Params) -> None:
    """InputError for an unknown controller or a scenario the road factory refuses."""
    for c in controllers:
        if c not in CONTROLLERS:
            raise InputError(f"--controllers {c!r}: must be one of {', '.join(sorted(CONTROLLERS))}")
    for s in scenarios:
        make_road(params, s)


def grid(scenarios: Sequence[str], controllers: Sequence[str], sets: Mapping[str, Sequence]) -> list[dict]:
    """The product of the lists, as run specs {scenario, controller, key: value, ...}, in order."""
    keys = list(sets)
    specs = []
    for scenario, controller, *values in itertools.product(scenarios, controllers, *(sets[k] for k in keys)):
        specs.append({"scenario": scenario, "controller": controller, **dict(zip(keys, values, strict=True))})
    return specs


def flatten(metrics: Mapping, prefix: str = "") -> dict[str, Any]:
    """Nested metrics -> {dotted name: number}; lists become name.0, name.1, ..."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                out[f"{name}.{i}"] = v
        else:
            out[name] = value
    return out


def unflatten(row: Mapping[str, Any]) -> dict:
    """The inverse of :func:`flatten`: {dotted name: value} -> nested dicts (a row's metrics
    come back as the metrics JSON has them; input keys such as ``road.speed`` nest too)."""
    nested: dict = {}
    for key, value in row.items():
        *groups, last = key.split(".")
        d = nested
        for g in groups:
            d = d.setdefault(g, {})
            if not isinstance(d, dict):
                raise ValueError(f"{key}: {g} is both a value and a group")
        d[last] = value
    return nested


def run_one(params: Params, spec: Mapping[str, Any], duration_s: float | None = None) -> dict[str, Any]:
    """One row: the spec's inputs, the run's flattened metrics, its wall time and error (or None)."""
    row: dict[str, Any] = dict(spec)
    started = time.perf_counter()
    try:
        overrides = {k: v for k, v in spec.items() if k not in INPUT_COLUMNS}
        p = with_overrides(params, overrides) if overrides else params
        _, metrics = run(p, spec["scenario"], spec["controller"], duration_s=duration_s)
        for name, value in flatten(metrics).items():
            row[name] = None if value is None else (float(value) if isinstance(value, (int, float)) else value)
        row["error"] = None
    except (SuspRosError, ValueError, FloatingPointError) as exc:
        row["error"] = " ".join(str(exc).split()) or type(exc).__name__
    row["wall_s"] = time.perf_counter() - started
    return row


def run_batch(params: Params, specs: Sequence[Mapping[str, Any]], duration_s: float | None = None) -> list[dict]:
    """:func:`run_one` for each spec, in order (one Dask task)."""
    return [run_one(params, spec, duration_s) for spec in specs]


def batches(specs: Sequence[dict], size: int) -> list[list[dict]]:
    """``specs`` in consecutive batches of ``size`` (the last may be shorter)."""
    if size < 1:
        raise InputError(f"--batch must be >= 1 (got {size})")
    return [list(specs[i : i + size]) for i in range(0, len(specs), size)]


def default_batch_size(n_runs: int, n_workers: int) -> int:
    """About 20 tasks per worker: small enough that the workers finish together and a lost worker
    costs little, large enough that the per-task overhead (a few ms) stays far below the runs'
    own time (tens of ms each)."""
    return max(1, math.ceil(n_runs / max(1, 20 * n_workers)))


# -- study files -----------------------------------------------------------------------------------

STUDY_KEYS = ("controllers", "grids")
GRID_KEYS = ("roads", "scenarios", "set")
ROAD_KEYS = ("classes", "seeds")


def _as_list(value: Any, where: str, *, scalars: bool = True) -> list:
    """``value`` as a non-empty list (a scalar is a list of one); ``scalars``: no item a list
    (a params value may be one: ``control.q: [[1, 1, 1, 1, 1]]``)."""
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    if not items or any(v is None or isinstance(v, Mapping) or scalars and isinstance(v, list) for v in items):
        raise InputError(f"{where}: must be a value or a non-empty list of values")
    return items


def _unknown(mapping: Mapping, allowed: Sequence[str], where: str) -> None:
    extra = [str(k) for k in mapping if k not in allowed]
    if extra:
        raise InputError(f"{where}{extra[0]}: unknown key (allowed: {', '.join(allowed)})")


def study_specs(data: Any, params: Params) -> tuple[list[dict], list[str]]:
    """Run specs of a study (the parsed YAML of a study file) and its input columns, in order.

    The study names ``controllers`` and ``grids``: each grid (by name) lists ``scenarios`` and/or
    ``roads`` (``classes`` x ``seeds`` of ISO 8608, expanded to ``iso8608:<class>:<seed>``, class
    first), and ``set``: params keys with their values. A grid is the product
    scenarios x controllers x set values (:func:`grid`); the study is its grids one after
    the other. InputError (one line naming the key) for anything the sweep would refuse.
    """
    if not isinstance(data, Mapping):
        raise InputError("must be a mapping with the keys controllers, grids")
    _unknown(data, STUDY_KEYS, "")
    for key in STUDY_KEYS:
        if key not in data:
            raise InputError(f"{key}: missing")
    controllers = [str(c) for c in _as_list(data["controllers"], "controllers")]
    grids = data["grids"]
    if not isinstance(grids, Mapping) or not grids:
        raise InputError("grids: must be a mapping of grid names to grids")
    specs: list[dict] = []
    inputs: list[str] = list(INPUT_COLUMNS)
    for name, part in grids.items():
        where = f"grids.{name}"
        if not isinstance(part, Mapping):
            raise InputError(f"{where}: must be a mapping with scenarios, roads and/or set")
        _unknown(part, GRID_KEYS, f"{where}.")
        scenarios = [str(s) for s in _as_list(part["scenarios"], f"{where}.scenarios")] if "scenarios" in part else []
        if "roads" in part:
            roads = part["roads"]
            if not isinstance(roads, Mapping):
                raise InputError(f"{where}.roads: must be a mapping with classes and seeds")
            _unknown(roads, ROAD_KEYS, f"{where}.roads.")
            for key in ROAD_KEYS:
                if key not in roads:
                    raise InputError(f"{where}.roads.{key}: missing")
            classes = _as_list(roads["classes"], f"{where}.roads.classes")
            seeds = _as_list(roads["seeds"], f"{where}.roads.seeds")
            scenarios += [f"iso8608:{c}:{s}" for c in classes for s in seeds]
        if not scenarios:
            raise InputError(f"{where}: names no scenario (give scenarios or roads)")
        try:
            check_names(scenarios, controllers, params)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
        sets = part.get("set") or {}
        if not isinstance(sets, Mapping):
            raise InputError(f"{where}.set: must be a mapping of params keys to values")
        values = {str(k): _as_list(v, f"{where}.set.{k}", scalars=False) for k, v in sets.items()}
        for key, vals in values.items():
            for v in vals:
                try:
                    with_overrides(params, {key: v})
                except SuspRosError as exc:
                    raise InputError(f"{where}.set.{' '.join(str(exc).split())}") from None
        specs += grid(scenarios, controllers, values)
        inputs += [k for k in values if k not in inputs]
    return specs, inputs


def load_study(path: str | Path, params: Params) -> tuple[list[dict], list[str]]:
    """:func:`study_specs` of the study file ``path``; InputError naming the file and the key."""
    path = Path(path)
    try:
        data = yaml.load(path.read_text(), Loader=YamlValueLoader)  # the params file's numbers
    except OSError as exc:
        raise InputError(f"--study {path}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    except yaml.YAMLError as exc:
        raise InputError(f"--study {path}: not YAML ({' '.join(str(exc).split())[:160]})") from None
    try:
        return study_specs(data, params)
    except InputError as exc:
        raise InputError(f"--study {path}: {exc}") from None
