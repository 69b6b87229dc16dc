"""Parameters of the connected hydropneumatic half vehicle (docs/model.md section 7).

One frozen dataclass per group, validated on construction; :func:`load_params`
reads ``config/params.yaml`` (ROS 2 params-file layout) and refuses unknown,
missing, non-numeric and out-of-range values with a :class:`ConfigError` whose
message names the key and the rule.

Physical limits beyond the type rules: ``road.speed`` at most 50 m/s and
``road.bump_height`` at most 0.5 m (:data:`susp_ros.model.road.MAX_SPEED_MPS`,
:data:`~susp_ros.model.road.MAX_OBSTACLE_HEIGHT_M`); ``sim.control_rate`` at least
200 Hz (the Wk-weighted RMS of the metrics interpolates from there, ``metrics.MIN_SIGNAL_FS_HZ``);
``sim.substeps`` at most :data:`MAX_SUBSTEPS`.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import re
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from susp_ros.model.road import MAX_OBSTACLE_HEIGHT_M, MAX_SPEED_MPS
from susp_ros.model.rules import ConfigError, Rule, markdown_cell, short_repr

__all__ = [
    "ConfigError",
    "VehicleParams",
    "StrutParams",
    "GasParams",
    "ValveParams",
    "RoadParams",
    "SimParams",
    "ControlParams",
    "HYBRID_LAWS",
    "HYBRID_TERMS",
    "KNEES_OFF",
    "hybrid_law_terms",
    "hybrid_law_values",
    "Params",
    "default_config_path",
    "markdown_table",
    "YamlValueLoader",
    "is_ros_layout",
    "load_params",
    "model_section",
    "read_params_file",
    "params_from_dict",
    "params_to_dict",
    "with_overrides",
]


#: Largest ``sim.substeps`` (RK4 steps per control period): 10 MHz integration at 1 kHz control.
MAX_SUBSTEPS = 10000


def _key_text(key: Any) -> str:
    """A key as the message shows it: plain if it is a simple name, else quoted (so one line)."""
    return key if isinstance(key, str) and key.isidentifier() else short_repr(key, 40)


def _f(rule: Rule, description: str, unit: str = "") -> Any:
    """A parameter field: its :class:`~susp_ros.model.rules.Rule`, description and unit as metadata."""
    return field(metadata={"rule": rule, "description": description, "unit": unit})


class _Group:
    GROUP = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            f.metadata["rule"].check(f"{self.GROUP}.{f.name}", getattr(self, f.name))
        for f in fields(self):  # normalise numbers to float, vectors to tuples
            value = getattr(self, f.name)
            kind = f.metadata["rule"].kind
            if kind == "number":
                object.__setattr__(self, f.name, float(value))
            elif kind == "list":
                object.__setattr__(self, f.name, tuple(float(v) for v in value))


_POS, _NONNEG = Rule.positive(), Rule.nonnegative()


@dataclass(frozen=True)
class VehicleParams(_Group):
    """Masses, geometry and tires (paper Table 1)."""

    GROUP = "vehicle"
    half_track: float = _f(_POS, "lateral distance a from body centre to each strut", "m")
    body_mass: float = _f(_POS, "sprung mass m_b", "kg")
    roll_inertia: float = _f(_POS, "body roll inertia J", "kg m^2")
    wheel_mass: float = _f(_POS, "unsprung mass m_w per wheel", "kg")
    tire_stiffness: float = _f(_POS, "linear tire stiffness K_t", "N/m")
    gravity: float = _f(_POS, "gravitational acceleration g", "m/s^2")
    tire_contact: str = _f(
        Rule.one_of(("linear", "unilateral")),
        "tire force K_t (z_r - z_w): linear = also in tension (the paper's); unilateral = no tension, a wheel "
        "off the road flies until it lands",
        "",
    )


@dataclass(frozen=True)
class StrutParams(_Group):
    """Cylinder geometry and end stops."""

    GROUP = "strut"
    bore: float = _f(_POS, "cylinder bore D", "m")
    rod: float = _f(_POS, "piston rod diameter d (< D)", "m")
    stroke_limit: float = _f(_POS, "stroke either way from equilibrium before the end stop", "m")
    end_stop_stiffness: float = _f(_POS, "end-stop stiffness beyond the stroke limit", "N/m")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rod >= self.bore:
            raise ConfigError(f"strut.rod: must be smaller than strut.bore (got {self.rod} >= {self.bore})")


@dataclass(frozen=True)
class GasParams(_Group):
    """Accumulators (docs/model.md section 2)."""

    GROUP = "gas"
    precharge_pressure: float = _f(_POS, "balance pressure P0 at gas volume V0", "Pa")
    gas_volume: float = _f(_POS, "gas volume V0 of each accumulator at P0", "m^3")
    polytropic_exponent: float = _f(Rule.between(1.0, 1.67), "polytropic exponent n", "")
    topology: str = _f(Rule.one_of(("connected", "independent")), "hydraulic topology", "")


@dataclass(frozen=True)
class ValveParams(_Group):
    """Oil, valve block (CVDTV) and pipes (docs/model.md section 2)."""

    GROUP = "valve"
    oil_density: float = _f(_POS, "oil density rho", "kg/m^3")
    orifice_cd: float = _f(Rule.between(1e-3, 1.0), "discharge coefficient c_z of the damping orifice", "")
    check_valve_cd: float = _f(Rule.between(1e-3, 1.0), "discharge coefficient c_d of the check valve", "")
    nominal_orifice_area: float = _f(_POS, "passive orifice area A_nominal", "m^2")
    check_valve_area: float = _f(_NONNEG, "check valve area A_d (open for s_dot > 0)", "m^2")
    orifice_area_min: float = _f(_POS, "smallest commandable orifice area A_min", "m^2")
    orifice_area_max: float = _f(_POS, "largest commandable orifice area A_max", "m^2")
    pipe_diameter: float = _f(_POS, "pipe inner diameter d_g", "m")
    pipe_length_1: float = _f(_NONNEG, "bore-side pipe length l_g1", "m")
    pipe_length_2: float = _f(_NONNEG, "annulus-side pipe length l_g2", "m")
    friction_factor: float = _f(_NONNEG, "Darcy friction factor lambda (constant model)", "")
    friction_model: str = _f(Rule.one_of(("constant", "reynolds")), "pipe friction model", "")
    oil_viscosity: float = _f(_POS, "kinematic viscosity nu (reynolds model)", "m^2/s")
    time_constant: float = _f(
        Rule.between(0.0, 0.5),
        "first-order lag tau of the applied orifice area behind its command; 0 = ideal valve (the paper's)",
        "s",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.orifice_area_min <= self.nominal_orifice_area <= self.orifice_area_max:
            raise ConfigError(
                "valve.nominal_orifice_area: must lie in [valve.orifice_area_min, valve.orifice_area_max] "
                f"(got {self.nominal_orifice_area} not in [{self.orifice_area_min}, {self.orifice_area_max}])"
            )


@dataclass(frozen=True)
class RoadParams(_Group):
    """Sine bump scenarios (docs/model.md section 8)."""

    GROUP = "road"
    speed: float = _f(_POS, "vehicle speed over the road", "m/s")
    bump_height: float = _f(_POS, "sine bump height h", "m")
    bump_length: float = _f(_POS, "sine bump length L", "m")
    first_bump_time: float = _f(_NONNEG, "time the left wheel reaches the bump", "s")
    second_bump_time: float = _f(_NONNEG, "time the right wheel reaches the bump in different_time", "s")
    duration: float = _f(_POS, "run length", "s")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.speed > MAX_SPEED_MPS:
            raise ConfigError(
                f"road.speed: must be at most {MAX_SPEED_MPS:g} m/s (180 km/h, twice a mobile crane's top "
                f"road speed) (got {self.speed})"
            )
        if self.bump_height > MAX_OBSTACLE_HEIGHT_M:
            raise ConfigError(
                f"road.bump_height: must be at most {MAX_OBSTACLE_HEIGHT_M:g} m (about a crane tire's radius) "
                f"(got {self.bump_height})"
            )


@dataclass(frozen=True)
class SimParams(_Group):
    """Integration (docs/model.md section 10)."""

    GROUP = "sim"
    # >= 200 Hz: the Wk-weighted RMS of the metrics interpolates up to its filter's 400 Hz from
    # there (metrics.MIN_SIGNAL_FS_HZ); the RK4 periods stay well inside their stability limit.
    control_rate: float = _f(Rule.between(200.0, 100000.0), "control rate; the command is held per period", "Hz")
    substeps: int = _f(Rule.integer(1), "RK4 steps per control period", "")
    initial_condition: str = _f(Rule.one_of(("equilibrium", "unloaded_tires")), "initial state", "")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.substeps > MAX_SUBSTEPS:
            raise ConfigError(f"sim.substeps: must be an integer in 1..{MAX_SUBSTEPS} (got {self.substeps})")


#: The parameters of the knee hybrid force law (:func:`susp_ros.control.kernels.knee_hybrid_forces`),
#: written once for both laws that run it: term -> (rule, symbol and meaning, unit).
HYBRID_TERMS: dict[str, tuple[Rule, str, str]] = {
    "passive_scale": (
        Rule.between(0.0, 25.0), "beta: multiple of the passive force k(A_nominal) w |w|, w the strut rate beyond the "
        "rate knee (0 in bounded_hybrid)", ""
    ),
    "passive_knee": (Rule.between(0.0, 5.0), "v_k: strut rate below which the passive-like term is silent", "m/s"),
    "relative_damping": (Rule.between(-1.0e7, 1.0e7), "c_rel: linear damping on the strut rate", "N s/m"),
    "roll_relative_damping": (
        Rule.between(-1.0e7, 1.0e7), "c_rr: damping on the anti-symmetric strut rate", "N s/m"
    ),
    "heave_skyhook": (_NONNEG, "c_h: skyhook on the body heave velocity", "N s/m"),
    "roll_skyhook": (_NONNEG, "c_r: skyhook on a times the roll rate", "N s/m"),
    "groundhook": (_NONNEG, "c_g: groundhook on the wheel velocity", "N s/m"),
    "deflection_stiffness": (
        Rule.between(-1.0e9, 1.0e9),
        "k_e: force per metre of strut compression beyond the stroke knee (0 in bounded_hybrid)",
        "N/m",
    ),
    "stroke_knee": (Rule.between(0.0, 1.0), "e_k: strut compression below which the stiffening is silent", "m"),
    "force_compression": (_POS, "F_comp: bound on the total dynamic strut force, upward on the body", "N"),
    "force_rebound": (_POS, "F_reb: bound on the total dynamic strut force, downward on the body", "N"),
    "reference_mass": (_POS, "m_ref: body mass the gains and bounds hold for", "kg"),
    "mass_exponent": (
        Rule.between(-3.0, 3.0), "p: the gains and bounds scale with (vehicle.body_mass / m_ref)^p", ""
    ),
}
#: The laws of that kernel and the prefix of their keys, ``control.<prefix>_<term>``: bounded_hybrid
#: (susp_ros/control/bounded_hybrid.py, set by ``python -m susp_ros.tune --controller bounded_hybrid``)
#: and knee_hybrid (susp_ros/control/knee_hybrid.py, designed by ``python -m susp_ros.tune --controller
#: knee_hybrid --objective robust``).
#: preview_hybrid (susp_ros/control/preview_hybrid.py) runs the kernel twice: on its own road design,
#: ``control.phr_*``, and on bounded_hybrid's values, blended by the road ahead (``control.ph_*``).
HYBRID_LAWS: dict[str, str] = {"bounded_hybrid": "bh", "knee_hybrid": "kh", "preview_hybrid": "phr"}
#: bounded_hybrid is the knee law with its knees off and mu = (m_b / m_ref)^p = 1: these terms are
#: fixed for it (no key); knee_hybrid has a key for every term.
KNEES_OFF: dict[str, float] = {"passive_knee": 0.0, "stroke_knee": 0.0, "reference_mass": 1.0, "mass_exponent": 0.0}


def hybrid_law_terms(law: str) -> tuple[str, ...]:
    """The terms of :data:`HYBRID_TERMS` that ``law`` (a key of :data:`HYBRID_LAWS`) has keys for."""
    fixed = KNEES_OFF if law == "bounded_hybrid" else {}
    return tuple(t for t in HYBRID_TERMS if t not in fixed)


def hybrid_law_values(control: ControlParams, law: str) -> dict[str, float]:
    """Every term of :data:`HYBRID_TERMS` for ``law``: its keys' values, :data:`KNEES_OFF` for the rest."""
    prefix = HYBRID_LAWS[law]
    keyed = {t: getattr(control, f"{prefix}_{t}") for t in hybrid_law_terms(law)}
    return {t: keyed[t] if t in keyed else KNEES_OFF[t] for t in HYBRID_TERMS}


