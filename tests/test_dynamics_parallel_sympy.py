"""CasADi dynamics of the parallel kinds (point_mass, planar_platform, spatial_platform) against an independent
sympy derivation.

The oracle reads the robot's TOML document itself (not the parsed spec, not modeling/robot.py) and derives,
from the conventions of the spec format (docs: kinds of robot) and textbook rigid-body mechanics:

* the rotation R (rot_z(theta) planar; Rx(alpha) Ry(beta) Rz(gamma) spatial) and the world-frame angular
  velocity w from skew(w) = R' R^T, R' differentiated symbolically along q';
* M(q) as the Hessian in q' of T = 1/2 m |v_com|^2 + 1/2 w^T (R I_com R^T) w;
* C(q, q') from the Christoffel symbols of M;
* g(q) = dU/dq, U = -m gravity . (q_pos + R com);
* l_i = |q_pos + R attach_i - anchor_i| and A = -(dl/dq)^T;
* the Euler-Lagrange residual d/dt(dL/dq') - dL/dq, L = T - U, a check independent of the Christoffel formula.

Inertia products: [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] are taken as the tensor's own entries,
I = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] (as CASPR gives them), not as products of inertia
entering with a minus sign.
"""
from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp

REPO = Path(__file__).resolve().parents[1]
SHIPPED = ("pointmass4", "planar4", "spatial8")
N_STATES = 20
RTOL = 1e-10

# A spatial platform with everything non-trivial: COM off the reference point, a full inertia tensor
# (products non-zero; tensor entries, see the module docstring) and gravity with three non-zero components.
SPATIAL_FULL = """
name = "spatial_full"
description = "spatial platform, off-centre COM, full inertia tensor, oblique gravity"
kind = "spatial_platform"
gravity = [0.7, -0.4, -9.81]

[body]
mass = 7.5
inertia = [1.3, 0.9, 0.6, 0.11, -0.07, 0.05]
com = [0.08, -0.05, 0.35]

[[cable]]
anchor = [-4.0, -3.0, 5.0]
attach = [-0.6, -0.2, 0.3]

[[cable]]
anchor = [4.0, -3.0, 5.0]
attach = [0.6, -0.2, 0.3]

[[cable]]
anchor = [4.0, 3.0, 5.0]
attach = [0.6, 0.2, 0.3]

[[cable]]
anchor = [-4.0, 3.0, 5.0]
attach = [-0.6, 0.2, 0.3]

[[cable]]
anchor = [-4.0, -3.0, 1.0]
attach = [-0.7, -0.1, 0.8]

[[cable]]
anchor = [4.0, -3.0, 1.0]
attach = [0.7, -0.1, 0.8]

[[cable]]
anchor = [4.0, 3.0, 1.0]
attach = [0.7, 0.1, 0.8]

[[cable]]
anchor = [-4.0, 3.0, 1.0]
attach = [-0.7, 0.1, 0.8]

[limits]
T_min = 0.0
T_max = 200.0

[field]
kind = "circle"
center = [0.0, 0.0, 2.5]
normal = [0.0, 0.0, 1.0]
radius = 0.3
sigma = 0.2
speed = 0.3
orientation = [0.0, 0.0, 0.0]
orientation_sigma = 0.3

[controller]
m_f = 1.0
Ebar = 2.0
gamma = 1.0
gamma_mode = "adaptive"
period = 0.001

[start]
q = [0.2, -0.1, 2.4, 0.1, -0.2, 0.3]
"""

# A planar platform with an off-centre COM and gravity with both in-plane components (planar4 has neither).
PLANAR_COM = """
name = "planar_com"
description = "planar platform, off-centre COM, oblique gravity"
kind = "planar_platform"
gravity = [1.3, -9.81]

[body]
mass = 3.5
inertia = 0.07
com = [0.04, -0.06]

[[cable]]
anchor = [-1.1, -1.05]
attach = [-0.15, -0.1]

[[cable]]
anchor = [1.1, -1.05]
attach = [0.15, -0.1]

[[cable]]
anchor = [1.1, 1.05]
attach = [0.15, 0.1]

[[cable]]
anchor = [-1.1, 1.05]
attach = [-0.15, 0.1]

[limits]
T_min = 0.001
T_max = 60.0

[field]
kind = "circle"
center = [0.0, 0.0]
radius = 0.2
sigma = 0.15
speed = 0.2
orientation = 0.0
orientation_sigma = 0.3

[controller]
m_f = 1.0
Ebar = 0.5
gamma = 1.0
gamma_mode = "adaptive"
period = 0.001

[start]
q = [0.1, 0.05, 0.2]
"""

