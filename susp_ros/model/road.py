"""Road inputs under the left and right tire (docs/model.md section 8).

Every road maps time to the road heights under the two tires,
``heights(t) -> (z_lr, z_rr)`` in metres, upward-positive, zero on flat road.
Time is passed in explicitly; nothing here reads a clock.

Roads
-----
BumpRoad
    The paper's sine bump (Fig. 4), reached by each wheel at its own time.
Iso8608Road
    ISO 8608 random road, classes A-H, synthesized as a sum of cosines.
StepRoad
    An ideal (or ramped) step, for extreme-road tests.

``parse_scenario`` turns a scenario string (``same_time``,
``different_time``, ``iso8608:C:7``, ``step:0.05``) into one of these.

Limits on user input
--------------------
Values a user gives (a scenario string, the road group of the params file) that
break a rule raise :class:`~susp_ros.errors.InputError` (a ``ValueError``) with one
line naming the value and the rule. Beyond the type rules (finite numbers, lengths
> 0, ISO class A-H, seed a non-negative integer, coherence in [0, 1]):

* a step or bump height of magnitude above :data:`MAX_OBSTACLE_HEIGHT_M` (0.5 m,
  about the radius of a crane tire; the point-contact tire model cannot climb
  anything higher) is refused;
* a speed above :data:`MAX_SPEED_MPS` (50 m/s = 180 km/h, twice a mobile crane's
  top road speed) is refused;
* a seed above :data:`MAX_SEED` (2^63 - 1, what a ROS integer parameter holds) is refused.

Heights above the strut stroke (plus the static tire deflection) are allowed here:
they drive the struts into their end stops, which the extreme-road tests do on
purpose. :func:`susp_ros.model.scenarios.road_warnings` words the warning the CLIs print.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from susp_ros.errors import InputError

__all__ = [
    "MAX_OBSTACLE_HEIGHT_M",
    "MAX_SEED",
    "MAX_SPEED_MPS",
    "BumpRoad",
    "Heights",
    "Iso8608Road",
    "Road",
    "StepRoad",
    "parse_scenario",
    "sine_bump",
]

#: Reference spatial frequency of ISO 8608, cycles/m.
ISO8608_N0_CYCLES_PER_M = 0.1
#: Gd(n0) of road class A (class centre), m^3; x4 per class (docs/model.md section 8).
ISO8608_GD_N0_CLASS_A_M3 = 16e-6
#: Road classes in order of roughness.
ISO8608_CLASSES = "ABCDEFGH"
#: Largest |height| of a step or bump, m: about a crane tire's radius; the point-contact
#: tire model cannot represent climbing anything higher.
MAX_OBSTACLE_HEIGHT_M = 0.5
#: Largest vehicle speed, m/s (180 km/h, twice a mobile crane's top road speed).
MAX_SPEED_MPS = 50.0
#: Largest ISO 8608 phase seed: what a ROS 2 integer parameter (int64) holds.
MAX_SEED = 2**63 - 1

#: Road heights (z_lr, z_rr), m: floats for a scalar time, arrays otherwise.
Heights = tuple[float, float] | tuple[NDArray[np.float64], NDArray[np.float64]]

# Rows evaluated at once by Iso8608Road.heights_on_grid; bounds the
# (rows x components) scratch matrices to a few MB.
_GRID_CHUNK = 4096
# Samples per block of the evenly spaced fast path of Iso8608Road.profile.
_BLOCK = 64


def _check_finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite, got {value!r}")
    return value


def _check_positive(name: str, value: float) -> float:
    value = _check_finite(name, value)
    if value <= 0.0:
        raise InputError(f"{name} must be > 0, got {value!r}")
    return value


def _check_speed(name: str, value: float) -> float:
    value = _check_positive(name, value)
    if value > MAX_SPEED_MPS:
        raise InputError(f"{name} must be <= {MAX_SPEED_MPS:g} m/s, got {value!r}")
    return value


def _check_height(name: str, value: float) -> float:
    value = _check_finite(name, value)
    if abs(value) > MAX_OBSTACLE_HEIGHT_M:
        raise InputError(
            f"{name} must be within +-{MAX_OBSTACLE_HEIGHT_M:g} m (about a crane tire's radius), got {value!r}"
        )
    return value


def _as_time(t: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    """Return ``t`` as a float array and whether it was a scalar."""
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("t must be finite")
    return arr, arr.ndim == 0


def sine_bump(xi_m: ArrayLike, height_m: float, length_m: float) -> float | NDArray[np.float64]:
    """Height of the paper's sine bump (docs/model.md section 8, paper Fig. 4).

    ``z(xi) = (h/2)·(1 − cos(2π xi / L))`` for ``0 ≤ xi ≤ L``, else 0.

    Parameters
    ----------
    xi_m : float or array_like
        Distance travelled past the bump start, m. Vectorized.
    height_m : float
        Bump height ``h``, m (finite; negative gives a dip).
    length_m : float
        Bump length ``L``, m (> 0).

    Returns
    -------
    float or ndarray
        Road height, m; a float for scalar ``xi_m``, else an array of the
        same shape.
    """
    height_m = _check_finite("height_m", height_m)
    length_m = _check_positive("length_m", length_m)
    xi = np.asarray(xi_m, dtype=float)
    inside = (xi >= 0.0) & (xi <= length_m)
    z = np.where(inside, 0.5 * height_m * (1.0 - np.cos(2.0 * np.pi * xi / length_m)), 0.0)
    return float(z) if z.ndim == 0 else z


@runtime_checkable
class Road(Protocol):
    """What the plant and the metrics need from a road."""

    def heights(self, t: ArrayLike) -> Heights:
        """Road heights (z_lr, z_rr) in m under the left and right tire at time(s) ``t`` in s."""
        ...

    @property
    def impact_starts_s(self) -> tuple[float, ...]:
        """Sorted distinct times (s) at which a discrete impact starts; () for none."""
        ...


@dataclass(frozen=True)
class BumpRoad:
    """Sine bump on both tracks, reached by each wheel at its own time.

    Parameters
    ----------
    height_m : float
        Bump height, m (|h| <= :data:`MAX_OBSTACLE_HEIGHT_M`).
    length_m : float
        Bump length along the road, m (> 0).
    speed_mps : float
        Vehicle speed, m/s (> 0, <= :data:`MAX_SPEED_MPS`).
    left_start_s, right_start_s : float
        Time at which the left / right tire reaches the bump start, s (≥ 0).
    """

    height_m: float
    length_m: float
    speed_mps: float
    left_start_s: float
    right_start_s: float

    def __post_init__(self) -> None:
        _check_height("height_m", self.height_m)
        _check_positive("length_m", self.length_m)
        _check_speed("speed_mps", self.speed_mps)
        for name in ("left_start_s", "right_start_s"):
            if _check_finite(name, getattr(self, name)) < 0.0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    def heights(self, t: ArrayLike) -> Heights:
        """Road heights (z_lr, z_rr), m, at time(s) ``t`` (s); floats for scalar ``t``."""
        tt, _ = _as_time(t)
        z_l = sine_bump(self.speed_mps * (tt - self.left_start_s), self.height_m, self.length_m)
        z_r = sine_bump(self.speed_mps * (tt - self.right_start_s), self.height_m, self.length_m)
        return z_l, z_r

    @property
    def impact_starts_s(self) -> tuple[float, ...]:
        """Distinct bump start times, sorted: (0.5,) for same_time, (0.5, 1.5) for different_time."""
        return tuple(sorted({float(self.left_start_s), float(self.right_start_s)}))


@dataclass(frozen=True)
class StepRoad:
    """Step of ``height_m`` reached at ``start_s``, on both tracks or the left only.

    Parameters
    ----------
    height_m : float
        Step height, m (negative for a drop; |h| <= :data:`MAX_OBSTACLE_HEIGHT_M`).
    start_s : float
        Time at which the tire(s) reach the step, s (≥ 0).
    speed_mps : float
        Vehicle speed, m/s (> 0, <= :data:`MAX_SPEED_MPS`); converts ``ramp_m`` to time.
    ramp_m : float, optional
        Length of a linear ramp up to the step height, m (≥ 0). 0 (default)
        is an ideal step: the height is ``height_m`` from ``t = start_s`` on.
    left_only : bool, optional
        If True, only the left track has the step; the right stays flat.
    """

    height_m: float
    start_s: float
    speed_mps: float
    ramp_m: float = 0.0
    left_only: bool = False

    def __post_init__(self) -> None:
        _check_height("height_m", self.height_m)
        _check_speed("speed_mps", self.speed_mps)
        if _check_finite("start_s", self.start_s) < 0.0:
            raise InputError(f"start_s must be >= 0, got {self.start_s!r}")
        if _check_finite("ramp_m", self.ramp_m) < 0.0:
            raise InputError(f"ramp_m must be >= 0, got {self.ramp_m!r}")

    def heights(self, t: ArrayLike) -> Heights:
        """Road heights (z_lr, z_rr), m, at time(s) ``t`` (s); floats for scalar ``t``."""
        tt, scalar = _as_time(t)
        xi = self.speed_mps * (tt - self.start_s)
        if self.ramp_m > 0.0:
            z = self.height_m * np.clip(xi / self.ramp_m, 0.0, 1.0)
        else:
            z = np.where(xi >= 0.0, self.height_m, 0.0)
        z_r = np.zeros_like(z) if self.left_only else z
        if scalar:
            return float(z), float(z_r)
        return z, z_r.copy()

    @property
    def impact_starts_s(self) -> tuple[float, ...]:
        """The single impact, at ``start_s``."""
        return (float(self.start_s),)


@dataclass(frozen=True)
class Iso8608Road:
    """ISO 8608 random road on two tracks (docs/model.md section 8).

    Displacement PSD ``Gd(n) = Gd(n0)·(n/n0)^−w`` with ``n0 = 0.1`` cycles/m,
    waviness ``w = 2`` and ``Gd(n0) = 16e-6·4^k`` m³ (class centre, ``k = 0``
    for A … 7 for H). Each track is a sum of ``n_components`` cosines

        z(ξ) = fade(ξ) · Σ_i A_i·cos(2π n_i ξ + φ_i),   A_i = sqrt(2·Gd(n_i)·Δn_i)

    The band ``[n_min, n_max]`` is split into ``n_components`` bins, equal
    in log (``spacing='log'``, n_i the geometric bin centre, for which
    ``Gd(n_i)·Δn_i`` equals the exact integral of Gd over the bin) or in
    linear frequency (``spacing='linear'``, arithmetic centre). Phases come
    from ``numpy.random.default_rng(seed)``: first ``φ_i`` (left track), then
    ``ψ_i`` (an independent track), so the left track never depends on
    ``tracks``.

    Right track, per component, in complex-amplitude form:
    ``R_i = A_i·(c·e^{jφ_i} + sqrt(1 − c²)·e^{jψ_i})``, i.e. right component
    = c·(left component) + sqrt(1 − c²)·(independent component). Its
    expected power equals the left one's and the expected coherence of the
    two tracks is ``c`` at every frequency. ``tracks='identical'`` is c = 1
    (right equals left exactly), ``'independent'`` is c = 0 (phases ψ_i).
    For 0 < c < 1 the right amplitudes |R_i| are random around A_i.

    The profile is multiplied by a raised-cosine fade from 0 at ξ = 0 to 1
    at ``ξ = fade_in_m`` and is 0 before ξ = 0, so a run starts on flat road
    at static equilibrium. ``ξ = speed_mps·(t − start_s)`` at both tires
    (the roll-plane model has both tires at the same longitudinal position).

    Parameters
    ----------
    road_class : str
        'A' … 'H' (case-insensitive; stored upper-case).
    seed : int
        Seed of the phases, 0 … :data:`MAX_SEED`.
    speed_mps : float
        Vehicle speed, m/s (> 0, <= :data:`MAX_SPEED_MPS`).
    tracks : {'identical', 'independent'} or float, optional
        Left/right relation, or the coherence c in [0, 1]. Default 'independent'.
    n_components : int, optional
        Number of cosines (≥ 1), default 400.
    n_min_cycles_per_m, n_max_cycles_per_m : float, optional
        Band of spatial frequencies, default 0.011 … 2.83 cycles/m.
    spacing : {'log', 'linear'}, optional
        Bin spacing, default 'log'.
    fade_in_m : float, optional
        Length of the fade-in, m (≥ 0; 0 = none), default 5.
    start_s : float, optional
        Time at which ξ = 0, s (≥ 0), default 0.
    """

    road_class: str
    seed: int
    speed_mps: float
    tracks: str | float = "independent"
    n_components: int = 400
    n_min_cycles_per_m: float = 0.011
    n_max_cycles_per_m: float = 2.83
    spacing: str = "log"
    fade_in_m: float = 5.0
    start_s: float = 0.0
    _k_rad_per_m: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _coef: NDArray[np.complex128] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.road_class, str) or self.road_class.upper() not in ISO8608_CLASSES:
            raise InputError(f"road_class must be one of 'A'..'H', got {self.road_class!r}")
        object.__setattr__(self, "road_class", self.road_class.upper())
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or not 0 <= self.seed <= MAX_SEED
        ):
            raise InputError(f"seed must be an int in 0..{MAX_SEED} (2^63 - 1), got {self.seed!r}")
        _check_speed("speed_mps", self.speed_mps)
        coherence = self.coherence  # validates tracks
        if (
            isinstance(self.n_components, bool)
            or not isinstance(self.n_components, (int, np.integer))
            or self.n_components < 1
        ):
            raise InputError(f"n_components must be an int >= 1, got {self.n_components!r}")
        n_min = _check_positive("n_min_cycles_per_m", self.n_min_cycles_per_m)
        n_max = _check_positive("n_max_cycles_per_m", self.n_max_cycles_per_m)
        if n_max <= n_min:
            raise InputError(f"n_max_cycles_per_m must be > n_min_cycles_per_m, got {n_max!r} <= {n_min!r}")
        if self.spacing not in ("log", "linear"):
            raise InputError(f"spacing must be 'log' or 'linear', got {self.spacing!r}")
        if _check_finite("fade_in_m", self.fade_in_m) < 0.0:
            raise InputError(f"fade_in_m must be >= 0, got {self.fade_in_m!r}")
        if _check_finite("start_s", self.start_s) < 0.0:
            raise InputError(f"start_s must be >= 0, got {self.start_s!r}")

        n_comp = int(self.n_components)
        if self.spacing == "log":
            edges = np.geomspace(n_min, n_max, n_comp + 1)
            n_i = np.sqrt(edges[:-1] * edges[1:])
        else:
            edges = np.linspace(n_min, n_max, n_comp + 1)
            n_i = 0.5 * (edges[:-1] + edges[1:])
        amp = np.sqrt(2.0 * self.psd_m3(n_i) * np.diff(edges))

        rng = np.random.default_rng(int(self.seed))
        phi = rng.uniform(0.0, 2.0 * np.pi, n_comp)
        psi = rng.uniform(0.0, 2.0 * np.pi, n_comp)
        left = amp * np.exp(1j * phi)
        if coherence == 1.0:
            right = left
        elif coherence == 0.0:
            right = amp * np.exp(1j * psi)
        else:
            right = amp * (coherence * np.exp(1j * phi) + math.sqrt(1.0 - coherence**2) * np.exp(1j * psi))
        # z(ξ) = Re(Σ C_i·e^{j k_i ξ}); one (2 x N) product gives both tracks.
        coef = np.vstack((left, right))
        object.__setattr__(self, "_k_rad_per_m", 2.0 * np.pi * n_i)
        object.__setattr__(self, "_coef", coef)

    @property
    def coherence(self) -> float:
        """Coherence c of the two tracks: 1 for 'identical', 0 for 'independent'."""
        tracks = self.tracks
        if isinstance(tracks, str):
            if tracks == "identical":
                return 1.0
            if tracks == "independent":
                return 0.0
            raise InputError(f"tracks must be 'identical', 'independent' or a number in [0, 1], got {tracks!r}")
        if isinstance(tracks, bool):
            raise InputError(f"tracks must be 'identical', 'independent' or a number in [0, 1], got {tracks!r}")
        c = _check_finite("tracks", tracks)
        if not 0.0 <= c <= 1.0:
            raise InputError(f"tracks coherence must be in [0, 1], got {tracks!r}")
        return c

    @property
    def gd_n0_m3(self) -> float:
        """Gd(n0) of this class, m³: 16e-6·4^k, k = 0 for A … 7 for H."""
        return ISO8608_GD_N0_CLASS_A_M3 * 4.0 ** ISO8608_CLASSES.index(self.road_class)

    def psd_m3(self, n_cycles_per_m: ArrayLike) -> NDArray[np.float64]:
        """Target one-sided displacement PSD Gd(n), m³, at spatial frequency n (cycles/m, > 0)."""
        n = np.asarray(n_cycles_per_m, dtype=float)
        if np.any(n <= 0.0):
            raise ValueError("n_cycles_per_m must be > 0")
        return self.gd_n0_m3 * (n / ISO8608_N0_CYCLES_PER_M) ** -2.0

    def profile(self, xi_m: ArrayLike) -> Heights:
        """Left and right road heights, m, at distance(s) ``xi_m`` (m) from the road start."""
        xi = np.asarray(xi_m, dtype=float)
        if not np.all(np.isfinite(xi)):
            raise ValueError("xi_m must be finite")
        if xi.ndim == 0:
            return self._profile_scalar(float(xi))
        flat = xi.ravel()
        z = self._uniform_grid(flat)
        if z is None:
            z = np.empty((2, flat.size))
            for lo in range(0, flat.size, _GRID_CHUNK):
                kx = np.multiply.outer(self._k_rad_per_m, flat[lo : lo + _GRID_CHUNK])
                z[:, lo : lo + _GRID_CHUNK] = (self._coef @ np.exp(1j * kx)).real
        z *= self._fade(flat)
        return z[0].reshape(xi.shape), z[1].reshape(xi.shape)

    def _uniform_grid(self, xi: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Evenly spaced distances (a simulation's time grid): blocks of _BLOCK samples, each
        from one complex exponential per component times precomputed powers e^{j k m dx},
        instead of one exponential per component and sample (re-anchored every block, so it
        agrees with the direct sum to ~1e-14). None if not evenly spaced."""
        n = xi.size
        if n < 2 * _BLOCK:
            return None
        dx = (xi[-1] - xi[0]) / (n - 1)
        if dx <= 0.0 or not np.allclose(np.diff(xi), dx, rtol=1e-9, atol=1e-12 * max(1.0, abs(xi[-1]))):
            return None
        k = self._k_rad_per_m
        powers = np.exp(1j * np.multiply.outer(k, dx * np.arange(_BLOCK)))  # (components, _BLOCK)
        z = np.empty((2, n))
        for lo in range(0, n, _BLOCK):
            m = min(_BLOCK, n - lo)
            anchor = self._coef * np.exp(1j * k * xi[lo])  # (2, components)
            z[:, lo : lo + m] = (anchor @ powers[:, :m]).real
        return z

    def _profile_scalar(self, x: float) -> tuple[float, float]:
        # The hot path of a simulation loop: no array checks, one complex exp.
        if x <= 0.0:
            return 0.0, 0.0
        z_l, z_r = (self._coef @ np.exp(1j * (self._k_rad_per_m * x))).real
        w = self._fade(x)
        return float(w * z_l), float(w * z_r)

    def _fade(self, xi: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        # Raised cosine: value and slope continuous at both ends of the fade.
        if np.ndim(xi) == 0:
            x = float(xi)
            if x <= 0.0:
                return 0.0
            if x >= self.fade_in_m:
                return 1.0
            return 0.5 * (1.0 - math.cos(math.pi * x / self.fade_in_m))
        x = np.asarray(xi, dtype=float)
        if self.fade_in_m == 0.0:
            return (x > 0.0).astype(float)
        return 0.5 * (1.0 - np.cos(np.pi * np.clip(x / self.fade_in_m, 0.0, 1.0)))

    def heights(self, t: ArrayLike) -> Heights:
        """Road heights (z_lr, z_rr), m, at time(s) ``t`` (s); floats for scalar ``t``."""
        if isinstance(t, (float, int)) and not isinstance(t, bool):
            if not math.isfinite(t):
                raise ValueError(f"t must be finite, got {t!r}")
            return self._profile_scalar(self.speed_mps * (t - self.start_s))
        tt, scalar = _as_time(t)
        if scalar:
            return self._profile_scalar(self.speed_mps * (float(tt) - self.start_s))
        return self.heights_on_grid(tt)

    def heights_on_grid(self, t_array: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Road heights (z_lr, z_rr), m, at every time in ``t_array`` (s), in one vectorized call."""
        tt = np.atleast_1d(np.asarray(t_array, dtype=float))
        if not np.all(np.isfinite(tt)):
            raise ValueError("t_array must be finite")
        return self.profile(self.speed_mps * (tt - self.start_s))

    @property
    def impact_starts_s(self) -> tuple[float, ...]:
        """Random road: no discrete impacts, ()."""
        return ()


_SCENARIO_FORMS = (
    "'same_time', 'different_time', "
    "'iso8608:<A-H>:<seed>[:identical|independent|<coherence 0..1>]', "
    "'step:<height_m>[:left]'"
)


def _bad_scenario(spec: str, why: str) -> InputError:
    shown = repr(spec) if len(spec) <= 100 else repr(spec[:97]) + "..."
    return InputError(f"scenario {shown} not accepted ({why}); accepted forms: {_SCENARIO_FORMS}")


def parse_scenario(
    spec: str,
    *,
    speed_mps: float,
    bump_height_m: float,
    bump_length_m: float,
    left_start_s: float = 0.5,
    right_start_s_different: float = 1.5,
    same_start_s: float = 0.5,
) -> BumpRoad | Iso8608Road | StepRoad:
    """Build the road of a scenario string.

    Parameters
    ----------
    spec : str
        ``same_time`` (both tires reach the bump at ``same_start_s``),
        ``different_time`` (left at ``left_start_s``, right at
        ``right_start_s_different``), ``iso8608:<class>:<seed>[:<tracks>]``
        (class letter A-H, case-insensitive; seed an integer 0 … :data:`MAX_SEED`
        in ASCII digits; tracks ``identical``, ``independent`` (default) or a
        coherence in [0, 1]), or ``step:<height_m>[:left]`` (step at
        ``same_start_s``, both tracks unless ``:left``; |height| at most
        :data:`MAX_OBSTACLE_HEIGHT_M`).
    speed_mps : float
        Vehicle speed, m/s (> 0, at most :data:`MAX_SPEED_MPS`).
    bump_height_m, bump_length_m : float
        Sine bump height and length, m (used by the bump scenarios).
    left_start_s, right_start_s_different, same_start_s : float, optional
        Bump / step start times, s.

    Returns
    -------
    BumpRoad, Iso8608Road or StepRoad

    Raises
    ------
    InputError
        A ``ValueError``; for a bad spec, one line naming the spec and the accepted forms.
    """
    if not isinstance(spec, str):
        raise _bad_scenario(str(spec), "not a string")
    parts = [p.strip() for p in spec.strip().split(":")]
    kind = parts[0].lower()
    if kind == "same_time" and len(parts) == 1:
        return BumpRoad(bump_height_m, bump_length_m, speed_mps, same_start_s, same_start_s)
    if kind == "different_time" and len(parts) == 1:
        return BumpRoad(bump_height_m, bump_length_m, speed_mps, left_start_s, right_start_s_different)
    if kind == "iso8608" and len(parts) in (3, 4):
        road_class, seed_text = parts[1].upper(), parts[2]
        if len(road_class) != 1 or road_class not in ISO8608_CLASSES:
            raise _bad_scenario(spec, "road class must be a letter A-H")
        if not (seed_text.isascii() and seed_text.isdigit()):
            raise _bad_scenario(spec, "seed must be a non-negative integer")
        seed_text = seed_text.lstrip("0") or "0"  # int() refuses > 4300 digits, leading zeros too
        if len(seed_text) > len(str(MAX_SEED)) or int(seed_text) > MAX_SEED:
            raise _bad_scenario(spec, f"seed must be at most {MAX_SEED} (2^63 - 1)")
        tracks: str | float = "independent"
        if len(parts) == 4:
            tracks_text = parts[3].lower()
            if tracks_text in ("identical", "independent"):
                tracks = tracks_text
            else:
                try:
                    tracks = float(tracks_text)
                except ValueError:
                    raise _bad_scenario(spec, "tracks must be identical, independent or a number") from None
                if not 0.0 <= tracks <= 1.0:
                    raise _bad_scenario(spec, "coherence must be in [0, 1]")
        return Iso8608Road(road_class, int(seed_text), speed_mps, tracks=tracks)
    if kind == "step" and len(parts) in (2, 3):
        try:
            height = float(parts[1])
        except ValueError:
            raise _bad_scenario(spec, "step height must be a number in m") from None
        if not math.isfinite(height):
            raise _bad_scenario(spec, "step height must be finite")
        if abs(height) > MAX_OBSTACLE_HEIGHT_M:
            raise _bad_scenario(
                spec,
                f"step height must be within +-{MAX_OBSTACLE_HEIGHT_M:g} m, about a crane tire's radius: "
                "the tire model cannot climb anything higher",
            )
        if len(parts) == 3 and parts[2].lower() != "left":
            raise _bad_scenario(spec, "the only step option is ':left'")
        return StepRoad(height, same_start_s, speed_mps, left_only=len(parts) == 3)
    raise _bad_scenario(spec, "unknown form")


def road_on_grid(road, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Road heights (z_lr, z_rr) [m] at every time of ``times`` [s], as float arrays of its shape.

    Uses the road's vectorized ``heights_on_grid`` when it has one, else ``heights(times)``.
    """
    grid = getattr(road, "heights_on_grid", None)
    zl, zr = grid(times) if grid is not None else road.heights(times)
    zl = np.ascontiguousarray(np.broadcast_to(np.asarray(zl, float), times.shape))
    zr = np.ascontiguousarray(np.broadcast_to(np.asarray(zr, float), times.shape))
    return zl, zr
