"""Sampled-data passivity: the energy books and guard of the step, and whole closed-loop runs."""
from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ALL_ROBOTS, random_states

from pvfc.modeling.pvfc_law import pvfc_terms
from pvfc.modeling.spec import SpecError
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import (
    BAD_SAMPLE_MASK,
    STATUS_ENERGY_EXCESS,
    STATUS_TENSION_CLIPPED,
    parameter_slices,
    parameter_vector_default,
)
from pvfc.runtime.run import Runner, RunOptions
from pvfc.runtime.scenario import default_scenario_path, load_scenarios, parse_scenarios


def _step(ctl, **inputs):
    return {k: np.array(v).ravel() for k, v in ctl.step(**inputs).items()}


def _with(spec, p, **values):
    p = np.array(p, dtype=float)
    sl = parameter_slices(spec)
    for name, value in values.items():
        p[sl[name]] = value
    return p


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_guard_caps_the_augmented_energy_and_never_adds_any(robot, specs, controllers):
    """On random states (many far above Ebar): E_aug <= Ebar after the guard, E_removed >= 0 is exactly what
    the flywheel lost, bit 64 exactly when the robot alone is above Ebar, finite outputs, the box kept in
    adaptive mode."""
    spec, ctl = specs[robot], controllers[robot]
    ke = ctl.model.functions()["mass"]
    rng = np.random.default_rng(88)
    sl = parameter_slices(spec)
    seen_excess = seen_cap = 0
    # speeds that put the robot's kinetic energy around Ebar, above and below (a heavy platform moves slower)
    speed = 1.0 if spec.body is None else float(np.sqrt(spec.controller.Ebar / spec.body.mass))
    for q, dq, qf, p in random_states(spec, rng, 600, speed=speed):
        p = _with(spec, p, energy_guard=1, flywheel_update=0)
        out = _step(ctl, q=q, dq=dq, qf=qf, Ef=-1.0, l_prev=np.zeros(spec.nt), T_hold=np.zeros(spec.nt),
                    h=1e-3, p=p)
        assert all(np.all(np.isfinite(v)) for v in out.values())
        status = int(out["status"][0])
        if status & BAD_SAMPLE_MASK:
            continue
        Ebar, m_f = p[sl["Ebar"]][0], p[sl["m_f"]][0]
        E_robot = 0.5 * dq @ np.array(ke(q)) @ dq
        E_before = E_robot + 0.5 * m_f * qf @ qf
        assert out["E_aug"][0] <= max(Ebar, E_robot) * (1 + 1e-12)
        assert out["E_aug"][0] <= E_before * (1 + 1e-12) + 1e-15   # the guard never adds energy
        assert out["E_removed"][0] >= 0.0
        assert out["E_removed"][0] == pytest.approx(E_before - out["E_aug"][0], rel=1e-9, abs=1e-12)
        assert bool(status & STATUS_ENERGY_EXCESS) == (E_robot > Ebar)
        if E_robot > Ebar:
            seen_excess += 1
            assert out["E_flywheel"][0] == 0.0
        elif E_before > Ebar:
            seen_cap += 1
            assert out["E_aug"][0] == pytest.approx(Ebar, rel=1e-12)
        if p[sl["gamma_mode"]][0] == 1.0 and not status & STATUS_TENSION_CLIPPED:
            T_min, T_max = p[sl["T_min"]], p[sl["T_max"]]
            assert np.all(out["T"] >= T_min - 1e-9) and np.all(out["T"] <= T_max + 1e-9)
    assert seen_excess > 10 and seen_cap > 10, (seen_excess, seen_cap)


def test_both_switches_off_is_the_papers_explicit_euler(seed_spec, seed_controller):
    """energy_guard = flywheel_update = 0: the flywheel is advanced by h tau_f / m_f from the law's own
    terms, whatever Ef and l_prev say."""
    import casadi as ca

    from pvfc.modeling.controller import unpack_parameters

    spec, ctl = seed_spec, seed_controller
    qf_s = ca.SX.sym("qf", spec.nf)
    p_s = ca.SX.sym("p", len(parameter_vector_default(spec)))
    law = pvfc_terms(ctl.model, qf_s, unpack_parameters(spec, p_s))
    terms = ca.Function("terms", [ctl.model.q, ctl.model.dq, qf_s, p_s], [law.tau_G, law.tau_R])
    rng = np.random.default_rng(5)
    checked = 0
    for q, dq, qf, p in random_states(spec, rng, 200, speed=0.3):
        p = _with(spec, p, energy_guard=0, flywheel_update=0, gamma_mode=0)
        out = _step(ctl, q=q, dq=dq, qf=qf, Ef=rng.uniform(0, 3), l_prev=rng.uniform(0, 3, spec.nt),
                    T_hold=rng.uniform(0, 5, spec.nt), h=1e-3, p=p)
        if int(out["status"][0]) & BAD_SAMPLE_MASK:
            continue
        tau_G, tau_R = (np.array(v).ravel() for v in terms(q, dq, qf, p))
        gamma, m_f, m = p[0], p[parameter_slices(spec)["m_f"]][0], spec.nq
        np.testing.assert_allclose(out["qf_next"], qf + 1e-3 * (tau_G[m:] + gamma * tau_R[m:]) / m_f,
                                   rtol=1e-13, atol=1e-15)
        assert out["E_removed"][0] == 0.0
        checked += 1
    assert checked > 50