CONSTRUCTED = {"spatial_full": SPATIAL_FULL, "planar_com": PLANAR_COM}
ROBOTS = SHIPPED + tuple(CONSTRUCTED)
NQ = {"point_mass": 2, "planar_platform": 3, "spatial_platform": 6}


def robot_document(name: str) -> dict[str, Any]:
    text = CONSTRUCTED[name] if name in CONSTRUCTED else (REPO / "robots" / f"{name}.toml").read_text()
    return tomllib.loads(text)


# ---------------------------------------------------------------------------------------------- oracle


def rot_x(a):
    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def rot_y(b):
    return sp.Matrix([[sp.cos(b), 0, sp.sin(b)], [0, 1, 0], [-sp.sin(b), 0, sp.cos(b)]])


def rot_z(c):
    return sp.Matrix([[sp.cos(c), -sp.sin(c), 0], [sp.sin(c), sp.cos(c), 0], [0, 0, 1]])


def inertia_tensor(kind: str, inertia) -> sp.Matrix:
    if kind == "planar_platform":
        return sp.Matrix([[sp.nsimplify(inertia)]])
    v = [sp.nsimplify(x) for x in inertia]
    if len(v) == 3:
        v = v + [0, 0, 0]
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = v
    return sp.Matrix([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])  # tensor entries (CASPR)


@dataclass
class Oracle:
    nq: int
    nt: int
    dim: int
    start: np.ndarray
    M: Callable
    C: Callable
    g: Callable
    U: Callable
    A: Callable
    lengths: Callable
    Mdot: Callable
    lagrange: Callable  # (q, dq, ddq) -> d/dt dL/ddq - dL/dq
    omega: Callable  # (q, dq) -> world angular velocity (3,) spatial / (1,) planar / (0,) point mass


def derive(doc: dict[str, Any]) -> Oracle:
    kind = doc["kind"]
    nq = NQ[kind]
    dim = 3 if kind == "spatial_platform" else 2
    q = sp.Matrix(sp.symbols(f"q0:{nq}", real=True))
    dq = sp.Matrix(sp.symbols(f"dq0:{nq}", real=True))
    ddq = sp.Matrix(sp.symbols(f"ddq0:{nq}", real=True))
    body = doc["body"]
    m = sp.nsimplify(body["mass"])
    grav = sp.Matrix([sp.nsimplify(x) for x in doc.get("gravity", [0.0] * dim)])
    assert grav.shape == (dim, 1)
    pos = q[:dim, 0]
    if kind == "point_mass":
        R = sp.eye(dim)
    elif kind == "planar_platform":
        th = q[2]
        R = sp.Matrix([[sp.cos(th), -sp.sin(th)], [sp.sin(th), sp.cos(th)]])
    else:
        R = rot_x(q[3]) * rot_y(q[4]) * rot_z(q[5])
    com = sp.Matrix([sp.nsimplify(x) for x in body.get("com", [0.0] * dim)]) if kind != "point_mass" \
        else sp.zeros(dim, 1)

    # angular velocity from skew(w) = R' R^T
    Rdot = sp.zeros(dim, dim)
    for k in range(nq):
        Rdot += R.diff(q[k]) * dq[k]
    W = (Rdot * R.T).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    assert (W + W.T).applyfunc(sp.simplify) == sp.zeros(dim, dim), "R' R^T is not skew-symmetric"
    if kind == "point_mass":
        w = sp.zeros(0, 1)
        rot_ke = sp.Integer(0)
    elif kind == "planar_platform":
        w = sp.Matrix([W[1, 0]])
        rot_ke = sp.Rational(1, 2) * (w.T * inertia_tensor(kind, body["inertia"]) * w)[0]
    else:
        w = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
        I_world = R * inertia_tensor(kind, body["inertia"]) * R.T
        rot_ke = sp.Rational(1, 2) * (w.T * I_world * w)[0]

    p_com = pos + R * com
    v_com = p_com.jacobian(q) * dq
    T = sp.Rational(1, 2) * m * (v_com.T * v_com)[0] + rot_ke
    U = -m * (grav.T * p_com)[0]

    M = sp.hessian(T, list(dq))
    assert not (M.free_symbols & set(dq)), "kinetic energy not quadratic in dq"
    dM = [M.diff(q[k]) for k in range(nq)]  # dM[k][i, j] = dM_ij / dq_k
    C = sp.Matrix(nq, nq, lambda i, j: sum(
        sp.Rational(1, 2) * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * dq[k] for k in range(nq)))
    g = sp.Matrix([U.diff(q[i]) for i in range(nq)])
    Mdot = sp.zeros(nq, nq)
    for k in range(nq):
        Mdot += dM[k] * dq[k]

    Lag = T - U
    p = sp.Matrix([Lag.diff(dq[i]) for i in range(nq)])
    EL = sp.Matrix([sum(p[i].diff(q[k]) * dq[k] + p[i].diff(dq[k]) * ddq[k] for k in range(nq))
                    - Lag.diff(q[i]) for i in range(nq)])

    cables = doc["cable"]
    lengths = []
    for cab in cables:
        anchor = sp.Matrix([sp.nsimplify(x) for x in cab["anchor"]])
        attach = sp.Matrix([sp.nsimplify(x) for x in cab.get("attach", [0.0] * dim)])
        d = pos + R * attach - anchor
        lengths.append(sp.sqrt((d.T * d)[0]))
    lv = sp.Matrix(lengths)
    A = -lv.jacobian(q).T

    qs, dqs, ddqs = list(q), list(dq), list(ddq)

    def lam(args, expr, shape=None):
        f = sp.lambdify(args, expr, "numpy", cse=True)
        if shape is None:
            return lambda *a: np.array(f(*a), dtype=float)
        return lambda *a: np.array(f(*a), dtype=float).reshape(shape)

    return Oracle(
        nq=nq, nt=len(cables), dim=dim, start=np.array(doc["start"]["q"], dtype=float),
        M=lam([qs], M, (nq, nq)), C=lam([qs, dqs], C, (nq, nq)), g=lam([qs], g, (nq,)),
        U=lam([qs], U, ()), A=lam([qs], A, (nq, len(cables))), lengths=lam([qs], lv, (len(cables),)),
        Mdot=lam([qs, dqs], Mdot, (nq, nq)), lagrange=lam([qs, dqs, ddqs], EL, (nq,)),
        omega=lam([qs, dqs], w, (w.shape[0],)))


