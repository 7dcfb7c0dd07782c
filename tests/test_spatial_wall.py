"""The plane wall of a spatial robot (a 3-D normal, the force on the platform's reference point), its
scenario syntax, the spatial8_wall scenario's verdicts and the plant FMU's pose outputs."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import casadi as ca
import numpy as np
import pytest

from pvfc.modeling.plant import Plant, wall_values, wall_vector
from pvfc.modeling.robot import robot_model
from pvfc.modeling.spec import SpecError, coordinates
from pvfc.modeling.start import start_configuration
from pvfc.runtime.scenario import parse_scenarios

K, D = 200.0, 20.0


@pytest.fixture(scope="module")
def spatial(specs):
    spec = specs["spatial8"]
    model = robot_model(spec)
    return spec, model, Plant(model)


def numpy_wall_force(normal, offset, x, xdot, k=K, d=D):
    """The wall law written out: penetration delta = offset - n.x along the unit normal n, a spring and a
    damper resisting the rate delta' = -n.x' going in, never pulling."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    delta = offset - n @ x
    if delta <= 0.0:
        return np.zeros(3), 0.0
    return max(0.0, k * delta + d * (-n @ xdot)) * n, 0.5 * k * delta * delta


def test_the_plane_walls_force_is_the_spring_damper_law_along_the_3d_normal(spatial):
    spec, model, plant = spatial
    mass = ca.Function("M", [model.q], [model.M])
    rng = np.random.default_rng(11)
    q0 = start_configuration(spec)
    touching = 0
    for _ in range(200):
        q = q0 + rng.uniform(-0.3, 0.3, spec.nq)
        dq = rng.normal(0.0, 0.5, spec.nq)
        normal = rng.normal(size=3) * rng.uniform(0.2, 5.0)  # not unit: the plant normalises it
        n = normal / np.linalg.norm(normal)
        offset = float(n @ q[:3]) + rng.uniform(-0.05, 0.05)  # the reference point near the plane, either side
        wall = wall_vector(True, tuple(normal), offset, K, D)
        ddq, f_wall, e_wall = (np.array(v).ravel() for v in plant.dynamics(q, dq, np.zeros(spec.nt), wall))
        # the task point of a platform is its reference point, the first three coordinates
        f_ref, e_ref = numpy_wall_force(normal, offset, q[:3], dq[:3])
        np.testing.assert_allclose(f_wall, f_ref, rtol=1e-12, atol=1e-12)
        assert float(e_wall[0]) == pytest.approx(e_ref, rel=1e-12, abs=1e-15)
        # the force enters the dynamics as the generalised force J^T f = (f, 0, 0, 0) on the reference point
        off = wall_vector(False, tuple(normal), offset, K, D)
        ddq_off = np.array(plant.dynamics(q, dq, np.zeros(spec.nt), off)[0]).ravel()
        generalised = np.array(mass(q)) @ (ddq - ddq_off)
        np.testing.assert_allclose(generalised, np.concatenate([f_ref, np.zeros(3)]), atol=1e-9)
        touching += bool(np.any(f_ref != 0.0))
    assert 40 < touching < 160  # both sides of the plane were sampled


def test_the_damper_resists_the_penetration_rate_and_never_pulls(spatial):
    spec, _, plant = spatial
    normal = (0.3, -0.5, 1.0)
    n = np.array(normal) / np.linalg.norm(normal)
    q = start_configuration(spec)
    offset = float(n @ q[:3]) + 0.01  # 1 cm in
    wall = wall_vector(True, normal, offset, K, D)

    def force(rate_in: float) -> np.ndarray:
        dq = np.zeros(spec.nq)
        dq[:3] = -rate_in * n  # delta' = -n.x' = rate_in
        return np.array(plant.dynamics(q, dq, np.zeros(spec.nt), wall)[1]).ravel()

    going_in, at_rest, coming_out = force(0.05), force(0.0), force(-0.05)
    assert np.linalg.norm(at_rest) == pytest.approx(K * 0.01)
    assert going_in @ n == pytest.approx(K * 0.01 + D * 0.05) and coming_out @ n == pytest.approx(K * 0.01 - D * 0.05)
    assert np.linalg.norm(np.cross(going_in, n)) < 1e-12  # along the normal, z included
    assert np.all(force(-1.0) == 0.0)  # leaving fast: the damper would pull, the wall lets go instead


