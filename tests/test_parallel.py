"""Parallel robots under gravity: spec errors, gravity in the law, the energy books with gravity, the bad
sample's safe tension, the bounded refill, the design check, whole runs and the FMUs of the new kinds.

The model itself (M, C, g, A) is checked against an independent sympy derivation in
test_dynamics_parallel_sympy.py; the law's energy and interval properties for these robots run in
test_law.py and test_passivity.py (parametrised over every shipped robot)."""
from __future__ import annotations

import dataclasses
import json
import tomllib

import numpy as np
import pytest
from conftest import PARALLEL_ROBOTS, random_states

from pvfc.cli import main
from pvfc.modeling.checks import design_report, segment_distance
from pvfc.modeling.controller import Controller
from pvfc.modeling.plant import WALL_PARAMS, Plant
from pvfc.modeling.spec import SpecError, builtin_spec_path, parse_spec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import BAD_SAMPLE_MASK, STATUS_INVALID_INPUT, parameter_slices, parameter_vector_default


def _doc(robot: str) -> dict:
    return tomllib.loads(builtin_spec_path(robot).read_text(encoding="utf-8"))


def _parse(doc: dict):
    return parse_spec(doc, "test.toml")


def _step(ctl, **kw):
    out = ctl.step(**kw)
    return {k: np.array(v).ravel() for k, v in out.items()}


# ---- the spec ------------------------------------------------------------------------------------

def _edited(robot: str, edit) -> dict:
    doc = _doc(robot)
    edit(doc)
    return doc


@pytest.mark.parametrize("robot, edit, message", [
    ("pointmass4", lambda d: d["cable"][0].update(attach=[0.1, 0.0]), "cable[1]: unknown key(s) attach"),
    ("planar4", lambda d: d["cable"][2].pop("attach"), "cable[3].attach: missing required key"),
    ("spatial8", lambda d: d["body"].update(inertia=[1.0, 1.0, -1.0]), "body.inertia: must be a positive definite"),
    ("spatial8", lambda d: d["body"].update(inertia=[1.0, 1.0, 1.0, 2.0, 0.0, 0.0]), "body.inertia: must be a"),
    ("spatial8", lambda d: d.update(gravity=[0.0, -9.81]), "gravity: must have 3 entries"),
    ("planar4", lambda d: d.update(cable=d["cable"][:3]), "a planar_platform has 3 degrees of freedom"),
    ("spatial8", lambda d: d["start"].update(q=[0.3, 0.0, 2.5, 0.0, 1.45, 0.0]), "start.q: beta = q[5] = 1.45"),
    ("spatial8", lambda d: d["field"].update(orientation=[0.0, -1.5, 0.0]), "field.orientation: beta = -1.5"),
    ("spatial8", lambda d: d["field"].update(kind="ellipse"), "field.kind: an ellipse is a planar path"),
    ("spatial8", lambda d: d["field"].update(normal=[0.0, 0.0, 0.0]), "field.normal: must be a non-zero vector"),
    ("pointmass4", lambda d: d["field"].update(orientation=0.1), "field: unknown key(s) orientation"),
    ("pointmass4", lambda d: d["body"].update(inertia=0.1), "body: unknown key(s) inertia"),
    ("planar4", lambda d: d["body"].update(mass=0.0), "body.mass: must be >= 0.001"),
    ("spatial8", lambda d: d["cable"][1].update(anchor=[4.0, -3.0]), "cable[2].anchor: must have 3 entries"),
    ("spatial8", lambda d: d.update(kind="hexapod"), "kind: must be one of serial, point_mass"),
    ("spatial8", lambda d: d["controller"].update(energy_refill=-1.0), "controller.energy_refill: must be >= 0"),
    ("spatial8", lambda d: d["body"].update(inertia=[1.0, 1.0, 5.0]), "body.inertia: its principal moments"),
    ("spatial8", lambda d: d["body"].update(inertia=[1.0, 1.0, 1.0, 0.0]), "body.inertia: must be 3 numbers"),
])
def test_bad_parallel_specs_name_the_key(robot, edit, message):
    with pytest.raises(SpecError) as err:
        _parse(_edited(robot, edit))
    assert message in str(err.value)