def _with_hybrid_law_keys(cls: type) -> type:
    """Add the float fields ``<prefix>_<term>`` of every law of :data:`HYBRID_LAWS` to ``cls``
    (before :func:`dataclasses.dataclass` sees it), rule, description and unit from :data:`HYBRID_TERMS`."""
    for law, prefix in HYBRID_LAWS.items():
        for term in hybrid_law_terms(law):
            rule, text, unit = HYBRID_TERMS[term]
            name = f"{prefix}_{term}"
            cls.__dict__["__annotations__"][name] = "float"
            setattr(cls, name, _f(rule, f"{law} {text}", unit))
    return cls


@dataclass(frozen=True)
@_with_hybrid_law_keys
class ControlParams(_Group):
    """Controller weights and gains (docs/model.md sections 5 and 6); the keys of the hybrid laws,
    ``bh_*``, ``kh_*`` and ``phr_*`` (preview_hybrid's road design), come from :data:`HYBRID_TERMS`
    (:func:`_with_hybrid_law_keys`); preview_hybrid's schedule keys, ``ph_*``, are below."""

    GROUP = "control"
    q: tuple = _f(Rule.list_of(5, _NONNEG), "LQR output weights (z_b, theta, mean deflection, wheel acc l, r)", "")
    r: tuple = _f(Rule.list_of(2, _POS), "LQR input weights (nu1, nu2)", "")
    epsilon: float = _f(_POS, "regularization eps of Q = C'qC + eps I", "")
    velocity_threshold: float = _f(_POS, "|s_dot| below which the inverter uses the nominal k", "m/s")
    inverter: str = _f(
        Rule.one_of(("least_squares", "per_strut")),
        "inverter of fl_lqr, bounded_hybrid, knee_hybrid and preview_hybrid: "
        "least_squares = the feasible strut forces closest to the demand (body accelerations "
        "weighted by heave_priority); per_strut = each strut's force clipped on its own (the "
        "paper's; the baselines always do this)",
        "",
    )
    heave_priority: float = _f(
        Rule.between(0.01, 0.99),
        "least_squares inverter: weight of the heave acceleration error (1 - it: the roll acceleration error's)",
        "",
    )
    skyhook_gain: float = _f(_NONNEG, "skyhook damping c_sky per strut", "N s/m")
    groundhook_gain: float = _f(_NONNEG, "groundhook damping c_gnd per strut", "N s/m")
    hybrid_alpha: float = _f(Rule.between(0.0, 1.0), "hybrid blend, 1 = skyhook, 0 = groundhook", "")
    shadd_alpha: float = _f(
        _POS, "Mixed SH-ADD switching frequency alpha: skyhook where |z''| <= alpha |z'|, ADD above", "rad/s"
    )
    preview_horizon: float = _f(
        Rule.between(0.0, 2.0),
        "preview_lqr: how far ahead the law reads the road under both tires (0 = its no-preview form)",
        "s",
    )
    preview_q: tuple = _f(
        Rule.list_of(5, _NONNEG), "preview_lqr output weights (z_b, theta, mean deflection, wheel acc l, r)", ""
    )
    preview_r: tuple = _f(Rule.list_of(2, _POS), "preview_lqr input weights (nu1, nu2)", "")
    mpc_horizon: float = _f(
        Rule.between(0.001, 1.0),
        "preview_mpc: how far ahead the law predicts and reads the road under both tires",
        "s",
    )
    mpc_blocks: int = _f(
        Rule.integer(1, 16),
        "preview_mpc: decision blocks over the horizon, holding the forces 1, 1, 2, 4, ... periods (the last "
        "takes the rest)",
        "",
    )
    mpc_q_tire: float = _f(_NONNEG, "preview_mpc weight of the dynamic tire forces over the static tire load", "")
    mpc_q_travel: float = _f(_NONNEG, "preview_mpc weight of the strut compressions over the stroke limit", "")
    mpc_force_weight: float = _f(
        _POS, "preview_mpc weight of the damping forces over the static tire load, per period", ""
    )
    mpc_rate_cap: float = _f(
        Rule.between(0.01, 10.0),
        "preview_mpc: the predicted strut rates that set the later blocks' force intervals are clipped to +- this",
        "m/s",
    )
    mpc_obstacle_law: str = _f(
        Rule.one_of(("bounded_hybrid", "none")),
        "preview_mpc: bounded_hybrid = blend the plan's forces toward bounded_hybrid's when the road ahead shows "
        "an obstacle (preview_hybrid's indicator and blend, control.ph_obstacle_length, ph_onset_height ... "
        "ph_release_time); none = the plan alone",
        "",
    )
    ph_horizon: float = _f(
        Rule.between(0.0, 2.0),
        "preview_hybrid: how far ahead the law reads the road under both tires (0 = its no-preview form)",
        "s",
    )
    ph_obstacle_length: float = _f(
        Rule.between(0.01, 10.0),
        "preview_hybrid d: the obstacle indicator is the largest road height change over this distance "
        "ahead, either tire",
        "m",
    )
    ph_onset_height: float = _f(
        Rule.between(0.0, 0.5), "preview_hybrid: indicator at which the blend toward bounded_hybrid starts", "m"
    )
    ph_full_height: float = _f(
        Rule.between(0.0, 0.5), "preview_hybrid: indicator at which the blend is all bounded_hybrid (> onset)", "m"
    )
    ph_attack_time: float = _f(
        Rule.between(0.0, 2.0), "preview_hybrid: time the blend takes at least from 0 to 1 (0 = at once)", "s"
    )
    ph_hold_time: float = _f(
        Rule.between(0.0, 20.0), "preview_hybrid: time the blend holds after the indicator falls below it", "s"
    )
    ph_release_time: float = _f(
        Rule.between(0.0, 20.0), "preview_hybrid: time the blend takes at least from 1 back to 0 after the hold", "s"
    )
    ph_valve_lead: str = _f(
        Rule.one_of(("first_order", "none")),
        "preview_hybrid: first_order = command the area that brings a valve of valve.time_constant to the law's "
        "area by the period's end, as near as [A_min, A_max] allows; none = command the law's area",
        "",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.ph_full_height > self.ph_onset_height:
            raise ConfigError(
                "control.ph_full_height: must be greater than control.ph_onset_height "
                f"(got {self.ph_full_height} <= {self.ph_onset_height})"
            )


_GROUPS: dict[str, type] = {
    "vehicle": VehicleParams,
    "strut": StrutParams,
    "gas": GasParams,
    "valve": ValveParams,
    "road": RoadParams,
    "sim": SimParams,
    "control": ControlParams,
}


@dataclass(frozen=True)
class Params:
    """All parameter groups, plus the derived quantities the model uses."""

    vehicle: VehicleParams
    strut: StrutParams
    gas: GasParams
    valve: ValveParams
    road: RoadParams
    sim: SimParams
    control: ControlParams

    # Derived quantities (docs/model.md sections 1-2); cheap, but used in the hot path.
    @property
    def bore_area(self) -> float:
        """A1 = pi D^2 / 4 [m^2]."""
        return math.pi * self.strut.bore**2 / 4.0

    @property
    def annulus_area(self) -> float:
        """A2 = pi (D^2 - d^2) / 4 [m^2]."""
        return math.pi * (self.strut.bore**2 - self.strut.rod**2) / 4.0

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.sim.control_rate

    @property
    def static_tire_load_n(self) -> float:
        """Static load on each tire, (m_w + m_b/2) g [N]."""
        v = self.vehicle
        return (v.wheel_mass + v.body_mass / 2.0) * v.gravity


def default_config_path() -> Path:
    """``config/params.yaml`` of a source checkout, else of the installed package share."""
    here = Path(__file__).resolve().parents[2] / "config" / "params.yaml"
    if here.is_file():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("susp_ros")) / "config" / "params.yaml"
    except Exception:  # noqa: BLE001 - any lookup failure means: not installed
        return here


