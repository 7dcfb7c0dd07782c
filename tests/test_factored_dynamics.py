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


def _variant(name: str):
    """arm4c8: arm3c8 with a fourth link (m = 4, a task of 2: a null space of 2 in the field's pseudo-inverse);
    spatial8_aniso: spatial8 with a body inertia of three different axes (a gyroscopic moment); my_arm: the
    tutorial's two-link arm, whose M and C come from the factorisation."""
    import tomllib

    from modeling.spec import parse_spec

    if name == "my_arm":
        return load_spec(builtin_spec_path("seed").parents[1] / "examples" / "tutorial" / "my_arm.toml")
    base = "arm3c8" if name == "arm4c8" else "spatial8"
    data = tomllib.loads(builtin_spec_path(base).read_text())
    data["name"] = name
    if name == "arm4c8":
        data["link"].append({"length": 0.3, "mass": 0.4, "com": 0.15, "inertia": 0.01})
        data["cable"][-1]["link"] = 4
        data["start"]["q"] = [*data["start"]["q"], 0.3]
    else:
        data["body"]["inertia"] = [0.8, 1.3, 1.9]
    return parse_spec(data, f"{name}.toml")


@pytest.mark.parametrize("name", [*ROBOTS, "arm4c8", "spatial8_aniso", "my_arm"])
def test_the_fields_force_is_m_times_casadis_derivative_of_v_plus_c_v(name):
    """M dV/dt + C(q, q') V of the law (modeling.robot.field_force: for an arm from the factors of V's own solves,
    for a platform CasADi's forward derivative, M dV/dt and C V from the factorisation in one product where the
    robot is factored) against M(q) times CasADi's forward derivative of V along q', which differentiates through
    V's solves, plus the Christoffel matrix of M times V, at random states near each robot's start (where the
    field is not negligible: a platform's attraction decays away from its path); an arm's V against its
    definition J^-1 V_xy or M^-1 J^T (J M^-1 J^T)^-1 V_xy by numpy."""
    from modeling.controller import unpack_parameters
    from modeling.fields import field_class
    from modeling.start import start_configuration
    from modeling.variables import parameter_size, parameter_vector_default

    spec = _variant(name) if name in ("arm4c8", "spatial8_aniso", "my_arm") else load_spec(builtin_spec_path(name))
    model = robot_model(spec)
    p = ca.SX.sym("p", parameter_size(spec))
    par = unpack_parameters(spec, p)
    V, w_q = model.field_force(par)
    ref = model.M @ ca.jtimes(V, model.q, model.dq) + model.C @ V
    serial = spec.kind == "serial"
    V_xy = field_class(spec.field.kind).velocity(model.x, par) if serial else ca.SX(0)
    f = ca.Function("f", [model.q, model.dq, p], [V, w_q, ref, model.J, model.M, V_xy])
    pv = np.array(parameter_vector_default(spec))
    rng = np.random.default_rng(7)
    m = spec.nq
    q0 = np.array(start_configuration(spec)).ravel()
    for _ in range(200):
        q, dq = q0 + rng.normal(0.0, 0.1, m), rng.normal(size=m)
        V_n, w_n, ref_n, J, M, V_xy = (np.array(x) for x in f(q, dq, pv))
        scale = np.max(np.abs(ref_n))
        assert scale > 1e-6, (q, dq)  # the field is not negligible there
        assert np.max(np.abs(w_n - ref_n)) <= 1e-10 * scale, (q, dq)
        if serial:
            Y = np.linalg.solve(M, J.T)
            want = np.linalg.solve(J, V_xy) if m == 2 else Y @ np.linalg.solve(J @ Y, V_xy)
            assert np.max(np.abs(V_n - want)) <= 1e-10 * np.max(np.abs(want)), (q, dq)
