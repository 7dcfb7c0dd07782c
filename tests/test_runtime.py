"""Co-simulation runtime: the master against an independent closed loop, metrics on synthetic traces
with known answers, every seed scenario at its verdict, scenario-file validation, sweep on a pool."""
from __future__ import annotations

import math
import zipfile
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from pvfc.codegen.cbuild import CController
from pvfc.modeling.plant import Plant, wall_values
from pvfc.modeling.spec import SpecError
from pvfc.runtime import metrics as mt
from pvfc.runtime import sweep as sw
from pvfc.runtime.backends import RECORD_KEYS
from pvfc.runtime.run import Runner, RunOptions
from pvfc.runtime.scenario import default_scenario_path, load_scenarios, parse_scenarios
from pvfc.runtime.verdicts import VERDICTS, evaluate


@pytest.fixture(scope="session")
def seed_scenarios(seed_spec):
    return load_scenarios(seed_spec, default_scenario_path(seed_spec, None))


@pytest.fixture(scope="session")
def seed_runner(seed_spec, runtime_build_dir):
    return Runner(seed_spec, RunOptions(build_dir=runtime_build_dir))


@pytest.fixture(scope="session")
def seed_results(seed_runner, seed_scenarios):
    """The full 10 s seed scenarios (the long ones are tests/test_passivity.py's), once per session."""
    return {s.name: seed_runner.run(s) for s in seed_scenarios.scenarios if s.duration <= 10.0}


# --- the master against a closed loop written here ---------------------------------------------

def direct_loop(spec, lib, p, q0, wall, h, steps):
    """CController + the CasADi RK4 step, in the master-loop order."""
    c = CController(spec, lib)
    c.set_parameter_vector(p)
    rk4 = Plant(robot_model(spec)).rk4_step(1)
    m = spec.nq
    q, dq = np.array(q0, dtype=float), np.zeros(m)
    c.init(q, dq)
    qs, Ts = [q.copy()], []
    for _ in range(steps):
        c.step(q, dq, h)
        Ts.append(c.T)
        qn, dqn = rk4(q, dq, c.T, h, wall)
        q, dq = np.array(qn).ravel(), np.array(dqn).ravel()
        qs.append(q.copy())
    return np.array(qs), np.array(Ts), dq


def robot_model(spec):
    from pvfc.modeling.robot import RobotModel

    return RobotModel(spec)


def test_master_equals_a_direct_c_closed_loop_through_wall_contact(seed_spec, seed_runner, seed_scenarios,
                                                                   c_libraries):
    # 3.6 s of the wall scenario: the first contact is at about 3.43 s.
    sc = seed_scenarios.select(["seed_wall"])[0].with_changes(duration=3.6)
    trace = seed_runner.simulate(sc)
    q0, _ = sc.initial_state(seed_spec)
    qs, Ts, dq_end = direct_loop(seed_spec, c_libraries[("seed", "double")], sc.parameter_vector(seed_spec),
                                 q0, sc.wall_vector(), sc.period, sc.n_steps)
    wall_potential = np.array(Plant(robot_model(seed_spec)).energy.map(qs.shape[0])(
        qs.T, np.zeros((2, qs.shape[0])), sc.wall_vector())[1]).ravel()
    assert wall_potential.max() > 1e-4  # the run does reach the wall
    assert np.max(np.abs(trace.q - qs)) < 1e-9
    assert np.max(np.abs(trace.T[:-1] - Ts)) < 1e-8
    assert np.max(np.abs(trace.dq[-1] - dq_end)) < 1e-8


def test_casadi_plant_equals_compiled_plant(seed_spec, seed_scenarios, runtime_build_dir):
    sc = seed_scenarios.select(["seed_gamma1"])[0].with_changes(duration=0.3)
    a = Runner(seed_spec, RunOptions(build_dir=runtime_build_dir)).simulate(sc)
    b = Runner(seed_spec, RunOptions(build_dir=runtime_build_dir, plant="casadi")).simulate(sc)
    assert np.max(np.abs(a.q - b.q)) < 1e-12
    assert np.max(np.abs(a.dq - b.dq)) < 1e-10