def test_books_take_exactly_the_work_of_the_held_tensions(seed_spec, seed_controller):
    """With the guard off, the flywheel energy at the next sample is the booked one minus the work the held
    tensions did on the robot, computed here independently as the integral of T^T A(q)^T q' along the
    motion (Gauss-Legendre on a curved path), not from the cable lengths."""
    spec, ctl = seed_spec, seed_controller
    A = ctl.model.functions()["structure"]
    lengths = ctl.model.functions()["lengths"]
    rng = np.random.default_rng(11)
    nodes, weights = np.polynomial.legendre.leggauss(24)
    p0 = np.array(parameter_vector_default(spec))
    p = _with(spec, p0, energy_guard=0, flywheel_update=1)
    q0 = start_configuration(spec)
    for _ in range(20):
        q_a = q0 + rng.normal(0, 0.01, spec.nq)
        bend = rng.normal(0, 0.01, spec.nq)
        delta = rng.normal(0, 0.003, spec.nq)

        def path(s):
            return q_a + s * delta + s * (1 - s) * bend

        def dpath(s):
            return delta + (1 - 2 * s) * bend

        q_b = path(1.0)
        T = rng.uniform(0.5, 4.5, spec.nt)
        work = sum(w / 2 * (np.array(A(path((x + 1) / 2))) @ T) @ dpath((x + 1) / 2)
                   for x, w in zip(nodes, weights))
        Ef = 0.7
        out = _step(ctl, q=q_b, dq=np.zeros(spec.nq), qf=np.full(spec.nf, 0.4), Ef=Ef,
                    l_prev=np.array(lengths(q_a)).ravel(), T_hold=T, h=1e-3, p=p)
        assert int(out["status"][0]) & BAD_SAMPLE_MASK == 0
        assert out["E_flywheel"][0] == pytest.approx(Ef - work, rel=0, abs=1e-12)


# --- whole runs -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runner(seed_spec, tmp_path_factory):
    path = tmp_path_factory.getbasetemp() / "pvfc_runtime_build"
    path.mkdir(exist_ok=True)
    return Runner(seed_spec, RunOptions(build_dir=path))


@pytest.fixture(scope="module")
def scenarios(seed_spec):
    return load_scenarios(seed_spec, default_scenario_path(seed_spec, None))


def _run(runner, scenarios, name, duration):
    return runner.run(scenarios.select([name])[0].with_changes(duration=duration))


def test_guarded_run_never_exceeds_ebar_and_the_papers_law_gains_energy(runner, scenarios):
    on = _run(runner, scenarios, "seed_long", 300.0)
    off = _run(runner, scenarios, "seed_long_unguarded", 300.0)
    m = on.metrics
    assert m["passivity_margin"] <= 1e-9 and m["energy_initial"] == pytest.approx(1.0, abs=1e-12)
    assert m["tension_violations"] == 0 and m["bad_samples"] == 0
    assert m["tracking_error_rms_last_revolution"] <= 1e-4
    assert on.passed, on.verdicts
    # the same run with the paper's discrete law: about +0.1 J after 300 s
    assert off.metrics["passivity_margin"] > 0.05
    assert off.passed, off.verdicts


def test_wall_run_stays_below_its_running_minimum(runner, scenarios):
    res = _run(runner, scenarios, "seed_wall_long", 120.0)
    m = res.metrics
    assert math.isfinite(m["first_contact_time"]) and m["energy_final"] < m["energy_initial"] - 0.1
    assert m["energy_rise_after_contact"] <= 1e-6
    assert res.passed, res.verdicts


@pytest.mark.parametrize("name", ["seed_noise", "seed_encoder", "seed_delay", "seed_mismatch", "seed_actuator",
                                  "seed_realistic"])
def test_realistic_runs_do_not_gain_energy(runner, scenarios, name):
    res = _run(runner, scenarios, name, 130.0)
    assert res.passed, [v for v in res.verdicts if not v["ok"]]
    assert res.metrics["energy_growth"] <= 1e-3


def test_c_master_equals_the_python_loop_with_sensors(runner, scenarios, seed_spec):
    """The chunked C master and the Python loop, same scenario with every sensor and actuator effect:
    the same samples bit for bit (the same compiled functions in the same order)."""
    sc = scenarios.select(["seed_realistic"])[0].with_changes(duration=1.0, mismatch=None)
    streamed = runner.run(sc)
    trace = runner.simulate(sc)
    np.testing.assert_array_equal(streamed.signals["q"], trace.q)
    np.testing.assert_array_equal(streamed.signals["T"], trace.outputs["T"])
    np.testing.assert_array_equal(streamed.signals["E_flywheel"], trace.outputs["E_flywheel"])
    # and the sensors changed something: the controller saw other values than the plant had
    assert np.max(np.abs(streamed.signals["dq_meas"] - streamed.signals["dq"])) > 1e-4


