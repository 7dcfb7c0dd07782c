"""Velocity fields: direction properties, the ellipse kind end to end, and dVbar/dt by finite differences."""
from __future__ import annotations

import tomllib

import casadi as ca
import numpy as np
import pytest

from pvfc.codegen.cbuild import CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.modeling.checks import design_report
from pvfc.modeling.controller import Controller, unpack_parameters
from pvfc.modeling.fields import field_class
from pvfc.modeling.pvfc_law import pvfc_terms
from pvfc.modeling.spec import builtin_spec_path, parse_spec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import parameter_size, parameter_vector_default


@pytest.fixture(scope="module")
def ellipse_spec():
    data = tomllib.loads(builtin_spec_path("seed").read_text())
    data["name"] = "ellipse"
    data["field"] = {"kind": "ellipse", "center": [0.8, 0.8], "radius_x": 0.5, "radius_y": 0.45,
                     "sigma": 0.3, "speed": 0.5}
    # 2 % outside the ellipse, at the seed's start angle
    data["start"]["position"] = [0.8 + 1.02 * 0.5 * np.cos(1.0), 0.8 + 1.02 * 0.45 * np.sin(1.0)]
    return parse_spec(data, "ellipse.toml")


def _task_field(kind, values):
    x = ca.SX.sym("x", 2)
    p = {k: ca.SX(v) for k, v in values.items()}
    return ca.Function("V", [x], [field_class(kind).velocity(x, p)])


@pytest.mark.parametrize("kind,values", [
    ("circle", {"center_x": 0.8, "center_y": 0.8, "radius": 0.5, "sigma": 0.3, "speed": 0.5}),
    ("ellipse", {"center_x": 0.8, "center_y": 0.8, "radius_x": 0.5, "radius_y": 0.42, "sigma": 0.3, "speed": 0.5}),
])
def test_field_attracts_from_both_sides_and_circulates_clockwise(kind, values):
    V = _task_field(kind, values)
    fcls = field_class(kind)
    for point in fcls.path_points(values, 24):
        outward = fcls.path_offset(values, point, 1.0) - point  # the curve's unit normal
        for offset, sign in ((0.05, -1.0), (-0.05, 1.0)):  # outside: inward; inside: outward
            v = np.array(V(fcls.path_offset(values, point, offset))).ravel()
            assert sign * v @ outward > 0
        on = np.array(V(point)).ravel()
        assert outward[0] * on[1] - outward[1] * on[0] < 0  # clockwise
        assert abs(on @ outward) < 1e-9 * np.linalg.norm(on)  # on the curve: tangent only


def test_ellipse_robot_passes_the_design_check_and_its_c_equals_casadi(ellipse_spec, tmp_path):
    ctl = Controller(ellipse_spec)
    report = design_report(ellipse_spec, ctl, path_samples=120, closure_samples=12)
    assert not report.errors, report.errors
    write_files(render_controller(ellipse_spec, ctl), tmp_path)
    c = CController(ellipse_spec, build_shared(ellipse_spec, tmp_path, tmp_path / "lib.so"))
    q = start_configuration(ellipse_spec)
    dq = np.array([0.1, -0.05])
    p = np.array(parameter_vector_default(ellipse_spec))
    c.init(q, dq)
    state = {"qf": c.qf, "Ef": c.state.Ef, "l_prev": np.array(c.state.l_prev[:]), "T_hold": np.array(c.state.T_hold[:])}
    c.step(q, dq, 1e-3)
    ref = ctl.step(q=q, dq=dq, h=1e-3, p=p, **state)
    np.testing.assert_array_equal(c.T, np.array(ref["T"]).ravel())


def test_float_and_double_agree_on_status_in_adaptive_mode(seed_spec, c_libraries):
    """At a box edge the float round-off must not raise TENSION_CLIPPED where double does not."""
    cd = CController(seed_spec, c_libraries[("seed", "double")])
    cf = CController(seed_spec, c_libraries[("seed", "float")], use_float=True)
    rng = np.random.default_rng(9)
    q0 = start_configuration(seed_spec)
    saturated = 0
    for _ in range(300):
        q = q0 + rng.normal(0, 0.01, 2)
        dq = rng.normal(0, 0.3, 2)
        for c in (cd, cf):
            c.params.gamma_mode = 1
            c.params.gamma_nominal = 4.0
            c.init(q, dq)
        sd, sf = cd.step(q, dq, 1e-3), cf.step(q, dq, 1e-3)
        assert sd == sf
        saturated += sd == 1
    assert saturated > 50


def test_w_matches_finite_differences_of_the_field(seed_spec, seed_controller):
    """tau_G uses w = Mbar dVbar/dt + Cbar Vbar with dVbar/dt from CasADi's Jacobian; rebuild it from
    central differences of Vbar along q' and the (sympy-checked) M and C."""
    model = seed_controller.model
    k = seed_spec.nf
    qf = ca.SX.sym("qf", k)
    p = ca.SX.sym("p", parameter_size(seed_spec))
    t = pvfc_terms(model, qf, unpack_parameters(seed_spec, p))
    law = ca.Function("law", [model.q, model.dq, qf, p], [t.Vbar, t.tau_G])
    fns = model.functions()
    pv = np.array(parameter_vector_default(seed_spec))
    rng = np.random.default_rng(10)
    q0 = start_configuration(seed_spec)
    for _ in range(20):
        q = q0 + rng.normal(0, 0.01, 2)
        dq = rng.normal(0, 0.3, 2)
        qfv = rng.normal(0.7, 0.05, k)
        Vbar, tau_G = (np.array(v).ravel() for v in law(q, dq, qfv, pv))
        eps = 1e-6
        ahead = np.array(law(q + eps * dq, dq, qfv, pv)[0]).ravel()
        behind = np.array(law(q - eps * dq, dq, qfv, pv)[0]).ravel()
        dV = (ahead - behind) / (2 * eps)
        M = np.array(fns["mass"](q))
        C = np.array(fns["coriolis"](q, dq))
        Mbar = np.block([[M, np.zeros((2, k))], [np.zeros((k, 2)), np.eye(k)]])
        w = Mbar @ dV + np.concatenate([C @ Vbar[:2], np.zeros(k)])
        P = Mbar @ Vbar
        qbar = np.concatenate([dq, qfv])
        G = (np.outer(w, P) - np.outer(P, w)) / (2 * pv[2])
        np.testing.assert_allclose(G @ qbar, tau_G, rtol=1e-6, atol=1e-7)