def test_fmu_backend_equals_c_backend(seed_spec, seed_scenarios, runtime_build_dir):
    pytest.importorskip("pvfc.fmu.build", reason="FMU export not available")
    sc = seed_scenarios.select(["seed_wall"])[0].with_changes(duration=0.5)
    c = Runner(seed_spec, RunOptions(build_dir=runtime_build_dir))
    f = Runner(seed_spec, RunOptions(build_dir=runtime_build_dir, backend="fmu"))
    rc, rf = c.run(sc), f.run(sc)
    assert np.max(np.abs(rc.signals["q"] - rf.signals["q"])) < 1e-12
    # every output port of the C struct reaches the FMU's outputs, with the same values
    for key in (*RECORD_KEYS, "E_stored"):
        assert np.allclose(rc.signals[key], rf.signals[key], rtol=0, atol=1e-9), key


# --- metrics on synthetic traces ----------------------------------------------------------------

def test_tension_metrics_count_samples_with_any_cable_outside():
    t = np.arange(6) * 0.1
    T = np.full((6, 3), 2.0)
    T[0, 1] = 5.5            # above at t = 0
    T[3, 0] = -0.25          # below
    T[3, 2] = 5.1            # same sample: counted once
    T[4, 2] = 5.0 + 1e-12    # round-off, not a violation
    m = mt.tension_metrics(t, T, np.zeros(3), np.full(3, 5.0))
    assert m["tension_violations"] == 2
    assert m["tension_min"] == -0.25 and m["tension_max"] == 5.5
    assert m["tension_violates_at_start"] and m["tension_excess_at_start"] == pytest.approx(0.5)
    assert m["tension_excess_max"] == pytest.approx(0.5)
    assert m["tension_first_violation_time"] == 0.0
    inside = mt.tension_metrics(t, np.full((6, 3), 2.0), np.zeros(3), np.full(3, 5.0))
    assert inside["tension_violations"] == 0 and math.isnan(inside["tension_first_violation_time"])


def test_energy_metrics_passivity_margin_is_the_largest_rise():
    t = np.arange(5.0)
    m = mt.energy_metrics(t, np.array([1.0, 1.002, 0.999, 1.0015, 0.98]))
    assert m["passivity_margin"] == pytest.approx(0.002)
    assert m["passivity_margin_time"] == 1.0
    assert (m["energy_initial"], m["energy_max"], m["energy_final"]) == (1.0, 1.002, 0.98)
    assert mt.energy_metrics(t, np.array([1.0, 0.9, 0.8, 0.7, 0.6]))["passivity_margin"] == 0.0


def test_tracking_error_over_the_last_revolution():
    # 1.5 clockwise turns in 9 s around (0.8, 0.8); distance 0.05 m for the first half turn, 0.01 m after.
    t = np.linspace(0.0, 9.0, 9001)
    phi = -2.0 * np.pi * 1.5 * t / 9.0
    d = np.where(t < 3.0, 0.05, 0.01)
    r = 0.5 + d
    x, y = 0.8 + r * np.cos(phi), 0.8 + r * np.sin(phi)
    m = mt.tracking_metrics(t, x, y, d, (0.8, 0.8))
    assert m["completed_revolution"]
    assert m["last_revolution_duration"] == pytest.approx(6.0, abs=2e-3)  # one turn = 6 s
    assert m["tracking_error_rms_last_revolution"] == pytest.approx(0.01)
    assert m["tracking_error_final"] == pytest.approx(0.01)
    assert m["tracking_error_initial"] == pytest.approx(0.05)
    short = mt.tracking_metrics(t[:3000], x[:3000], y[:3000], d[:3000], (0.8, 0.8))
    assert not short["completed_revolution"] and short["tracking_error_rms_last_revolution"] == pytest.approx(0.05)


def test_metrics_of_a_diverged_trace_are_nan_not_a_crash():
    # the end effector goes to NaN half way round: no revolution to measure, tracking NaN, NaN tensions outside
    t = np.linspace(0.0, 9.0, 901)
    phi = -2.0 * np.pi * 1.5 * t / 9.0
    x, y = 0.8 + 0.5 * np.cos(phi), 0.8 + 0.5 * np.sin(phi)
    x[700:], y[700:] = np.nan, np.nan
    mask, full = mt.last_revolution(x, y, (0.8, 0.8))
    assert not full and mask.all()
    m = mt.tracking_metrics(t, x, y, np.where(np.isfinite(x), 0.0, np.nan), (0.8, 0.8))
    assert math.isnan(m["tracking_error_final"]) and math.isnan(m["tracking_error_rms_last_revolution"])
    T = np.full((4, 2), 1.0)
    T[2, 1] = np.nan
    assert mt.tension_metrics(t[:4], T, np.zeros(2), np.full(2, 5.0))["tension_violations"] == 1
    tol = {"passivity": 2e-3, "tracking": 5e-3, "energy_drift": 1e-2}.__getitem__
    nan_metrics = dict(tracking_error_final=math.nan, completed_revolution=False, passivity_margin=math.nan,
                       energy_initial=1.0, energy_final=math.nan)
    assert not any(r["ok"] for r in evaluate(("tracks the path", "passive", "energy conserved"), nan_metrics, tol))


