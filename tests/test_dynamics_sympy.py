"""CasADi dynamics against an independent sympy Lagrange derivation."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import ROBOTS

from pvfc.modeling.robot import RobotModel


def sympy_model(spec):
    """M(q), the Euler-Lagrange velocity terms c(q, dq) = dM/dt dq - dKE/dq, dM/dt, and cable lengths,
    derived from the kinetic energy with sympy (no Christoffel symbols, no CasADi)."""
    m = spec.nq
    q = sp.symbols(f"q0:{m}")
    dq = sp.symbols(f"dq0:{m}")
    theta, joint, coms = 0, sp.Matrix([0, 0]), []
    joints, thetas = [], []
    for i, link in enumerate(spec.links):
        theta = theta + q[i]
        thetas.append(theta)
        joints.append(joint)
        coms.append(joint + link.com * sp.Matrix([sp.cos(theta), sp.sin(theta)]))
        joint = joint + link.length * sp.Matrix([sp.cos(theta), sp.sin(theta)])
    qv, dqv = sp.Matrix(q), sp.Matrix(dq)
    ke = 0
    for link, com, th in zip(spec.links, coms, thetas):
        v = com.jacobian(qv) * dqv
        w = sp.Matrix([th]).jacobian(qv) * dqv
        ke += sp.Rational(1, 2) * link.mass * (v.T * v)[0] + sp.Rational(1, 2) * link.inertia * w[0] ** 2
    M = sp.hessian(ke, dq)
    Mdot = sp.Matrix(m, m, lambda i, j: sum(sp.diff(M[i, j], q[k]) * dq[k] for k in range(m)))
    c = Mdot * dqv - sp.Matrix([sp.diff(ke, qi) for qi in q])
    lengths = []
    for cable in spec.cables:
        k = cable.link - 1
        p = joints[k] + cable.attach * sp.Matrix([sp.cos(thetas[k]), sp.sin(thetas[k])])
        d = p - sp.Matrix(cable.anchor)
        lengths.append(sp.sqrt(d[0] ** 2 + d[1] ** 2))
    L = sp.Matrix(lengths)
    A = -L.jacobian(qv).T
    args = (q, dq)
    return (sp.lambdify(args, M, "numpy"), sp.lambdify(args, c, "numpy"),
            sp.lambdify(args, Mdot, "numpy"), sp.lambdify(args, A, "numpy"))


@pytest.mark.parametrize("robot", ROBOTS)
def test_mass_coriolis_structure_match_sympy(robot, specs, controllers):
    spec = specs[robot]
    fns = controllers[robot].model.functions()
    M_s, c_s, Mdot_s, A_s = sympy_model(spec)
    rng = np.random.default_rng(11)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, spec.nq)
        dq = rng.normal(0, 2.0, spec.nq)
        M = np.array(fns["mass"](q))
        C = np.array(fns["coriolis"](q, dq))
        A = np.array(fns["structure"](q))
        np.testing.assert_allclose(M, np.array(M_s(q, dq), dtype=float), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C @ dq, np.array(c_s(q, dq), dtype=float).ravel(), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(A, np.array(A_s(q, dq), dtype=float), rtol=1e-10, atol=1e-12)
        # M positive definite and symmetric
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("robot", ROBOTS)
def test_mdot_minus_2c_is_skew(robot, specs, controllers):
    spec = specs[robot]
    fns = controllers[robot].model.functions()
    _, _, Mdot_s, _ = sympy_model(spec)
    rng = np.random.default_rng(12)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, spec.nq)
        dq = rng.normal(0, 2.0, spec.nq)
        S = np.array(Mdot_s(q, dq), dtype=float) - 2 * np.array(fns["coriolis"](q, dq))
        np.testing.assert_allclose(S, -S.T, atol=1e-11)


def test_structure_matrix_is_minus_length_gradient_numerically(seed_spec, seed_controller):
    """A = -(dl/dq)^T checked by central differences of the cable lengths (sign convention)."""
    fns = seed_controller.model.functions()
    q = np.array([0.3, 1.1])
    eps = 1e-6
    grad = np.column_stack([(np.array(fns["lengths"](q + eps * e)) - np.array(fns["lengths"](q - eps * e))).ravel()
                            / (2 * eps) for e in np.eye(2)])
    np.testing.assert_allclose(np.array(fns["structure"](q)), -grad.T, atol=1e-8)


def test_robot_model_builds_for_non_default_geometry(seed_spec):
    # the seed's first cable moved to link 2: the model follows the spec, nothing is hard-wired
    from dataclasses import replace

    cables = list(seed_spec.cables)
    cables[0] = replace(cables[0], link=2, attach=0.3)
    model = RobotModel(replace(seed_spec, cables=tuple(cables)))
    A = np.array(model.functions()["structure"]([0.2, 0.9]))
    A0 = np.array(RobotModel(seed_spec).functions()["structure"]([0.2, 0.9]))
    assert not np.allclose(A[:, 0], A0[:, 0])
    np.testing.assert_allclose(A[:, 1:], A0[:, 1:])
