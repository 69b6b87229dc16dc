"""Mixed SH-ADD (Savaresi and Spelta, 2007): the four switching branches worked by hand, and a bump run."""

from __future__ import annotations

import numpy as np
import pytest

from susp_ros.control import make_controller
from susp_ros.engine.simulate import simulate
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW, N_STATE, STATE_NAMES, Z_B
from susp_ros.model.scenarios import make_road


def _state(z_b: float, dz_b: float, dz_w: tuple[float, float], dtheta: float = 0.0) -> np.ndarray:
    x = np.zeros(N_STATE)
    x[Z_B], x[DZ_B], x[DTHETA] = z_b, dz_b, dtheta
    x[DZ_LW], x[DZ_RW] = dz_w
    return x


# (name, z_b [m], z_b' [m/s], wheel velocities [m/s], a theta' [m/s], branch per strut, hard per strut).
# Each state is built so that skyhook and ADD disagree at the strut, so the branch decides the area:
#   sh_hard:  |z''| small, z' (z' - z_w') > 0, z'' (z' - z_w') < 0  -> skyhook branch, hard
#   sh_soft:  |z''| small, z' (z' - z_w') < 0, z'' (z' - z_w') > 0  -> skyhook branch, soft
#   add_hard: |z''| large, z' (z' - z_w') < 0, z'' (z' - z_w') > 0  -> ADD branch, hard
#   add_soft: |z''| large, z' (z' - z_w') > 0, z'' (z' - z_w') < 0  -> ADD branch, soft
#   roll:     body velocity +0.2 left, -0.2 right, wheels +0.3: the roll acceleration puts the right
#             strut in the ADD branch (soft, where skyhook says hard), the left in the skyhook one (soft)
CASES = [
    ("sh_hard", 0.0, 0.2, (0.0, 0.0), 0.0, ("sh", "sh"), (True, True)),
    ("sh_soft", 0.03, 0.2, (0.4, 0.4), 0.0, ("sh", "sh"), (False, False)),
    ("add_hard", -0.05, -0.01, (-0.03, -0.03), 0.0, ("add", "add"), (True, True)),
    ("add_soft", -0.05, -0.03, (-0.01, -0.01), 0.0, ("add", "add"), (False, False)),
    ("roll", 0.0, 0.0, (0.3, 0.3), 0.2, ("sh", "add"), (False, False)),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_each_switching_branch_gives_the_hand_worked_area(params, plant, case):
    name, z_b, dz_b, dz_w, a_dtheta, branches, hard = case
    a = params.vehicle.half_track
    x = _state(z_b, dz_b, dz_w, a_dtheta / a)
    ctl = make_controller("shadd", params, plant)
    alpha = params.control.shadd_alpha
    # The body acceleration at each attachment point from the plant's dynamics with passive areas
    # (what the law is documented to use), independently of the controller's kernel.
    nominal = params.valve.nominal_orifice_area
    d = plant.derivative(x, (nominal, nominal), (0.0, 0.0))
    for i, sigma in enumerate((1.0, -1.0)):
        v = dz_b + sigma * a_dtheta
        acc = d[DZ_B] + sigma * a * d[DTHETA]
        rel = v - dz_w[i]  # z' - z_w'
        assert acc * acc - alpha * alpha * v * v <= 0.0 if branches[i] == "sh" else acc * acc > alpha * alpha * v * v
        sh_says, add_says = v * rel > 0.0, acc * rel > 0.0
        if name != "roll":  # (the roll case checks the side of the attachment point, not the branch)
            assert sh_says != add_says, "the state must make the branch matter"
        assert (sh_says if branches[i] == "sh" else add_says) == hard[i]
        assert ctl.body_accelerations(x)[i] == pytest.approx(acc, rel=1e-12, abs=1e-12)
    expect = tuple(params.valve.orifice_area_min if h else params.valve.orifice_area_max for h in hard)
    cmd = ctl.command(x)
    assert cmd.areas_m2 == expect and not cmd.fallback
    assert ctl._areas(x) == expect


def test_a_bump_run_is_finite_and_dissipative(params, plant):
    ctl = make_controller("shadd", params, plant)
    result = simulate(plant, ctl, make_road(params, "different_time"), 3.0)
    assert result.error is None and result.nonfinite_states == 0
    states = np.column_stack([result[n] for n in STATE_NAMES])
    assert np.all(np.isfinite(states))
    area_min, area_max = params.valve.orifice_area_min, params.valve.orifice_area_max
    areas = np.concatenate([result["area_l"], result["area_r"]])
    # a two-state damper: only A_min and A_max, both used on the bump
    assert set(np.unique(areas)) <= {area_min, area_max} and {area_min, area_max} <= set(np.unique(areas))
    # dissipative: after the bump has passed, the energy decays (the last half second below half the peak)
    energy = np.array([plant.energy(x) for x in states])
    energy -= energy[0]  # above the static equilibrium the run starts from
    t = np.asarray(result["t"])
    assert np.max(energy[t > t[-1] - 0.5]) < 0.5 * np.max(energy)