def test_alignment_metrics_ignore_samples_at_rest():
    cos = np.array([np.nan, 1.0 / math.sqrt(2.0), 1.0, 0.5])
    m = mt.alignment_metrics(cos, np.ones(4, dtype=bool))
    assert m["alignment_mean_last_revolution"] == pytest.approx((1 / math.sqrt(2) + 1.5) / 3)
    assert m["alignment_min_last_revolution"] == 0.5 and m["alignment_final"] == 0.5


def test_alignment_signal_is_the_cosine_of_dq_and_v(seed_results):
    sig = seed_results["seed_gamma1"].signals
    k = 1234
    dq, V = sig["dq"][k], sig["V"][k]
    assert sig["alignment"][k] == pytest.approx(dq @ V / np.linalg.norm(dq) / np.linalg.norm(V))
    assert math.isnan(sig["alignment"][0])  # at rest


def test_gamma_metrics_count_status_bits_and_box_membership():
    gamma = np.array([1.0, 2.0, 3.0])
    box = (np.array([0.0, 0.0, 0.0]), np.array([2.5, 2.5, 2.5]))
    iv = np.zeros((3, 2))
    m = mt.gamma_metrics(gamma, box, iv, iv, np.array([0, 1 | 2, 16]), 1.0)
    assert m["gamma_outside_box_samples"] == 1
    assert (m["gamma_saturated_samples"], m["tension_clipped_samples"], m["bad_samples"]) == (1, 1, 1)


def test_verdicts_on_metric_values():
    base = dict(tension_violations=0, tension_min=0.1, tension_max=4.0, energy_initial=1.0, energy_max=1.001,
                energy_final=0.995, passivity_margin=0.001, tracking_error_final=1e-4,
                tension_violates_at_start=False, tension_excess_at_start=0.0, gamma_saturated_samples=0,
                bad_samples=0, first_contact_time=math.nan, energy_rise_after_contact=0.0, energy_growth=-1e-4,
                energy_window_first_max=1.001, energy_window_last_max=1.0009, completed_revolution=True,
                tracking_error_rms_last_revolution=1e-3)
    tol = {"passivity": 2e-3, "tracking": 5e-3, "energy_drift": 1e-2, "energy_growth": 1e-3}.__getitem__
    names = tuple(VERDICTS)
    ok = {r["verdict"]: r["ok"] for r in evaluate(names, base, tol)}
    assert ok == {"tensions inside limits": True, "violates at t = 0": False, "passive": True,
                  "no energy growth": True, "gains energy": False, "tracks the path": True, "energy conserved": True,
                  "gamma adapted": False, "no bad samples": True}
    check = lambda name, **m: evaluate((name,), {**base, **m}, tol)[0]["ok"]  # noqa: E731
    # passive: no rise beyond the tolerance at any sample
    assert not check("passive", passivity_margin=0.0021)
    assert check("passive", energy_final=1.0001)  # without contact it may end where it started
    # with a wall contact: never above the running minimum after it, and an end below the start
    contact = dict(first_contact_time=3.4, energy_rise_after_contact=1e-3)
    assert check("passive", **contact)
    assert not check("passive", **{**contact, "energy_rise_after_contact": 2.1e-3})
    assert not check("passive", **{**contact, "energy_final": 1.0001})
    assert not check("no energy growth", energy_growth=1.1e-3)
    assert check("gains energy", passivity_margin=0.0021)
    assert check("gains energy", passivity_margin=math.nan)  # a diverged run gained energy without bound