def test_thinned_records_keep_the_metrics_exact(seed_spec, tmp_path_factory, scenarios):
    path = tmp_path_factory.getbasetemp() / "pvfc_runtime_build"
    sc = scenarios.select(["seed_wall"])[0].with_changes(duration=3.0)
    full = Runner(seed_spec, RunOptions(build_dir=path, chunk=700)).run(sc)
    thin = Runner(seed_spec, RunOptions(build_dir=path, record_every=7, chunk=1000)).run(sc)
    assert thin.record_every == 7
    # every 7th sample, every sample of the first 0.1 s (the gamma plot's zoom) and the final one
    kept = sorted(set(range(0, sc.n_steps + 1, 7)) | set(range(0, 101)) | {sc.n_steps})
    assert thin.signals["t"].size == len(kept)
    assert thin.signals["t"][-1] == pytest.approx(3.0)
    np.testing.assert_array_equal(thin.signals["T"], full.signals["T"][kept])
    for key, value in full.metrics.items():
        if key in ("wall_time", "real_time_factor"):
            continue
        other = thin.metrics[key]
        assert other == value or (isinstance(value, float) and math.isnan(value) and math.isnan(other)), key


def _scenario_file(body: str) -> dict:
    import tomllib

    return tomllib.loads('robot = "seed"\n' + body)


@pytest.mark.parametrize("body, message", [
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nsensing = { delay = 9 }\n', "sensing.delay"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nsensing = { sigma_q = -1.0 }\n', "sensing.sigma_q"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nsensing = { noise = 1.0 }\n', "sensing: unknown key.*noise"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nactuation = { lag = -0.1 }\n', "actuation.lag"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nplant = { mass_scale = [1.1] }\n', "plant.mass_scale"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nplant = { mass_scale = [1.1, 0.0] }\n',
     "plant.mass_scale"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nseed = -3\n', "scenario.a.seed"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nparameters = { energy_guard = 0.5 }\n',
     "energy_guard"),
    ('[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nparameters = { flywheel_update = 2 }\n',
     "flywheel_update"),
])
def test_bad_sensing_keys_are_refused_by_name(seed_spec, body, message):
    with pytest.raises(SpecError, match=message):
        parse_scenarios(_scenario_file(body), seed_spec, "x.toml")


def test_sensing_keys_reach_the_scenario(seed_spec):
    sf = parse_scenarios(_scenario_file(
        '[defaults]\nsensing = { sigma_q = 1e-5 }\n'
        '[scenario.a]\nduration = 1.0\nexpect = ["passive"]\nseed = 4\n'
        'sensing = { counts_per_rev = 4096, delay = 1 }\nactuation = { lag = 0.002 }\n'
        'plant = { mass_scale = [1.1, 0.9] }\n'), seed_spec, "x.toml")
    sc = sf.scenarios[0]
    assert (sc.sensing.sigma_q, sc.sensing.counts_per_rev, sc.sensing.delay) == (1e-5, 4096.0, 1)
    assert sc.actuation.lag == 0.002 and sc.seed == 4 and not sc.ideal_io
    plant = sc.plant_spec(seed_spec)
    assert [link.mass for link in plant.links] == pytest.approx([1.1, 0.9])
    assert [link.inertia for link in plant.links] == [link.inertia for link in seed_spec.links]


@pytest.mark.parametrize("robot", ["seed", "pointmass4", "spatial8"])
def test_a_float_controller_keeps_its_augmented_energy(robot, specs, c_libraries):
    """Single precision, the Cortex-M4 build: a 20 s closed loop (C float controller, RK4 plant in double)
    keeps E_aug at Ebar within 3e-4 relative (measured: 3.5e-5 pointmass4, 1.2e-4 spatial8). Defect: the books
    carried the energy of the rescaled flywheel velocity, which float rounding put about 3.5e-8 J low at every
    sample on the seed: in 60 s the seed lost 2.1e-3 of 1 J, pointmass4 1.4e-3 of 0.5 J, spatial8 6.9e-3 of
    3 J; 12 % an hour on the seed."""
    from pvfc.codegen.cbuild import CController
    from pvfc.modeling.plant import WALL_PARAMS, Plant
    from pvfc.modeling.robot import robot_model

    spec = specs[robot]
    c = CController(spec, c_libraries[(robot, "float")], use_float=True)
    rk4 = Plant(robot_model(spec)).rk4_step(1)
    h = float(spec.controller.period)
    q, dq = np.array(start_configuration(spec), dtype=float), np.zeros(spec.nq)
    assert c.init(q, dq) == 0
    ebar, wall = float(c.params.Ebar), np.zeros(len(WALL_PARAMS))
    worst = 0.0
    for _ in range(int(round(20.0 / h))):
        assert c.step(q, dq, h) & BAD_SAMPLE_MASK == 0
        worst = max(worst, abs(float(c.output.E_aug) - ebar))
        q_next, dq_next = rk4(q, dq, c.T, h, wall)
        q, dq = np.asarray(q_next).ravel(), np.asarray(dq_next).ravel()
    assert worst <= 3e-4 * ebar, (worst, ebar)
