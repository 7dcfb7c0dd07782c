"""The law's M v and C(q, q') v from the factorisation M = J^T D J (modeling.robot) against the Christoffel matrix
of M itself, for every shipped robot, at random states: the same expressions in exact arithmetic."""
import casadi as ca
import numpy as np
import pytest

from modeling.robot import robot_model
from modeling.spec import builtin_spec_path, load_spec

ROBOTS = ["seed", "arm3c8", "pointmass4", "planar4", "spatial8"]


@pytest.mark.parametrize("name", ROBOTS)
def test_factored_mass_and_coriolis_products_match_the_christoffel_matrix(name):
    model = robot_model(load_spec(builtin_spec_path(name)))
    m = model.q.numel()
    v = ca.SX.sym("v", m)
    args = [model.q, model.dq, v]
    ref = ca.Function("ref", args, [model.M @ v, model.C @ v, model.M])
    new = ca.Function("new", args, [model._mass_factored(v), model._coriolis_factored(v),
                                    model.twist_J.T @ model.twist_D @ model.twist_J])
    rng = np.random.default_rng(1)
    for _ in range(200):
        x = [rng.normal(size=m) * s for s in (0.4, 1.0, 1.0)]
        for a, b in zip(ref(*x), new(*x)):
            a, b = np.array(a), np.array(b)
            assert np.max(np.abs(a - b)) <= 1e-12 * (1.0 + np.max(np.abs(a)))