def test_tensions_inside_needs_no_bad_samples_and_tracking_the_last_revolution():
    tol = {"passivity": 2e-3, "tracking": 5e-3, "energy_drift": 1e-2}.__getitem__
    base = dict(tension_violations=0, tension_min=0.0, tension_max=1.0, bad_samples=0,
                tracking_error_final=1e-4, completed_revolution=True, tracking_error_rms_last_revolution=1e-3)
    check = lambda name, **m: evaluate((name,), {**base, **m}, tol)[0]  # noqa: E731
    assert check("tensions inside limits")["ok"]
    # a bad sample's fallback tension is inside the box by construction: no evidence of the limits holding
    row = check("tensions inside limits", bad_samples=3)
    assert not row["ok"] and "3 bad samples" in row["detail"]
    # ending on the path is not enough when the last revolution strayed from it
    assert not check("tracks the path", tracking_error_rms_last_revolution=0.02)["ok"]
    # nor is ending on the path without going round it: a robot that stopped there does not track it
    row = check("tracks the path", tracking_error_rms_last_revolution=0.02, completed_revolution=False)
    assert not row["ok"] and "no full revolution" in row["detail"]


def test_all_bad_samples_do_not_count_as_tensions_inside(seed_spec, seed_runner, seed_scenarios):
    """A negative radius (refused in scenario files, built here directly) makes every sample a bad
    sample whose fallback tensions are inside the box: the verdict must still fail."""
    sc = seed_scenarios.select(["seed_gamma1"])[0].with_changes(
        duration=0.2, parameters=(("radius", -0.5),), expect=("tensions inside limits",))
    res = seed_runner.run(sc)
    assert res.metrics["tension_violations"] == 0 and res.metrics["bad_samples"] == sc.n_steps + 1
    assert not res.passed


def test_default_scenario_expects_tracking_passivity_and_no_bad_samples(seed_spec):
    (s,) = load_scenarios(seed_spec, None).scenarios
    assert s.expect == ("tensions inside limits", "passive", "tracks the path", "no bad samples")
    # two laps of the seed's circle (R = 0.5 m at 0.5 m/s: 6.28 s each) are more than the 10-s floor
    assert s.duration == pytest.approx(2 * 2 * np.pi * 0.5 / 0.5, abs=2e-3)
    assert abs(s.duration / s.period - round(s.duration / s.period)) < 1e-9


# --- the seed scenarios, 10 s each -------------------------------------------------------------

@pytest.mark.parametrize("name", ["seed_gamma1", "seed_gamma5", "seed_wall", "seed_adaptive_gamma5"])
def test_seed_scenario_reaches_its_expected_verdict(seed_results, name):
    res = seed_results[name]
    assert res.passed, res.verdicts
    assert res.signals["t"][-1] == pytest.approx(10.0)


def test_seed_numbers_of_the_issue(seed_results):
    g1, g5, wall, ad = (seed_results[n].metrics for n in
                        ("seed_gamma1", "seed_gamma5", "seed_wall", "seed_adaptive_gamma5"))
    assert g1["tension_min"] >= 0.0 and g1["tension_max"] <= 5.0
    assert g1["tracking_error_final"] < 1e-4 and g1["tracking_error_rms_last_revolution"] < 1e-3
    assert g1["alignment_mean_last_revolution"] > 0.999
    assert g5["tension_violates_at_start"]
    assert wall["tension_violations"] == 0
    assert wall["passivity_margin"] < 2e-3 and wall["energy_final"] < wall["energy_initial"]
    assert wall["energy_wall_max"] > 1e-3  # it does press into the wall
    assert ad["tension_violations"] == 0
    assert ad["gamma_used_min"] == pytest.approx(ad["gamma_box_initial"][1])  # clamped to the box at t = 0
    assert ad["gamma_used_max"] == 5.0  # and back at nominal once the box allows it


def test_gamma_intervals_nest_and_hold_the_used_gamma(seed_results):
    sig = seed_results["seed_gamma1"].signals
    ball, box = sig["gamma_ball"], np.column_stack([sig["gamma_min"], sig["gamma_max"]])
    # the inscribed ball is inside the box, so its interval is inside the box interval
    assert np.all(ball[:, 0] >= box[:, 0] - 1e-9) and np.all(ball[:, 1] <= box[:, 1] + 1e-9)
    assert np.all((sig["gamma"] >= box[:, 0]) & (sig["gamma"] <= box[:, 1]))


def test_energies_add_up(seed_results, seed_spec):
    sig = seed_results["seed_wall"].signals
    assert np.allclose(sig["E_robot"] + sig["E_flywheel"], sig["E_aug"], atol=1e-12)
    assert np.allclose(sig["E_stored"], sig["E_aug"] + sig["E_wall"], atol=1e-12)
    assert sig["E_flywheel"][0] == pytest.approx(seed_spec.controller.Ebar)  # at rest: all in the flywheel