def _energy_run(spec, model, plant, wall, seconds=1.5, h=1e-3):
    """Stored energy (kinetic + gravity's potential + the wall's) along an RK4 run with no cable tension."""
    step = plant.rk4_step(2)
    potential = model.functions()["potential"]
    q, dq = start_configuration(spec), np.zeros(spec.nq)
    q[3:] = (0.05, -0.04, 0.1)  # a little tilted: the contact also turns the platform
    out = []
    for _ in range(int(round(seconds / h))):
        e_robot, e_wall = (float(v) for v in plant.energy(q, dq, wall))
        out.append(e_robot + e_wall + float(potential(q)))
        q, dq = (np.array(v).ravel() for v in step(q, dq, np.zeros(spec.nt), h, wall))
    return np.array(out)


def test_a_falling_platform_on_a_tilted_plane_never_gains_energy(spatial):
    """No tension: the platform falls onto a tilted plane under it and slides off; the damper removes energy
    at every contact and nothing adds any (gravity's potential counted)."""
    spec, model, plant = spatial
    normal = (0.3, -0.2, 1.0)  # free space above the plane
    point = np.array(start_configuration(spec)[:3]) - (0.0, 0.0, 0.05)
    offset = float(np.array(normal) @ point / np.linalg.norm(normal))
    E = _energy_run(spec, model, plant, wall_vector(True, normal, offset, 2000.0, 40.0))
    assert np.max(np.diff(E)) < 1e-6 * abs(E[0])  # RK4 round-off at the contact's kinks, no gain
    assert E[-1] < E[0] - 0.5  # the damper took a good part of the fall's energy
    # the check can fail: the damper with the wrong sign (pushing out on the way in) gains energy
    E_bad = _energy_run(spec, model, plant, wall_vector(True, normal, offset, 2000.0, -40.0))
    assert np.max(np.diff(E_bad)) > 1e-3


SCENARIO_DOC = {"robot": "", "defaults": {"duration": 1.0}}


def _parse(spec, wall):
    doc = {**SCENARIO_DOC, "robot": spec.name, "scenario": {"s": {"wall": wall, "expect": []}}}
    return parse_scenarios(doc, spec, "x.toml").scenarios[0]


def test_the_scenario_plane_is_placed_by_a_point_or_an_offset(spatial):
    spec = spatial[0]
    by_point = _parse(spec, {"normal": [1.0, 0.4, 0.6], "point": [-0.26, 0.0, 2.5], "k": K, "d": D})
    n = np.array([1.0, 0.4, 0.6])
    w = wall_values(by_point.wall_vector())
    assert (w["wall_nx"], w["wall_ny"], w["wall_nz"], w["wall_enabled"]) == (1.0, 0.4, 0.6, 1.0)
    assert w["wall_offset"] == pytest.approx(n @ [-0.26, 0.0, 2.5] / np.linalg.norm(n), rel=1e-15)
    by_offset = _parse(spec, {"normal": [0.0, 0.0, 2.0], "offset": 2.4, "k": K, "d": D})
    assert wall_values(by_offset.wall_vector())["wall_offset"] == 2.4
    # a line on a spatial robot: the vertical plane a x + b y = c, as before the plane existed
    line = wall_values(_parse(spec, {"line": [1.0, 1.0, 1.0], "k": K, "d": D}).wall_vector())
    assert (line["wall_nz"], line["wall_offset"]) == (0.0, pytest.approx(1.0 / math.sqrt(2.0)))