# --------------------------------------------------------------------------------------------- helpers


def random_states(oracle: Oracle, seed: int):
    """N_STATES (q, dq, ddq): positions within +-0.3 m of the start, angles within +-0.6 rad."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(N_STATES):
        q = oracle.start.copy()
        q[:oracle.dim] += rng.uniform(-0.3, 0.3, oracle.dim)
        q[oracle.dim:] = rng.uniform(-0.6, 0.6, oracle.nq - oracle.dim)
        out.append((q, rng.normal(0.0, 1.0, oracle.nq), rng.normal(0.0, 1.0, oracle.nq)))
    return out


def rel_err(actual, expected) -> float:
    """max |actual - expected| relative to max |expected| (floored at 1 so that zero quantities compare
    absolutely)."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    if actual.size == 0:
        return 0.0
    return float(np.max(np.abs(actual - expected)) / max(1.0, float(np.max(np.abs(expected)))))


def check(what: str, actual, expected, rtol: float = RTOL) -> float:
    e = rel_err(actual, expected)
    assert e <= rtol, f"{what}: relative error {e:.3e} > {rtol:.0e}\nactual\n{actual}\nexpected\n{expected}"
    return e


def casadi_functions(name: str) -> dict:
    from pvfc.modeling.robot import robot_model
    from pvfc.modeling.spec import load_spec, parse_spec

    spec = parse_spec(tomllib.loads(CONSTRUCTED[name]), "test.toml") if name in CONSTRUCTED else load_spec(name)
    return robot_model(spec).functions()


def ev(f, *args) -> np.ndarray:
    return np.array(f(*args), dtype=float)


# -------------------------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return request.param


@pytest.fixture(scope="module")
def oracle(robot):
    return derive(robot_document(robot))


@pytest.fixture(scope="module")
def states(robot, oracle):
    return random_states(oracle, 1000 + ROBOTS.index(robot))


@pytest.fixture(scope="module")
def fns(robot):
    return casadi_functions(robot)


# ------------------------------------------------------------------ the oracle on its own (no pvfc code)


def test_oracle_lagrange_equals_christoffel_form(oracle, states):
    for q, dq, ddq in states:
        lhs = oracle.M(q) @ ddq + oracle.C(q, dq) @ dq + oracle.g(q)
        check("oracle M ddq + C dq + g vs Euler-Lagrange", lhs, oracle.lagrange(q, dq, ddq), 1e-12)


def test_oracle_physical_properties(oracle, states):
    for q, dq, _ in states:
        M = oracle.M(q)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13)
        assert np.linalg.eigvalsh(M).min() > 0
        S = oracle.Mdot(q, dq) - 2 * oracle.C(q, dq)
        assert rel_err(S, -S.T) < 1e-12
        # Mdot against a central difference of M along dq
        eps = 1e-6
        fd = (oracle.M(q + eps * dq) - oracle.M(q - eps * dq)) / (2 * eps)
        check("oracle Mdot vs finite difference", oracle.Mdot(q, dq), fd, 1e-7)
        # A = -(dl/dq)^T: cable power T.A^T dq = -d/dt sum T_i l_i
        tens = np.linspace(1.0, 2.0, oracle.nt)
        fd_l = (oracle.lengths(q + eps * dq) - oracle.lengths(q - eps * dq)) / (2 * eps)
        check("oracle cable power", tens @ oracle.A(q).T @ dq, -tens @ fd_l, 1e-7)