# --- scenario files ------------------------------------------------------------------------------

def _doc(**scenario):
    base = {"parameters": {"gamma_nominal": 1.0}, "duration": 1.0, "expect": ["tensions inside limits"]}
    base.update(scenario)
    return {"robot": "seed", "scenario": {"s": base}}


@pytest.mark.parametrize("change, key", [
    ({"parameters": {"gama_nominal": 1.0}}, "scenario.s.parameters.gama_nominal"),
    ({"parameters": {"gamma_mode": "clever"}}, "scenario.s.parameters.gamma_mode"),
    ({"expect": ["tensions inside"]}, "scenario.s.expect"),
    ({"wall": {"line": [0.0, 0.0, 1.0], "k": 100.0, "d": 20.0}}, "scenario.s.wall.line"),
    ({"wall": {"line": [1.0, 1.0, 1.0], "k": 100.0}}, "scenario.s.wall.d"),
    ({"duration": 0.0105}, "scenario.s.duration"),
    ({"start": {"position": [5.0, 5.0]}}, "scenario.s.start.position"),
    ({"plant_substeps": 0}, "scenario.s.plant_substeps"),
    ({"tolerances": {"pasivity": 1e-3}}, "scenario.s.tolerances"),
    ({"colour": "red"}, "scenario.s"),
    # the spec's own range checks, on the overridden parameters
    ({"parameters": {"m_f": 0.0}}, "scenario.s.parameters.m_f"),
    ({"parameters": {"m_f": -1.0}}, "scenario.s.parameters.m_f"),
    ({"parameters": {"Ebar": 0.0}}, "scenario.s.parameters.Ebar"),
    ({"parameters": {"gamma_nominal": -1.0}}, "scenario.s.parameters.gamma_nominal"),
    ({"parameters": {"gamma_mode": 2}}, "scenario.s.parameters.gamma_mode"),
    ({"parameters": {"T_min": -0.5}}, "scenario.s.parameters.T_min"),
    ({"parameters": {"T_min": 6.0}}, "scenario.s.parameters.T_min"),  # above the spec's T_max = 5
    ({"parameters": {"T_min": 1.0, "T_max": [5.0, 5.0, 0.5, 5.0, 5.0, 5.0]}}, "scenario.s.parameters.T_max"),
    ({"parameters": {"radius": -0.5}}, "scenario.s.parameters.radius"),
    ({"parameters": {"sigma": 0.0}}, "scenario.s.parameters.sigma"),
    ({"parameters": {"speed": 0.0}}, "scenario.s.parameters.speed"),
    # sizes that would exhaust memory or make CasADi unroll for minutes
    ({"duration": 1e6}, "scenario.s.duration"),
    ({"plant_substeps": 100000}, "scenario.s.plant_substeps"),
])
def test_scenario_errors_name_the_key(seed_spec, change, key):
    with pytest.raises(SpecError, match=f"x.toml: {key.replace('.', '[.]')}"):
        parse_scenarios(_doc(**change), seed_spec, "x.toml")


def test_overrides_inside_the_ranges_are_accepted(seed_spec):
    params = {"m_f": 0.5, "Ebar": 2.0, "gamma_mode": 1, "T_min": 0.5, "T_max": [4.0] * 6, "radius": 0.4}
    sf = parse_scenarios(_doc(parameters=params, plant_substeps=1000), seed_spec, "x.toml")
    assert dict(sf.scenarios[0].parameters)["T_max"] == (4.0,) * 6


def test_scenario_file_for_another_robot_is_refused(seed_spec):
    with pytest.raises(SpecError, match="robot: this file is for robot 'arm3c8'"):
        parse_scenarios({**_doc(), "robot": "arm3c8"}, seed_spec, "x.toml")