def test_a_serial_arm_takes_gravity_in_its_plane_and_refuses_a_body():
    doc = _doc("seed")
    doc["gravity"] = [0.0, -9.81]
    spec = _parse(doc)
    assert spec.kind == "serial" and spec.has_gravity
    g = np.array(Controller(spec).model.functions()["gravity"]([0.0, 0.0])).ravel()
    # both links horizontal along x: torques m g x_com summed outward (link 1: 0.5 + 1.5 m, link 2: 1.5 m)
    assert g == pytest.approx([9.81 * (0.5 + 1.5), 9.81 * 0.5], rel=1e-12)
    doc["body"] = {"mass": 1.0}
    with pytest.raises(SpecError, match="unknown key"):
        _parse(doc)


def test_a_start_position_puts_a_platform_at_the_orientation_target():
    doc = _doc("spatial8")
    doc["start"] = {"position": [0.3, 0.0, 2.5]}
    doc["field"]["orientation"] = [0.1, -0.2, 0.3]
    q = start_configuration(_parse(doc))
    assert q == pytest.approx([0.3, 0.0, 2.5, 0.1, -0.2, 0.3])


# ---- gravity in the law ----------------------------------------------------------------------------

@pytest.mark.parametrize("robot", PARALLEL_ROBOTS)
def test_gravity_adds_exactly_its_least_squares_tension(robot, specs, controllers):
    """Fixed gamma: T with gravity minus T of the same robot without gravity is A^+ g(q) (the law's own terms
    do not depend on gravity), so A T carries the weight on top of the law's torque."""
    spec, ctl = specs[robot], controllers[robot]
    flat = Controller(dataclasses.replace(spec, gravity=tuple(0.0 for _ in spec.gravity)))
    fns = ctl.model.functions()
    rng = np.random.default_rng(11)
    checked = 0
    for q, dq, qf, p in random_states(spec, rng, 100, speed=0.3):
        p = p.copy()
        p[1] = 0.0  # fixed gamma
        p[parameter_slices(spec)["tension_distribution"]] = 0.0  # the paper's line (the null space may move T)
        kw = dict(q=q, dq=dq, qf=qf, Ef=-1.0, l_prev=np.zeros(spec.nt), T_hold=np.zeros(spec.nt), h=1e-3, p=p)
        a, b = _step(ctl, **kw), _step(flat, **kw)
        if (int(a["status"][0]) | int(b["status"][0])) & BAD_SAMPLE_MASK:
            continue
        A, g = np.array(fns["structure"](q)), np.array(fns["gravity"](q)).ravel()
        np.testing.assert_allclose(a["T"] - b["T"], np.linalg.pinv(A) @ g, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(A @ a["T"], A @ b["T"] + g, rtol=1e-9, atol=1e-9)
        checked += 1
    assert checked > 50


@pytest.mark.parametrize("robot", PARALLEL_ROBOTS)
def test_the_books_credit_gravity_and_conserve_the_augmented_energy(robot, specs, controllers):
    """Hold T over one period from a moving state (plant integrated finely): the robot's kinetic energy
    changes by the cables' work -T.dl plus gravity's -dU, and the books move exactly that out of the flywheel,
    so kinetic + flywheel energy is conserved to the integrator's accuracy."""
    spec, ctl = specs[robot], controllers[robot]
    fns = ctl.model.functions()
    rk4 = Plant(ctl.model).rk4_step(50)
    sl = parameter_slices(spec)
    p = np.array(parameter_vector_default(spec))
    p[sl["energy_guard"]], p[sl["flywheel_update"]], p[sl["energy_refill"]] = 0.0, 1.0, 0.0
    rng = np.random.default_rng(12)
    h = 0.01
    for q0, dq0, _, _ in random_states(spec, rng, 10, speed=0.3):
        T = np.array(spec.T_min) + rng.uniform(0.2, 0.8, spec.nt) * (np.array(spec.T_max) - np.array(spec.T_min))
        q1, dq1 = (np.array(v).ravel() for v in rk4(q0, dq0, T, h, np.zeros(len(WALL_PARAMS))))
        ke = [0.5 * dq @ np.array(fns["mass"](q)) @ dq for q, dq in ((q0, dq0), (q1, dq1))]
        work = -T @ (np.array(fns["lengths"](q1)).ravel() - np.array(fns["lengths"](q0)).ravel())
        dU = float(fns["potential"](q1)) - float(fns["potential"](q0))
        assert ke[1] - ke[0] == pytest.approx(work - dU, abs=1e-9 * max(1.0, abs(work)))
        Ef = 2.0 * spec.controller.Ebar
        qf = np.full(spec.nf, np.sqrt(2.0 * Ef / spec.nf))  # m_f = 1: energy Ef
        out = _step(ctl, q=q1, dq=dq1, qf=qf, Ef=Ef, l_prev=np.array(fns["lengths"](q0)).ravel(),
                    U_prev=float(fns["potential"](q0)), T_hold=T, h=1e-3, p=p)
        if int(out["status"][0]) & (BAD_SAMPLE_MASK | 64):
            continue  # 64: the cables gave the robot more than the flywheel held (emptied, not booked negative)
        assert out["E_flywheel"][0] == pytest.approx(Ef - (work - dU), rel=1e-12, abs=1e-12)
        assert ke[1] + out["E_flywheel"][0] == pytest.approx(ke[0] + Ef, abs=1e-9 * max(1.0, abs(work)))


@pytest.mark.parametrize("robot", PARALLEL_ROBOTS)
def test_a_bad_sample_holds_the_weight(robot, specs, controllers):
    """h outside [0, h_max] is refused: the safe tension is the one nearest the middle of the box that holds
    the robot against gravity (A T = g), where that lies inside the box: numpy's T0 + A^+ (g - A T0)."""
    spec, ctl = specs[robot], controllers[robot]
    fns = ctl.model.functions()
    sl = parameter_slices(spec)
    rng = np.random.default_rng(13)
    held = 0
    for q, dq, qf, p in random_states(spec, rng, 120, speed=0.3):
        out = _step(ctl, q=q, dq=dq, qf=qf, Ef=-1.0, l_prev=np.zeros(spec.nt), T_hold=np.zeros(spec.nt),
                    h=-1.0, p=p)
        assert int(out["status"][0]) & STATUS_INVALID_INPUT
        T = out["T"]
        T_min, T_max = p[sl["T_min"]], p[sl["T_max"]]
        if np.all(T > T_min + 1e-9) and np.all(T < T_max - 1e-9):
            A, g = np.array(fns["structure"](q)), np.array(fns["gravity"](q)).ravel()
            np.testing.assert_allclose(A @ T, g, rtol=1e-9, atol=1e-9)
            T0 = (T_min + T_max) / 2
            np.testing.assert_allclose(T, T0 + np.linalg.pinv(A) @ (g - A @ T0), rtol=1e-9, atol=1e-9 * np.max(T_max))
            held += 1
    assert held > 30


@pytest.mark.parametrize("robot", PARALLEL_ROBOTS)
def test_the_refill_is_bounded_and_never_passes_ebar(robot, specs, controllers):
    spec, ctl = specs[robot], controllers[robot]
    mass = ctl.model.functions()["mass"]
    sl = parameter_slices(spec)
    rng = np.random.default_rng(14)
    refilled = 0
    for q, dq, qf, p in random_states(spec, rng, 300, speed=0.3):
        p = p.copy()
        power = float(rng.choice([0.0, rng.uniform(0.0, 50.0)]))
        p[sl["energy_refill"]] = power
        qf = qf * float(rng.uniform(0.0, 1.0))
        # the budget is the time since the previous sample (h_prev), not the step about to be taken (h)
        h, h_next = float(rng.uniform(1e-4, 2e-3)), float(rng.uniform(1e-4, 2e-3))
        out = _step(ctl, q=q, dq=dq, qf=qf, Ef=-1.0, l_prev=np.zeros(spec.nt), T_hold=np.zeros(spec.nt), h=h_next,
                    h_prev=h, p=p)
        if int(out["status"][0]) & BAD_SAMPLE_MASK:
            assert out["E_added"][0] == 0.0
            continue
        Ebar, m_f = p[sl["Ebar"]][0], p[sl["m_f"]][0]
        E_before = 0.5 * dq @ np.array(mass(q)) @ dq + 0.5 * m_f * qf @ qf
        added = out["E_added"][0]
        assert 0.0 <= added <= power * h * (1 + 1e-12)
        expected = min(max(Ebar - E_before, 0.0), power * h)
        assert added == pytest.approx(expected, rel=1e-9, abs=1e-15)
        if E_before <= Ebar:
            assert out["E_aug"][0] <= Ebar * (1 + 1e-12)
            assert out["E_aug"][0] == pytest.approx(E_before + added, rel=1e-9, abs=1e-12)
        refilled += added > 0.0
    assert refilled > 30


# ---- the design check ------------------------------------------------------------------------------

@pytest.mark.parametrize("robot", PARALLEL_ROBOTS)
def test_shipped_parallel_robots_pass_their_design_check(robot, specs):
    report = design_report(specs[robot], path_samples=120, closure_samples=30)
    assert report.errors == [] and report.wrench_margin_min > 1.0 and report.margin_min > 1.0
    assert report.path_energy_max < specs[robot].controller.Ebar


def test_a_platform_too_heavy_for_its_cables_is_refused_with_where():
    doc = _doc("spatial8")
    doc["body"]["mass"] = 60.0  # 589 N of weight on cables of at most 200 N each
    report = design_report(_parse(doc), path_samples=60, closure_samples=12)
    (error,) = [e for e in report.errors if "delivers gravity" in e]
    assert "limits.T_max" in error and "leaves the box by" in error
    assert report.wrench_margin_min < 0.0


def test_planar_crossings_are_one_warning_and_spatial_near_misses_are_named():
    report = design_report(_parse(_doc("planar4")), path_samples=60, closure_samples=12)
    assert [w for w in report.warnings if "cross on the path" in w] == [
        "cable pairs 1-4, 2-3 cross on the path (numbers as in [[cable]]): in a plane they must run in separate "
        "layers, or they rub"]
    doc = _doc("spatial8")
    # cable 2 re-routed to pass 1 mm from cable 1's segment (its anchor mirrored past cable 1's line)
    doc["cable"][1]["anchor"] = [-4.0, -2.999, 1.0]
    doc["cable"][1]["attach"] = [-0.65, -0.125, 0.75]
    report = design_report(_parse(doc), path_samples=60, closure_samples=12)
    assert any("cables 1 and 2" in w and "m close" in w for w in report.warnings), report.warnings


def test_segment_distance_against_sampling():
    rng = np.random.default_rng(15)
    s = np.linspace(0.0, 1.0, 401)
    for dim in (2, 3):
        for _ in range(40):
            p0, p1, q0, q1 = rng.normal(size=(4, dim))
            a = p0 + s[:, None] * (p1 - p0)
            b = q0 + s[:, None] * (q1 - q0)
            brute = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
            d = segment_distance(p0, p1, q0, q1)
            assert d <= brute + 1e-12 and d >= brute - 2e-2 * np.linalg.norm(p1 - p0)


# ---- whole runs and FMUs ---------------------------------------------------------------------------

@pytest.mark.slow
def test_spatial_platform_tracks_its_circle_for_a_minute_under_gravity(tmp_path):
    out = tmp_path / "verify"
    rc = main(["verify", "--robot", "spatial8", "--scenario", "spatial8_track", "--out", str(out), "--no-csv"])
    assert rc == 0
    m = json.loads((out / "summary.json").read_text())["scenarios"]["spatial8_track"]
    assert m["tracking_error_rms_last_revolution"] <= 1e-3 and m["completed_revolution"]
    assert 0.0 <= m["tension_min"] and m["tension_max"] <= 200.0 and m["bad_samples"] == 0
    assert m["passivity_margin"] <= 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_fmus_of_the_spatial_platform_validate_and_hold_it_still(tmp_path, version):
    """Both FMUs of the 6-DOF robot pass fmpy's validator; the plant FMU, driven by a tension that holds the
    platform's weight (A T = g), keeps it at rest."""
    from fmpy.validation import validate_fmu
    from test_fmu import Slave, joint_names, tension_names

    from pvfc.fmu.build import build_fmu
    from pvfc.modeling.spec import load_spec

    spec = load_spec("spatial8")
    paths = {plant: build_fmu(spec, tmp_path, fmi_version=version, plant=plant) for plant in (False, True)}
    for path in paths.values():
        assert validate_fmu(str(path)) == []
    fns = Controller(spec).model.functions()
    q0 = start_configuration(spec)
    A, g = np.array(fns["structure"](q0)), np.array(fns["gravity"](q0)).ravel()
    T0 = (np.array(spec.T_min) + np.array(spec.T_max)) / 2
    T = T0 + np.linalg.pinv(A) @ (g - A @ T0)
    plant = Slave(paths[True], "plant")
    plant.start()
    for k in range(200):
        plant.set_real(dict(zip(tension_names(spec), T)))
        plant.do_step(k * 1e-3, 1e-3)
    state = np.array(plant.get_real(*joint_names(spec)))
    plant.free()
    assert np.max(np.abs(state[:6] - q0)) < 1e-9 and np.max(np.abs(state[6:])) < 1e-8


def test_workspace_map_of_a_platform_shows_the_margin_of_holding_its_weight():
    """Under gravity the map's margin is that of a tension in the box with A T = g (at rest), checked at a
    path point against a linear program written here."""
    from scipy.optimize import linprog

    from pvfc.modeling.workspace import workspace_map

    spec = _parse(_doc("planar4"))
    wm = workspace_map(spec, grid=5, path_samples=12)
    fns = Controller(spec).model.functions()
    q = np.concatenate([np.array([0.2, 0.0]), [0.0]])  # the path's first point, at the target angle
    A, g = np.array(fns["structure"](q)), np.array(fns["gravity"](q)).ravel()
    n = spec.nt
    # maximise s: A T = g, T_min + s <= T <= T_max - s
    res = linprog(np.r_[np.zeros(n), -1.0],
                  A_ub=np.block([[-np.eye(n), np.ones((n, 1))], [np.eye(n), np.ones((n, 1))]]),
                  b_ub=np.r_[-np.array(spec.T_min), np.array(spec.T_max)],
                  A_eq=np.c_[A, np.zeros(spec.nq)], b_eq=g, bounds=[(None, None)] * (n + 1))
    assert wm.path_margin[0] == pytest.approx(-res.fun, abs=1e-6)
    assert np.all(wm.path_margin > 0) and wm.path.shape[1] == 2 and wm.links.shape == (5, 2)


def test_laps_round_a_vertical_circle_are_counted_in_its_own_plane():
    """A circle with a horizontal normal projects onto a line in x, y; the laps are counted in the circle's
    plane, so one lap of samples is one revolution (and standing still is none)."""
    from pvfc.runtime.analysis import Analyzer
    from pvfc.runtime.streaming import last_revolution

    doc = _doc("spatial8")
    doc["field"]["normal"] = [1.0, 0.0, 0.0]
    doc["start"]["q"] = [0.0, 0.3, 2.5, 0.0, 0.0, 0.0]
    spec = _parse(doc)
    a = Analyzer(spec)
    p = np.array(parameter_vector_default(spec))
    s = np.linspace(0.0, 1.5 * 2 * np.pi, 1501)  # one and a half laps, clockwise seen from +x
    q = np.zeros((s.size, 6))
    q[:, 1], q[:, 2] = 0.3 * np.cos(s), 2.5 - 0.3 * np.sin(s)
    xr, yr = a.revolution_xy(p, q, q[:, 0], q[:, 1])
    mask, full = last_revolution(xr, yr, a.revolution_center(p))
    assert full and mask.sum() == pytest.approx(1001, abs=2)  # the last lap: 2/3 of the samples
    still = np.tile(q[:1], (400, 1)) + np.random.default_rng(3).normal(0.0, 1e-6, (400, 6))
    assert not last_revolution(*a.revolution_xy(p, still, still[:, 0], still[:, 1]), a.revolution_center(p))[1]


def test_a_period_too_long_for_the_held_tension_dynamics_is_refused_and_a_borderline_one_warned():
    """A platform of tiny rotational inertia on crossed cables turns away between samples faster than the law
    can follow (it diverged in verify): the design check measures h x the fastest rate of M^-1 d(A T - g)/dq
    at the law's tensions on the path."""
    doc = _doc("spatial8")
    doc["body"]["inertia"] = [1e-3, 1e-3, 1e-3]
    report = design_report(_parse(doc), path_samples=60, closure_samples=12)
    assert report.sampling > 0.5 and any("controller.period = 0.001 s is too long" in e for e in report.errors)
    doc = _doc("planar4")
    doc["body"]["inertia"] = 1e-3
    report = design_report(_parse(doc), path_samples=60, closure_samples=12)
    assert 0.05 < report.sampling < 0.5 and not report.errors
    assert any("fastest rate of the held-tension dynamics" in w for w in report.warnings)
    # the shipped robot is far from it; the rate scales with 1/sqrt(inertia), so 100x the inertia is 10x slower
    shipped = design_report(_parse(_doc("planar4")), path_samples=60, closure_samples=12).sampling
    assert shipped < 0.05


def test_a_start_out_of_the_fields_reach_is_warned():
    doc = _doc("planar4")
    doc["start"]["q"] = [0.2, 0.0, 3.0]  # 3 rad off the target angle: exp(-36) of the field is left
    report = design_report(_parse(doc), path_samples=60, closure_samples=12)
    assert any("the field is practically zero there" in w for w in report.warnings)


def test_scenario_starts_of_a_parallel_robot_are_checked_like_the_specs(tmp_path):
    from pvfc.runtime.scenario import load_scenarios

    spec = _parse(_doc("spatial8"))
    path = tmp_path / "s.toml"
    for start, message in (("q = [0.3, 0.0, 2.5, 0.0, 1.5707, 0.0]", "start.q: beta = q[5] = 1.5707"),
                           ('position = [0.3, 0.0, 2.5], elbow = "negative"', "start.elbow: elbow is the serial")):
        path.write_text(f'robot = "spatial8"\n[scenario.a]\nduration = 1.0\nstart = {{ {start} }}\n', encoding="utf-8")
        with pytest.raises(SpecError, match=message.replace("[", r"\[").replace("]", r"\]")):
            load_scenarios(spec, path)


def test_a_scenario_start_position_takes_the_scenarios_orientation_target(tmp_path):
    from pvfc.runtime.scenario import load_scenarios

    spec = _parse(_doc("spatial8"))
    path = tmp_path / "s.toml"
    path.write_text('robot = "spatial8"\n[scenario.a]\nduration = 1.0\nstart = { position = [0.3, 0.0, 2.5] }\n'
                    'parameters = { alpha_target = 0.1, gamma_target = -0.2 }\n', encoding="utf-8")
    (scenario,) = load_scenarios(spec, path).scenarios
    q, _ = scenario.initial_state(spec)
    assert q == pytest.approx([0.3, 0.0, 2.5, 0.1, 0.0, -0.2])
