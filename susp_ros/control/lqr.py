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
from susp_ros.model.params import Params
from susp_ros.model.rules import plain, short_repr


class WeightError(InputError):
    """LQR weights rejected; the message names the weights."""


def linear_model(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of docs/model.md 5 (0-based indices, corrected signs)."""
    v = params.vehicle
    mb, j, mw, kt, a = v.body_mass, v.roll_inertia, v.wheel_mass, v.tire_stiffness, v.half_track
    A = np.zeros((8, 8))
    A[0, 1] = A[2, 3] = A[4, 5] = A[6, 7] = 1.0
    A[1, 0] = A[3, 2] = -kt / mw
    B = np.zeros((8, 2))
    B[1] = [-mb / (2 * mw), -j / (2 * a * mw)]
    B[3] = [-mb / (2 * mw), +j / (2 * a * mw)]
    B[5] = [1.0, 0.0]
    B[7] = [0.0, 1.0]
    C = np.zeros((5, 8))
    C[0, 4] = 1.0
    C[1, 6] = 1.0
    C[2, [0, 2, 4]] = [0.5, 0.5, -1.0]
    C[3, 0] = -kt / mw
    C[4, 2] = -kt / mw
    D = np.zeros((5, 2))
    D[3] = B[1]
    D[4] = B[3]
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
    if qa.size != 5 or ra.size != 2:
        raise WeightError(f"weights q={qa.tolist()}, r={ra.tolist()}: q needs 5 entries and r 2")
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
    Q = _symmetric(C.T @ qm @ C + epsilon * np.eye(8))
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
_MIRROR_X = np.zeros((8, 8))
for _i, _j, _sign in ((0, 2, 1), (1, 3, 1), (2, 0, 1), (3, 1, 1), (4, 4, 1), (5, 5, 1), (6, 6, -1), (7, 7, -1)):
    _MIRROR_X[_i, _j] = _sign
_MIRROR_U = np.diag([1.0, -1.0])


def _mirror_symmetric(K: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray) -> np.ndarray:
    """For a left-right symmetric cost (equal wheel weights) the optimal gain is mirror-symmetric;
    the Riccati solver leaves ~1e-12 of asymmetry, which a symmetric road turns into roll. Remove it."""
    mx, mu = _MIRROR_X, _MIRROR_U

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1e-300))

    if same(mx @ Q @ mx, Q) and same(mu @ R @ mu, R) and same(mx @ N @ mu, N):
        return 0.5 * (K + mu @ K @ mx)
    return K