def test_seed_scenarios_ship_the_four_of_the_issue(seed_scenarios):
    assert seed_scenarios.names()[:4] == ["seed_gamma1", "seed_gamma5", "seed_wall", "seed_adaptive_gamma5"]
    wall = seed_scenarios.select(["seed_wall"])[0]
    assert wall_values(wall.wall_vector()) == pytest.approx(
        {"wall_enabled": 1.0, "wall_nx": 1.0, "wall_ny": 1.0, "wall_nz": 0.0, "wall_offset": 1.0 / math.sqrt(2.0),
         "wall_k": 100.0, "wall_d": 20.0})
    assert all(s.duration == 10.0 for s in seed_scenarios.scenarios[:4])
    with pytest.raises(SpecError, match="no scenario 'nope'"):
        seed_scenarios.select(["nope"])
    # a repeated name runs once (summary.json has one entry per name), in the order first given
    picked = seed_scenarios.select(["seed_wall", "seed_gamma1", "seed_wall"])
    assert [s.name for s in picked] == ["seed_wall", "seed_gamma1"]


# --- sweep -----------------------------------------------------------------------------------------

def test_sweep_on_a_process_pool_equals_serial(seed_spec, seed_scenarios, seed_runner, runtime_build_dir):
    base = seed_scenarios.select([seed_scenarios.sweep.base])[0].with_changes(duration=0.4)
    seed_runner.run(base.with_changes(duration=0.01))  # libraries built before the workers start
    tasks = sw.plan(seed_spec, base, seed_scenarios.sweep, 3, 7, RunOptions(build_dir=runtime_build_dir))
    serial = sw.execute(tasks)
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = sw.execute(tasks, pool)
    assert pooled == serial
    assert len({r["seed"] for r in serial}) == 3 and len({r["gamma"] for r in serial}) == 3
    g = seed_scenarios.sweep.gamma
    assert all(g[0] <= r["gamma"] <= g[1] for r in serial)
    worst = sw.worst_cases(serial)
    top = max(serial, key=lambda r: r["metrics"]["tension_max"])
    assert worst["tension_max"] == {"value": top["metrics"]["tension_max"], "seed": top["seed"], "sense": "max"}
    # a run is reproducible from its seed alone
    again = sw.draw_scenario(seed_spec, base, seed_scenarios.sweep, serial[1]["seed"])
    assert dict(again.parameters)["gamma_nominal"] == serial[1]["gamma"]
    assert list(again.start_position) == serial[1]["start_position"]


def test_arm3c8_scenarios_reach_their_verdicts(specs, runtime_build_dir):
    spec = specs["arm3c8"]
    sf = load_scenarios(spec, default_scenario_path(spec, None))
    assert sf.names() == ["arm3c8_gamma1", "arm3c8_wall", "arm3c8_adaptive_gamma5"]
    runner = Runner(spec, RunOptions(build_dir=runtime_build_dir))
    for s in sf.scenarios:
        res = runner.run(s)
        assert res.passed, (s.name, res.verdicts)


def test_sweep_of_a_redundant_arm_draws_starts_by_inverse_kinematics(specs):
    spec = specs["arm3c8"]
    sf = load_scenarios(spec, default_scenario_path(spec, None))
    base = sf.select([sf.sweep.base])[0]
    fk = robot_model(spec).functions()["fk"]
    q0, _ = base.initial_state(spec)
    x0 = np.array(fk(q0)).ravel()
    for seed in (1, 2, 3):
        s = sw.draw_scenario(spec, base, sf.sweep, seed)
        q, _ = s.initial_state(spec)
        assert np.linalg.norm(np.array(fk(q)).ravel() - s.start_position) < 1e-9  # q puts the end effector there
        assert np.linalg.norm(np.asarray(s.start_position) - x0) <= sf.sweep.start_jitter + 1e-12
        assert np.linalg.norm(q - q0) < 0.5  # the base start's branch, not another IK solution
    with pytest.raises(SpecError, match="no admissible start"):
        sw.draw_scenario(spec, base, sf.sweep, 1, field_energy=lambda q: math.inf)