def params_from_dict(data: Mapping[str, Any], source: str = "config") -> Params:
    """Build :class:`Params` from ``{group: {key: value}}``; errors name ``group.key``."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: must map parameter groups to keys")
    for group in data:
        if group not in _GROUPS:
            raise ConfigError(f"{_key_text(group)}: unknown parameter group (known: {', '.join(_GROUPS)})")
    built = {}
    for group, cls in _GROUPS.items():
        values = data.get(group)
        if not isinstance(values, Mapping):
            raise ConfigError(f"{group}: missing parameter group")
        names = [f.name for f in fields(cls)]
        for key in values:
            if key not in names:
                raise ConfigError(f"{group}.{_key_text(key)}: unknown key (known: {', '.join(names)})")
        for key in names:
            if key not in values:
                raise ConfigError(f"{group}.{key}: missing key")
        built[group] = cls(**dict(values))
    return Params(**built)


def params_to_dict(params: Params) -> dict[str, dict[str, Any]]:
    """Plain nested dict of every parameter (inverse of :func:`params_from_dict`)."""
    out = {}
    for group in _GROUPS:
        obj = getattr(params, group)
        out[group] = {f.name: (list(v) if isinstance(v := getattr(obj, f.name), tuple) else v) for f in fields(obj)}
    return out


class _Yaml12FloatLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``3.0e6`` (PyYAML's 1.1 needs ``3.0e+6``)."""


