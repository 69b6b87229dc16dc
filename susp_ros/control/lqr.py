"""LQR design on the exactly linearized model (docs/model.md section 5, paper eqs. 17-24).

After the decoupling of docs/model.md 4 the body obeys z_b'' = nu1, theta'' = nu2 and each
wheel sees the strut force the decoupling demands. In equilibrium coordinates::

    x' = A x + B nu,     Y = C x + D nu   (Y: z_b, theta, mean deflection, wheel accelerations)

and the cost integral Y' q Y + nu' r nu gives Q = C' q C + eps I, R = r + D' q D, N = C' q D.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from susp_ros.errors import InputError
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, N_STATE, POSITION_RATES, THETA, Z_B, Z_LW, Z_RW, slots
from susp_ros.model.params import Params
from susp_ros.model.rules import plain, short_repr


class WeightError(InputError):
    """LQR weights rejected; the message names the weights."""


#: The outputs Y of the cost, in order: body heave and roll, the mean strut deflection
#: (z_lw + z_rw) / 2 - z_b, the wheel accelerations (left, right) [m, rad, m, m/s^2].
OUTPUT_NAMES = ("z_b", "theta", "mean_deflection", "ddz_lw", "ddz_rw")
#: The virtual inputs nu, in order: body heave and roll accelerations [m/s^2, rad/s^2].
INPUT_NAMES = ("nu1", "nu2")
_Y, _NU = slots(OUTPUT_NAMES), slots(INPUT_NAMES)
NU1, NU2 = _NU["nu1"], _NU["nu2"]


def position_outputs() -> np.ndarray:
    """The rows of C that read positions, (z_b, theta, mean deflection) of the state: the first three
    outputs of this LQR and of clipped_lqr's (:mod:`.baselines`)."""
    C = np.zeros((3, N_STATE))
    C[_Y["z_b"], Z_B] = 1.0
    C[_Y["theta"], THETA] = 1.0
    C[_Y["mean_deflection"], [Z_LW, Z_RW, Z_B]] = [0.5, 0.5, -1.0]
    return C