def test_fmu_of_another_robot_is_refused(specs, runtime_build_dir):
    """An arm3c8 FMU has every variable the seed needs (q1, q2, T1..T6 ...): the model must be checked."""
    pytest.importorskip("pvfc.fmu.build", reason="FMU export not available")
    from pvfc.runtime.backends import BackendError, FMUBackend
    from pvfc.runtime.build import fmu_archive
    from pvfc.runtime.fmi import FmiError

    arm_fmu = fmu_archive(specs["arm3c8"], runtime_build_dir, plant=False)
    with pytest.raises(BackendError, match="'arm3c8_pvfc'.*not the controller of robot 'seed'"):
        FMUBackend(specs["seed"], arm_fmu)
    FMUBackend(specs["arm3c8"], arm_fmu).close()  # its own robot's is accepted
    # renamed to the seed's identifier, it still has 3 joints and 8 cables
    renamed = runtime_build_dir / "renamed_arm3c8.fmu"
    with zipfile.ZipFile(arm_fmu) as src, zipfile.ZipFile(renamed, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelIdentifier="arm3c8_pvfc"', b'modelIdentifier="seed_pvfc"')
            dst.writestr(item, data)
    with pytest.raises(BackendError, match=r"q inputs 3 \(expected 2\).*T outputs 8 \(expected 6\)"):
        FMUBackend(specs["seed"], renamed)
    with pytest.raises(FmiError, match="no such FMU file"):
        FMUBackend(specs["seed"], runtime_build_dir / "missing.fmu")


def test_defaults_parameters_merge_entry_by_entry(seed_spec):
    data = {"robot": "seed",
            "defaults": {"duration": 0.1, "parameters": {"gamma_nominal": 2.0, "Ebar": 1.2},
                         "tolerances": {"passivity": 1e-3}},
            "scenario": {"a": {"parameters": {"gamma_nominal": 3.0}, "expect": ["no bad samples"]},
                         "b": {"expect": ["no bad samples"]}}}
    sf = parse_scenarios(data, seed_spec, "t.toml")
    a, b = sf.select(["a"])[0], sf.select(["b"])[0]
    assert dict(a.parameters) == {"gamma_nominal": 3.0, "Ebar": 1.2}  # Ebar kept from the defaults
    assert dict(b.parameters) == {"gamma_nominal": 2.0, "Ebar": 1.2}
    assert a.tolerance("passivity") == 1e-3


def test_default_tolerances_scale_with_ebar_and_the_path(seed_spec):
    """Energies with the run's Ebar, distances with its path's radius; the seed's scale (1 J, 0.5 m) keeps the
    old numbers, and a scenario's own entry stays as written."""
    data = {"robot": "seed",
            "scenario": {"big": {"duration": 0.1, "parameters": {"Ebar": 100.0, "radius": 0.5},
                                 "expect": ["passive"]},
                         "own": {"duration": 0.1, "parameters": {"Ebar": 100.0},
                                 "tolerances": {"passivity": 1e-6}, "expect": ["passive"]}}}
    sf = parse_scenarios(data, seed_spec, "t.toml")
    big, own = sf.select(["big"])[0], sf.select(["own"])[0]
    seed_scale = {"Ebar": 1.0, "radius": 0.5}
    assert big.tolerances_at(seed_scale) == {"passivity": 1e-6, "energy_growth": 1e-3, "tracking": 5e-3,
                                             "energy_drift": 1e-2, "orientation": 1e-2}
    large = {"Ebar": 100.0, "radius": 5.0}
    assert big.tolerances_at(large) == pytest.approx({"passivity": 1e-4, "energy_growth": 0.1, "tracking": 5e-2,
                                                      "energy_drift": 1.0, "orientation": 1e-2})  # rad: no scale
    assert own.tolerance("passivity", large) == 1e-6
    assert big.tolerance("tracking", {"radius_x": 1.0, "radius_y": 0.25}) == pytest.approx(1e-2)  # larger axis
    # a rise of 5e-5 J: round-off for a robot holding 100 J, a failure for one holding 1 J
    metrics = {"passivity_margin": 5e-5, "first_contact_time": math.nan}
    assert evaluate(("passive",), metrics, big.tolerances_at(large).__getitem__)[0]["ok"]
    assert not evaluate(("passive",), metrics, big.tolerances_at(seed_scale).__getitem__)[0]["ok"]


def test_a_run_reports_the_tolerances_at_its_own_scale(seed_spec, runtime_build_dir):
    from pvfc.runtime.outputs import scenario_entry

    data = {"robot": "seed", "scenario": {"s": {"duration": 0.01, "parameters": {"Ebar": 2.0, "radius": 0.45},
                                                "expect": ["no bad samples"]}}}
    (sc,) = parse_scenarios(data, seed_spec, "t.toml").select(["s"])
    result = Runner(seed_spec, RunOptions(build_dir=runtime_build_dir)).run(sc)
    assert result.tolerances["passivity"] == pytest.approx(2e-6)
    assert result.tolerances["tracking"] == pytest.approx(4.5e-3)
    assert scenario_entry(result)["tolerances"]["energy_drift"] == pytest.approx(2e-2)