#: The loader of a params file's text: YAML 1.2 floats, no key twice in a mapping (below).
YamlValueLoader = _Yaml12FloatLoader

_Yaml12FloatLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)$|^[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."),
)


#: Largest params file read [bytes]: the shipped one is 6 KB; a bigger "params file" is not one
#: (``/dev/zero``, a log picked by mistake) and is refused before it is read.
MAX_PARAMS_FILE_BYTES = 1 << 20


def _no_duplicate_keys(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
    """A YAML mapping, refusing a key given twice (YAML keeps the last one without a word)."""
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            seen = key in out
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "found an unhashable key", key_node.start_mark
            ) from None
        if seen:
            raise _DuplicateKey(key, key_node.start_mark.line + 1)
        out[key] = loader.construct_object(value_node, deep=True)
    return out


class _DuplicateKey(Exception):
    def __init__(self, key: Any, line: int) -> None:
        super().__init__(key, line)
        self.key, self.line = key, line


_Yaml12FloatLoader.add_constructor("tag:yaml.org,2002:map", _no_duplicate_keys)


def read_params_file(path: str | Path) -> Any:
    """The YAML data of a params file, after checking it is one.

    Refused with one line naming the file (a :class:`ConfigError`): a name that is no path, a
    missing file or a symbolic-link loop, anything but a regular file (a FIFO would block the
    reader, ``/dev/zero`` never ends), more than :data:`MAX_PARAMS_FILE_BYTES`, a binary file
    (a NUL byte) or one that is not UTF-8, malformed YAML, and a key given twice in one mapping.
    YAML 1.2 floats such as ``3.0e6`` are floats, as rcl reads them.
    """
    text_path = str(path)
    if "\0" in text_path:
        raise ConfigError(f"{text_path!r}: cannot read (a path cannot contain a NUL character)")
    if not text_path:
        raise ConfigError("params file: must be a non-empty path")
    path = Path(text_path)
    try:
        st = path.stat()
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ConfigError(f"{path}: cannot read (a loop of symbolic links)") from None
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise ConfigError(f"{text_path!r}: cannot read ({exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{path}: cannot read (is a directory)")
    if not stat.S_ISREG(st.st_mode):
        kind = (
            "a FIFO"
            if stat.S_ISFIFO(st.st_mode)
            else "a device"
            if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
            else "a socket"
            if stat.S_ISSOCK(st.st_mode)
            else "not a regular file"
        )
        raise ConfigError(f"{path}: not a params file ({kind}; a params file is a regular YAML file)")
    too_big = f"{path}: not a params file (larger than {MAX_PARAMS_FILE_BYTES // 1024} KiB)"
    if st.st_size > MAX_PARAMS_FILE_BYTES:
        raise ConfigError(too_big)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_PARAMS_FILE_BYTES + 1)  # (a /proc file says size 0 and may not end)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(raw) > MAX_PARAMS_FILE_BYTES:
        raise ConfigError(too_big)
    if b"\0" in raw:
        raise ConfigError(f"{path}: not a params file (a binary file: it holds NUL bytes)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    try:
        return yaml.load(text, Loader=_Yaml12FloatLoader)
    except _DuplicateKey as exc:
        raise ConfigError(
            f"{path}: key {_key_text(exc.key)} given twice in one mapping (line {exc.line}; YAML would keep "
            "the last one)"
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: malformed YAML{where}") from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. a 5000-digit int, a 13th month
        raise ConfigError(f"{path}: malformed YAML ({type(exc).__name__}: {short_repr(str(exc))})") from None


def is_ros_layout(data: Any) -> bool:
    """True for the ROS 2 params-file layout (``<node or /**>: ros__parameters: ...``)."""
    return isinstance(data, Mapping) and any(isinstance(v, Mapping) and "ros__parameters" in v for v in data.values())


def model_section(data: Any) -> Mapping | None:
    """The ``/**: ros__parameters:`` mapping of a ROS params file's data (None: it has none)."""
    section = data.get("/**") if isinstance(data, Mapping) else None
    if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
        return section["ros__parameters"]
    return None


def load_params(path: str | Path | None = None) -> Params:
    """Load and validate a params file (ROS 2 params-file layout or plain groups).

    The file is checked first (:func:`read_params_file`); a ROS params file must hold the
    whole model under ``/**: ros__parameters:`` (per-node sections, ``plant:`` ..., hold node
    parameters the core does not use).

    Raises
    ------
    ConfigError
        One line naming the file or the key and the rule broken.
    """
    path = Path(path) if path is not None else default_config_path()
    data = read_params_file(path)
    if is_ros_layout(data):
        data = model_section(data)
        if data is None:
            raise ConfigError(f"{path}: a ROS params file needs the model under '/**: ros__parameters:'")
    try:
        return params_from_dict(data, source=str(path))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except TypeError as exc:  # e.g. a group given as a list
        raise ConfigError(f"{path}: {exc}") from None


def with_overrides(params: Params, overrides: Mapping[str, Any]) -> Params:
    """Copy of ``params`` with ``{"group.key": value}`` replaced (validated again)."""
    groups: dict[str, dict[str, Any]] = {}
    for dotted, value in overrides.items():
        group, _, key = dotted.partition(".")
        if group not in _GROUPS or key not in {f.name for f in fields(_GROUPS[group])}:
            shown = dotted if isinstance(dotted, str) and all(p.isidentifier() for p in dotted.split(".")) else None
            raise ConfigError(f"{shown or short_repr(dotted, 40)}: unknown parameter")
        groups.setdefault(group, {})[key] = value
    return dataclasses.replace(params, **{g: dataclasses.replace(getattr(params, g), **kv) for g, kv in groups.items()})


def group_fields(group: str) -> list[dataclasses.Field]:
    """Fields (with rule, description, unit metadata) of one group; for ROS parameter declaration."""
    return list(fields(_GROUPS[group]))


GROUP_NAMES = tuple(_GROUPS)


def markdown_table(params: Params | None = None) -> str:
    """Every model parameter as a Markdown table: key, value (``params``, default the shipped file),
    unit, rule and description; the same rules :func:`load_params` applies and the ROS nodes declare."""
    values = params_to_dict(params or load_params())
    rows = ["| parameter | value | unit | rule | description |", "|---|---|---|---|---|"]
    for group, cls in _GROUPS.items():
        for f in fields(cls):
            md = f.metadata
            value = values[group][f.name]
            cells = (f"`{group}.{f.name}`", f"`{value}`", md["unit"], md["rule"].markdown, md["description"])
            rows.append("| " + " | ".join(markdown_cell(c) for c in cells) + " |")
    return "\n".join(rows)