def test_oracle_angular_velocity_textbook(robot, oracle, states):
    """w from skew(w) = R' R^T against the textbook forms: theta' (planar); for XYZ Euler angles
    w = alpha' e_x + beta' Rx(alpha) e_y + gamma' Rx(alpha) Ry(beta) e_z."""
    doc = robot_document(robot)
    for q, dq, _ in states:
        w = oracle.omega(q, dq)
        if doc["kind"] == "point_mass":
            assert w.shape == (0,)
        elif doc["kind"] == "planar_platform":
            check("planar w", w, [dq[2]], 1e-14)
        else:
            a, b = q[3], q[4]
            Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
            Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
            ex, ey, ez = np.eye(3)
            check("spatial w", w, dq[3] * ex + dq[4] * (Rx @ ey) + dq[5] * (Rx @ Ry @ ez), 1e-13)


def test_oracle_rigid_body_identities(robot, oracle, states):
    """Textbook consequences of the energy: M's translational block is m I; the linear momentum is
    m v_com; the gravity wrench on the reference point is -(m g, (R com) x m g)."""
    doc = robot_document(robot)
    m = doc["body"]["mass"]
    dim = oracle.dim
    grav = np.array(doc.get("gravity", [0.0] * dim), dtype=float)
    for q, _, _ in states:
        M = oracle.M(q)
        np.testing.assert_allclose(M[:dim, :dim], m * np.eye(dim), rtol=0, atol=1e-13)
        g = oracle.g(q)
        check("gravity force", g[:dim], -m * grav, 1e-13)
        if doc["kind"] == "planar_platform":
            th = q[2]
            rc = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]) @ np.array(doc["body"].get(
                "com", [0.0, 0.0]))
            # dU/dtheta = -(rc x m g)_z
            check("planar gravity torque", g[2], -(rc[0] * m * grav[1] - rc[1] * m * grav[0]), 1e-13)


# ----------------------------------------------------------------------- CasADi model against the oracle


def test_mass_matches_oracle(oracle, states, fns):
    for q, _, _ in states:
        check("mass", ev(fns["mass"], q), oracle.M(q))


def test_coriolis_matches_oracle(oracle, states, fns):
    for q, dq, _ in states:
        check("coriolis", ev(fns["coriolis"], q, dq), oracle.C(q, dq))


def test_gravity_matches_oracle(oracle, states, fns):
    for q, _, _ in states:
        check("gravity", ev(fns["gravity"], q).ravel(), oracle.g(q))


def test_potential_matches_oracle(oracle, states, fns):
    for q, _, _ in states:
        check("potential", ev(fns["potential"], q).reshape(()), oracle.U(q))


def test_structure_and_lengths_match_oracle(oracle, states, fns):
    for q, _, _ in states:
        check("lengths", ev(fns["lengths"], q).ravel(), oracle.lengths(q))
        check("structure", ev(fns["structure"], q), oracle.A(q))


def test_equations_of_motion_match_lagrange(oracle, states, fns):
    """M q'' + C q' + g of the CasADi model against d/dt(dL/dq') - dL/dq of the sympy Lagrangian."""
    for q, dq, ddq in states:
        lhs = ev(fns["mass"], q) @ ddq + ev(fns["coriolis"], q, dq) @ dq + ev(fns["gravity"], q).ravel()
        check("M ddq + C dq + g vs Euler-Lagrange", lhs, oracle.lagrange(q, dq, ddq))


def test_model_physical_properties(oracle, states, fns):
    """On the CasADi model alone: M symmetric positive definite, dM/dt - 2C skew (dM/dt by a central
    difference of the model's M along q'), cable power T^T A^T q' = -d/dt sum T_i l_i for constant T."""
    eps = 1e-6
    tens = np.linspace(1.0, 3.0, oracle.nt)
    for q, dq, _ in states:
        M = ev(fns["mass"], q)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13)
        assert np.linalg.eigvalsh(M).min() > 0
        Mdot = (ev(fns["mass"], q + eps * dq) - ev(fns["mass"], q - eps * dq)) / (2 * eps)
        S = Mdot - 2 * ev(fns["coriolis"], q, dq)
        assert rel_err(S, -S.T) < 1e-7, S + S.T
        fd_l = (ev(fns["lengths"], q + eps * dq) - ev(fns["lengths"], q - eps * dq)).ravel() / (2 * eps)
        check("cable power", tens @ ev(fns["structure"], q).T @ dq, -tens @ fd_l, 1e-7)
