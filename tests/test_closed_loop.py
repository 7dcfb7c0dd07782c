"""A short closed loop of the seed robot: generated C controller + an RK4 plant written here."""
from __future__ import annotations

import numpy as np
import pytest

from pvfc.codegen.cbuild import CController
from pvfc.modeling.plant import Plant, wall_vector
from pvfc.modeling.start import start_configuration

H = 1e-3


def closed_loop(spec, controller, lib, gamma: float, seconds: float):
    c = CController(spec, lib)
    c.params.gamma_nominal = gamma
    dyn = Plant(controller.model).dynamics
    fns = controller.model.functions()
    no_wall = wall_vector(False, (1.0, 1.0), 0.0, 0.0, 0.0)
    m = spec.nq

    def f(x, T):
        return np.concatenate([x[m:], np.array(dyn(x[:m], x[m:], T, no_wall)[0]).ravel()])

    q = start_configuration(spec)
    x = np.concatenate([q, np.zeros(m)])
    assert c.init(q, x[m:]) == 0
    T_hist, E_hist, status = [], [], 0
    for _ in range(int(round(seconds / H))):
        status |= c.step(x[:m], x[m:], H)
        T = c.T
        T_hist.append(T)
        E_hist.append(c.output.E_aug)
        k1 = f(x, T)
        k2 = f(x + H / 2 * k1, T)
        k3 = f(x + H / 2 * k2, T)
        k4 = f(x + H * k3, T)
        x = x + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    M = np.array(fns["mass"](x[:m]))
    E_end = 0.5 * x[m:] @ M @ x[m:] + 0.5 * spec.controller.m_f * c.qf @ c.qf
    return np.array(T_hist), np.array(E_hist + [E_end]), np.array(fns["fk"](x[:m])).ravel(), status


def test_gamma1_tracks_the_circle_inside_the_limits_and_conserves_energy(seed_spec, seed_controller, c_libraries):
    T, E, x_end, status = closed_loop(seed_spec, seed_controller, c_libraries[("seed", "double")], 1.0, 3.0)
    assert status == 0
    assert T.min() >= 0.0 and T.max() <= 5.0
    values = dict(seed_spec.field.params)
    distance = abs(np.hypot(x_end[0] - values["center_x"], x_end[1] - values["center_y"]) - values["radius"])
    assert distance < 1e-3  # started 0.05 m outside the circle
    assert np.max(np.abs(E - seed_spec.controller.Ebar)) < 1e-3


def test_gamma5_violates_the_limits_at_t0(seed_spec, seed_controller, c_libraries):
    T, _, _, status = closed_loop(seed_spec, seed_controller, c_libraries[("seed", "double")], 5.0, 0.002)
    assert T[0].min() < 0.0 or T[0].max() > 5.0
    assert status & 32


@pytest.mark.parametrize("gamma", [0.0, 3.0])
def test_augmented_energy_is_conserved_for_other_gammas(seed_spec, seed_controller, c_libraries, gamma):
    """Passivity of the law does not depend on gamma: free motion keeps E_aug (to discretisation)."""
    _, E, _, _ = closed_loop(seed_spec, seed_controller, c_libraries[("seed", "double")], gamma, 0.5)
    assert np.max(np.abs(E - seed_spec.controller.Ebar)) < 1e-3