def linear_model(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of docs/model.md 5 (corrected signs): states :data:`~susp_ros.model.layout.STATE_NAMES`,
    inputs :data:`INPUT_NAMES`, outputs :data:`OUTPUT_NAMES`."""
    v = params.vehicle
    mb, j, mw, kt, a = v.body_mass, v.roll_inertia, v.wheel_mass, v.tire_stiffness, v.half_track
    A = np.zeros((N_STATE, N_STATE))
    for pos, rate in POSITION_RATES:
        A[pos, rate] = 1.0
    A[DZ_LW, Z_LW] = A[DZ_RW, Z_RW] = -kt / mw
    B = np.zeros((N_STATE, len(INPUT_NAMES)))
    # each wheel carries half the decoupling's heave force and its share of the roll moment, reversed
    B[DZ_LW, NU1], B[DZ_LW, NU2] = -mb / (2 * mw), -j / (2 * a * mw)
    B[DZ_RW, NU1], B[DZ_RW, NU2] = -mb / (2 * mw), +j / (2 * a * mw)
    B[DZ_B, NU1] = 1.0
    B[DTHETA, NU2] = 1.0
    C = np.zeros((len(OUTPUT_NAMES), N_STATE))
    C[: _Y["ddz_lw"]] = position_outputs()
    C[_Y["ddz_lw"], Z_LW] = -kt / mw
    C[_Y["ddz_rw"], Z_RW] = -kt / mw
    D = np.zeros((len(OUTPUT_NAMES), len(INPUT_NAMES)))
    D[_Y["ddz_lw"]] = B[DZ_LW]
    D[_Y["ddz_rw"]] = B[DZ_RW]
    return A, B, C, D


def _symmetric(m: np.ndarray) -> np.ndarray:
    return 0.5 * (m + m.T)


def check_weights(q: Sequence[float], r: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Weights as arrays; WeightError for wrong lengths, non-finite, negative q or non-positive r."""
    try:
        qa = np.asarray(q, dtype=float).reshape(-1)
        ra = np.asarray(r, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise WeightError(f"weights q={short_repr(q)}, r={short_repr(r)}: must be lists of numbers") from None
    if qa.size != len(OUTPUT_NAMES) or ra.size != len(INPUT_NAMES):
        raise WeightError(
            f"weights q={qa.tolist()}, r={ra.tolist()}: q needs {len(OUTPUT_NAMES)} entries and r {len(INPUT_NAMES)}"
        )
    if not (np.all(np.isfinite(qa)) and np.all(np.isfinite(ra))):
        raise WeightError(f"weights q={qa.tolist()}, r={ra.tolist()}: must be finite")
    if np.any(qa < 0) or np.any(ra <= 0):
        raise WeightError(f"weights q={qa.tolist()}, r={ra.tolist()}: q must be >= 0 and r > 0")
    if not np.any(qa > 0):
        # Q would be the epsilon regularization alone: a gain that weighs nothing of docs/model.md 5
        raise WeightError(f"weights q={qa.tolist()}: at least one entry of q must be > 0")
    return qa, ra


def cost_matrices(params: Params, q: Sequence[float], r: Sequence[float], epsilon: float):
    """(A, B, Q, R, N) of docs/model.md 5, Q and R symmetrized."""
    qa, ra = check_weights(q, r)
    A, B, C, D = linear_model(params)
    qm = np.diag(qa)
    Q = _symmetric(C.T @ qm @ C + epsilon * np.eye(N_STATE))
    R = _symmetric(np.diag(ra) + D.T @ qm @ D)
    N = C.T @ qm @ D
    return A, B, Q, R, N


# A closed-loop eigenvalue counts as stable only with a real part below -STABILITY_RTOL times the
# spectrum's scale: an undamped mode comes back from the solver with a real part of +-1e-16, whose
# sign is round-off and differs between CPUs.
STABILITY_RTOL = 1e-8


def is_stabilizing(eig: np.ndarray, rtol: float = STABILITY_RTOL) -> bool:
    """True if every eigenvalue lies clearly in the open left half-plane.

    Parameters
    ----------
    eig : array of complex
        Closed-loop eigenvalues (rad/s).
    rtol : float
        A real part must be below ``-rtol * max(1, max |eig|)``; eigenvalues within that band of
        the imaginary axis are undamped to round-off and are not stable, whatever their sign.
    """
    e = np.asarray(eig, dtype=complex).reshape(-1)
    if e.size == 0 or not np.all(np.isfinite(e)):
        return False
    scale = max(1.0, float(np.max(np.abs(e))))
    return bool(np.all(e.real < -rtol * scale))


def lqr_gain(params: Params, q: Sequence[float], r: Sequence[float], epsilon: float) -> np.ndarray:
    """K (2 x 8) with nu = -K x, from ``control.lqr(A, B, Q, R, N)``.

    Raises
    ------
    WeightError
        Weights of the wrong shape or sign, or for which the Riccati equation has no
        stabilizing solution; the message names the weights.
    """
    import control  # deferred: python-control is slow to import and only needed here

    A, B, Q, R, N = cost_matrices(params, q, r, epsilon)
    try:
        K, _, eig = control.lqr(A, B, Q, R, N)
    except Exception as exc:  # noqa: BLE001 - python-control raises several types here
        raise WeightError(
            f"weights q={list(map(float, q))}, r={list(map(float, r))}, epsilon={epsilon}: "
            f"Riccati equation not solvable ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
        ) from None
    K = np.asarray(K, dtype=float)
    if not np.all(np.isfinite(K)) or not is_stabilizing(eig):
        raise WeightError(f"weights q={plain(list(q))}, r={plain(list(r))}: LQR gives no stabilizing gain")
    return _mirror_symmetric(K, Q, R, N)


# Left-right mirror: wheels swap, roll changes sign (states); nu2 changes sign (inputs).
_MIRROR_X = np.zeros((N_STATE, N_STATE))
for _i, _j, _sign in ((Z_LW, Z_RW, 1), (DZ_LW, DZ_RW, 1), (Z_RW, Z_LW, 1), (DZ_RW, DZ_LW, 1), (Z_B, Z_B, 1),
                      (DZ_B, DZ_B, 1), (THETA, THETA, -1), (DTHETA, DTHETA, -1)):
    _MIRROR_X[_i, _j] = _sign
_MIRROR_U = np.diag([1.0 if name != "nu2" else -1.0 for name in INPUT_NAMES])


def _mirror_symmetric(K: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray) -> np.ndarray:
    """For a left-right symmetric cost (equal wheel weights) the optimal gain is mirror-symmetric;
    the Riccati solver leaves ~1e-12 of asymmetry, which a symmetric road turns into roll. Remove it."""
    mx, mu = _MIRROR_X, _MIRROR_U

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1e-300))

    if same(mx @ Q @ mx, Q) and same(mu @ R @ mu, R) and same(mx @ N @ mu, N):
        return 0.5 * (K + mu @ K @ mx)
    return K