@pytest.mark.parametrize(("robot", "wall", "message"), [
    ("seed", {"normal": [1.0, 1.0, 0.5], "point": [0.5, 0.5], "k": K, "d": D},
     r"scenario\.s\.wall\.normal: robot 'seed' is planar, its wall a line in x-y: nz must be 0, "
     r"got \[1\.0, 1\.0, 0\.5\]"),
    ("planar4", {"normal": [0.0, 1.0, 1.0], "offset": 0.0, "k": K, "d": D}, r"wall\.normal: .*nz must be 0"),
    ("spatial8", {"normal": [0.0, 0.0, 0.0], "point": [0.0, 0.0, 2.5], "k": K, "d": D},
     r"scenario\.s\.wall\.normal: must be a nonzero vector, got \[0\.0, 0\.0, 0\.0\]"),
    ("seed", {"normal": [0.0, 0.0], "offset": 1.0, "k": K, "d": D}, r"wall\.normal: must be a nonzero vector"),
    ("spatial8", {"normal": [1.0, 0.0], "offset": 1.0, "k": K, "d": D},
     r"wall\.normal: must have 3 entries \(nx, ny, nz\), got 2"),
    ("spatial8", {"normal": [1.0, 0.0, 0.0], "point": [0.0, 2.5], "k": K, "d": D}, r"wall\.point: must have 3 entries"),
    ("spatial8", {"normal": [1.0, 0.0, 0.0], "k": K, "d": D},
     r"scenario\.s\.wall: with normal, give exactly one of point"),
    ("spatial8", {"normal": [1.0, 0.0, 0.0], "offset": 0.0, "point": [0.0, 0.0, 0.0], "k": K, "d": D},
     r"wall: with normal, give exactly one of point"),
    ("spatial8", {"line": [1.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "k": K, "d": D}, r"wall: give either line"),
    ("seed", {"line": [1.0, 1.0, 1.0], "point": [0.0, 0.0], "k": K, "d": D}, r"wall\.point: belongs with normal"),
    ("seed", {"line": [0.0, 0.0, 1.0], "k": K, "d": D}, r"wall\.line: a x \+ b y = c needs"),
])
def test_a_wall_that_cannot_be_is_refused_naming_the_key(robot, wall, message, specs):
    with pytest.raises(SpecError, match=message):
        _parse(specs[robot], wall)


def test_a_planar_robots_wall_is_the_same_line_with_a_zero_nz(specs):
    spec = specs["seed"]
    line = _parse(spec, {"line": [1.0, 1.0, 1.0], "k": 100.0, "d": 20.0}).wall_vector()
    normal = _parse(spec, {"normal": [1.0, 1.0, 0.0], "point": [0.5, 0.5], "k": 100.0, "d": 20.0}).wall_vector()
    np.testing.assert_allclose(normal, line, rtol=1e-15)
    assert wall_values(line)["wall_nz"] == 0.0
    # a planar plant reads (nx, ny) only: its dynamics do not depend on wall_nz
    plant = Plant(robot_model(spec))
    q, dq = np.array([0.3, 1.2]), np.array([-0.4, 0.2])
    tilted = line.copy()
    tilted[list(wall_values(line)).index("wall_nz")] = 5.0
    on = [np.array(v) for v in plant.dynamics(q, dq, np.ones(spec.nt), line)]
    assert all(np.array_equal(a, np.array(b)) for a, b in zip(on, plant.dynamics(q, dq, np.ones(spec.nt), tilted)))


def test_the_spatial_plant_fmu_outputs_the_pose_with_units_and_a_plane_wall(spatial, specs):
    from pvfc.fmu.render import render_fmu

    spec = spatial[0]
    md = ET.fromstring(render_fmu(spec, 2, plant=True)["modelDescription.xml"])
    by_name = {v.get("name"): v for v in md.iter("ScalarVariable")}
    outputs = [v.get("name") for v in md.iter("ScalarVariable") if v.get("causality") == "output"]
    assert outputs[:2 * spec.nq] == [f"q{i}" for i in range(1, 7)] + [f"dq{i}" for i in range(1, 7)]
    assert outputs[2 * spec.nq:] == ["x", "y", "z", "E_robot", "E_wall"]
    for name in ("x", "y", "z"):
        assert by_name[name].find("Real").get("unit") == "m", name
    for i, (text, unit) in enumerate(coordinates(spec), start=1):  # the pose: x, y, z, then the Euler angles
        assert by_name[f"q{i}"].find("Real").get("unit") == unit
        assert text in by_name[f"q{i}"].get("description")
    assert [coordinates(spec)[i][1] for i in range(3, 6)] == ["rad"] * 3
    assert "XYZ Euler angle alpha" in by_name["q4"].get("description")
    assert by_name["wall_nz"].get("causality") == "parameter" and by_name["wall_nz"].find("Real").get("start") == "0.0"
    seed_md = render_fmu(specs["seed"], 2, plant=True)["modelDescription.xml"]
    assert 'name="wall_nz"' not in seed_md and 'name="z"' not in seed_md  # a planar robot's FMU has neither


@pytest.mark.slow
def test_the_spatial_plant_fmu_validates_and_follows_the_plant_with_the_plane(spatial, tmp_path):
    """The built plant FMU (fmpy's validator) against the CasADi RK4 step, the wall a tilted plane."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    from pvfc.fmu.build import build_fmu

    spec, model, plant = spatial
    path = build_fmu(spec, tmp_path, fmi_version=2, plant=True)
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        assert b'name="wall_nz"' in z.read("modelDescription.xml")
    normal, q0 = (0.6, 0.2, 1.0), start_configuration(spec)
    n = np.array(normal) / np.linalg.norm(normal)
    offset = float(n @ q0[:3]) - 0.02  # 2 cm below: the platform, untensioned, falls into the plane
    h, steps = 1e-3, 400
    start = {"wall_enabled": True, "wall_nx": normal[0], "wall_ny": normal[1], "wall_nz": normal[2],
             "wall_offset": offset, "k_e": 2000.0, "d_e": 40.0}
    res = simulate_fmu(str(path), start_values=start, stop_time=steps * h, step_size=h, output_interval=h,
                       output=["x", "y", "z", "q4", "q5", "q6", "E_wall"])
    wall = wall_vector(True, normal, offset, 2000.0, 40.0)
    step = plant.rk4_step(1)
    q, dq = q0.copy(), np.zeros(spec.nq)
    for _ in range(steps):
        q, dq = (np.array(v).ravel() for v in step(q, dq, np.zeros(spec.nt), h, wall))
    last = res[-1]
    np.testing.assert_allclose([last["x"], last["y"], last["z"], last["q4"], last["q5"], last["q6"]], q, atol=1e-9)
    assert float(np.max(res["E_wall"])) > 0.0  # it did touch the plane


@pytest.mark.slow
def test_the_spatial_wall_scenario_reaches_its_verdicts(specs, tmp_path_factory):
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    spec = specs["spatial8"]
    sc = load_scenarios(spec, default_scenario_path(spec, "spatial8")).select(["spatial8_wall"])[0]
    assert sc.wall is not None and len(sc.wall.normal) == 3 and sc.wall.normal[2] != 0.0
    res = Runner(spec, RunOptions(build_dir=tmp_path_factory.mktemp("spatial_wall"))).run(sc)
    assert [v["verdict"] for v in res.verdicts if v["ok"]] == list(sc.expect), res.verdicts
    m = res.metrics
    assert 0.0 < m["first_contact_time"] < sc.duration and m["energy_wall_max"] > 1e-3  # it does touch
    assert m["energy_final"] < m["energy_initial"]
    assert "z" in res.signals and np.allclose(res.signals["z"], res.signals["q"][:, 2])
