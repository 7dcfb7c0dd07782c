"""The controller and plant FMUs (FMI 2.0 and 3.0 Co-Simulation) through fmpy.

References are independent of the FMI layer: the generated C controller called directly
(CController, ctypes) and the CasADi plant (Plant.rk4_step) evaluated in-process.
FMUs are built once per module, in a temporary folder.
"""
from __future__ import annotations

import ctypes
import dataclasses
import itertools
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.build import build_platform_binary
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from pvfc.codegen.cbuild import CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.fmu.build import FmuBuildOptions, build_fmu, fmu_filename
from pvfc.fmu.render import instantiation_token, render_fmu
from pvfc.modeling.plant import Plant, wall_vector
from pvfc.modeling.robot import RobotModel
from pvfc.modeling.spec import load_spec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import STATUS_INVALID_INPUT, STATUS_LIMITS_VIOLATED

OK, WARNING, ERROR = 0, 1, 3
SEED_WALL = list(wall_vector(True, (1.0, 1.0), 1.0 / math.sqrt(2.0), 100.0, 20.0))
NO_WALL = list(wall_vector(False, (1.0, 1.0), 1.0 / math.sqrt(2.0), 100.0, 20.0))
CLOSED_LOOP_STEPS = 2000  # 2 s of the seed scenario at h = 1 ms


# ---- fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def spec():
    return load_spec("seed")


@pytest.fixture(scope="module")
def fmus(seed_fmus):
    return seed_fmus  # built once for both FMU modules (conftest)


@pytest.fixture(scope="module")
def c_library(c_libraries):
    return c_libraries[("seed", "double")]  # built once per session (conftest)


@pytest.fixture(scope="module")
def rk4(spec):
    return Plant(RobotModel(spec)).rk4_step(1)


# ---- a thin FMI 2 / FMI 3 wrapper with a log recorder -----------------------------------------

# fmpy's FMI 2 logger proxy (which formats the variadic arguments) keeps ONE global target: the logger
# of the last addLoggerProxy call receives every instance's messages, and a collected Python callback
# would be called after it is freed. So one module-lifetime logger dispatches by instance name.
_MESSAGES: dict[str, list[tuple[int, str, str]]] = {}


def _dispatch(env, instance, status, category, message):
    name = instance.decode() if instance else "?"
    _MESSAGES.setdefault(name, []).append((status, category.decode(), message.decode()))


_LOGGER2 = fmi2CallbackLoggerTYPE(_dispatch)
_COUNT = itertools.count()


class Slave:
    """One instance of an FMU through fmpy, with the same calls for FMI 2 and 3."""

    def __init__(self, path: Path, name: str = "inst", logging_on: bool = True, unzipdir: str | None = None):
        self.md = read_model_description(str(path))
        self.version = 2 if self.md.fmiVersion == "2.0" else 3
        self.dir = unzipdir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        name = f"{name}#{next(_COUNT)}"  # unique, so the dispatcher finds this instance's messages
        self.messages: list[tuple[int, str, str]] = _MESSAGES.setdefault(name, [])
        cls = FMU2Slave if self.version == 2 else FMU3Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if self.version == 2:
            from fmpy.logging import addLoggerProxy

            cb = fmi2CallbackFunctions()
            cb.logger = _LOGGER2
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(ctypes.byref(cb))
            self._callbacks = cb
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        else:
            def log3(env, status, category, message):
                self.messages.append((status, category.decode(), message.decode()))

            self.fmu.instantiate(loggingOn=logging_on, logMessage=log3)

    def vrs(self, *names):
        return [self.vr[n] for n in names]

    def start(self, reals: dict[str, float] | None = None, ints: dict[str, int] | None = None):
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        if reals:
            self.set_real(reals)
        if ints:
            self.set_int(ints)
        self.fmu.exitInitializationMode()

    def set_real(self, values: dict[str, float]):
        f = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        f(self.vrs(*values), list(values.values()))

    def get_real(self, *names) -> np.ndarray:
        f = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        return np.array(f(self.vrs(*names)))

    def _int_functions(self, names):
        """FMI 2: Integer and Enumeration through the Integer functions; FMI 3: Int32, or Int64 for Enumeration."""
        if self.version == 2:
            return self.fmu.setInteger, self.fmu.getInteger
        types = {v.name: v.type for v in self.md.modelVariables}
        if all(types[n] == "Enumeration" for n in names):
            return self.fmu.setInt64, self.fmu.getInt64
        return self.fmu.setInt32, self.fmu.getInt32

    def set_int(self, values: dict[str, int]):
        f = self._int_functions(list(values))[0]
        f(self.vrs(*values), list(values.values()))

    def get_int(self, *names) -> list[int]:
        f = self._int_functions(names)[1]
        return list(f(self.vrs(*names)))

    def do_step(self, t: float, h: float):
        self.fmu.doStep(t, h)

    def status_of(self, call) -> int:
        """Status code of a call (fmpy raises above Warning)."""
        try:
            res = call()
        except FMICallException as exc:
            return exc.status
        return res if isinstance(res, int) else OK

    def free(self):
        self.fmu.freeInstance()


def joint_names(spec):
    m = spec.nq
    return [f"q{i + 1}" for i in range(m)] + [f"dq{i + 1}" for i in range(m)]


def tension_names(spec):
    return [f"T{i + 1}" for i in range(spec.nt)]


def c_reference(spec, library, rk4, steps, gamma=1.0, wall=NO_WALL):
    """Closed loop with the generated C controller called directly and the CasADi plant."""
    h = spec.controller.period
    c = CController(spec, library)
    c.params.gamma_nominal = gamma
    q, dq = start_configuration(spec), np.zeros(spec.nq)
    c.init(q, dq)
    tensions, statuses = [], []
    for _ in range(steps):
        statuses.append(c.step(q, dq, h))
        tensions.append(c.T)
        qn, dqn = rk4(q, dq, c.T, h, wall)
        q, dq = np.array(qn).ravel(), np.array(dqn).ravel()
    return np.array(tensions), np.array(statuses)


def fmu_closed_loop(spec, ctl: Slave, steps, rk4=None, plant: Slave | None = None, gamma=1.0, wall=NO_WALL):
    """The master-loop order: set q, dq at t, read T, step the plant, step the controller."""
    h = spec.controller.period
    q, dq = start_configuration(spec), np.zeros(spec.nq)
    ctl.start(reals={"gamma_nominal": gamma, **dict(zip(joint_names(spec), [*q, *dq]))})
    if plant is not None:
        plant.start()
        state = plant.get_real(*joint_names(spec))
        q, dq = state[:spec.nq], state[spec.nq:]
    tensions, statuses, t = [], [], 0.0
    for _ in range(steps):
        ctl.set_real(dict(zip(joint_names(spec), [*q, *dq])))
        T = ctl.get_real(*tension_names(spec))
        tensions.append(T)
        statuses.append(ctl.get_int("status")[0])
        if plant is None:
            qn, dqn = rk4(q, dq, T, h, wall)
            q, dq = np.array(qn).ravel(), np.array(dqn).ravel()
        else:
            plant.set_real(dict(zip(tension_names(spec), T)))
            plant.do_step(t, h)
            state = plant.get_real(*joint_names(spec))
            q, dq = state[:spec.nq], state[spec.nq:]
        ctl.do_step(t, h)
        t += h
    return np.array(tensions), np.array(statuses)


# ---- validation and the model description ---------------------------------------------------

@pytest.mark.parametrize("plant", [False, True], ids=["controller", "plant"])
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validation_reports_no_problem(fmus, plant, version):
    path = fmus[(plant, version)]
    assert validate_fmu(str(path)) == []
    names = zipfile.ZipFile(path).namelist()
    platform = "linux64" if version == 2 else "x86_64-linux"
    assert any(n.startswith(f"binaries/{platform}/") and n.endswith(".so") for n in names)
    assert "sources/pvfc_fmu.c" in names
    assert ("sources/buildDescription.xml" in names) == (version == 3)
    # The FMI headers are not shipped: every importer brings its own.
    assert not any(n.endswith(("fmi2Functions.h", "fmi3Functions.h")) for n in names)


@pytest.mark.parametrize("version", [2, 3])
def test_controller_variables_as_design_section_7(spec, fmus, version):
    md = read_model_description(str(fmus[(False, version)]))
    by_name = {v.name: v for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    params = [v.name for v in md.modelVariables if v.causality == "parameter"]
    assert inputs == ["q1", "q2", "dq1", "dq2"]
    # the output ports of modeling.interface, one scalar per entry, in the table's order
    assert outputs == ["T1", "T2", "T3", "T4", "T5", "T6", "tau1", "tau2", "gamma", "gamma_min", "gamma_max",
                       "gamma_paper_lo", "gamma_paper_hi", "gamma_ball_lo", "gamma_ball_hi", "E_aug", "E_field",
                       "E_flywheel", "E_removed", "E_added", "status",
                       *[f"T_a{i}" for i in range(1, 7)], *[f"T_b{i}" for i in range(1, 7)]]
    # T_min / T_max: the broadcast scalars, always; the per-cable limits after the other parameters
    assert params == ["gamma_nominal", "gamma_mode", "Ebar", "m_f", "T_min", "T_max", "energy_guard",
                      "flywheel_update", "energy_refill", "h_max", "tension_distribution", "center_x", "center_y",
                      "radius", "sigma", "speed",
                      *[f"T_min{i}" for i in range(1, 7)], *[f"T_max{i}" for i in range(1, 7)]]
    assert by_name["energy_guard"].start in ("1", 1) and by_name["flywheel_update"].start in ("1", 1)
    units = {n: by_name[n].unit for n in ("q1", "dq1", "T1", "tau1", "E_aug", "Ebar", "m_f", "radius")}
    assert units == {"q1": "rad", "dq1": "rad/s", "T1": "N", "tau1": "N.m", "E_aug": "J", "Ebar": "J",
                     "m_f": "kg", "radius": "m"}
    integer = "Integer" if version == 2 else "Int32"
    assert by_name["status"].type == integer
    assert {by_name[n].type for n in ("gamma_mode", "energy_guard", "flywheel_update", "tension_distribution")} == {
        "Enumeration"}
    assert by_name["Ebar"].variability == "fixed" and by_name["gamma_nominal"].variability == "tunable"
    q0 = start_configuration(spec)
    assert float(by_name["q1"].start) == pytest.approx(q0[0], abs=1e-15)
    # Direct feedthrough: every output depends on exactly the four inputs.
    input_vars = {by_name[n] for n in inputs}
    for unknown in md.outputs:
        assert set(unknown.dependencies) == input_vars, unknown.variable.name
    assert md.guid == instantiation_token(spec, plant=False)


@pytest.mark.parametrize("version", [2, 3])
def test_plant_variables_and_structure(fmus, version):
    md = read_model_description(str(fmus[(True, version)]))
    by_name = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [f"T{i}" for i in range(1, 7)]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == [
        "q1", "q2", "dq1", "dq2", "x", "y", "E_robot", "E_wall"]
    assert by_name["wall_enabled"].type == "Boolean" and by_name["wall_enabled"].start in ("false", False)
    assert float(by_name["k_e"].start) == 100.0 and float(by_name["d_e"].start) == 20.0
    for unknown in md.outputs:
        assert unknown.dependencies == []  # no direct feedthrough from the tensions


def test_rendering_is_deterministic_and_token_follows_content(spec):
    assert render_fmu(spec, 3) == render_fmu(spec, 3)
    other = dataclasses.replace(spec, T_max=tuple(6.0 for _ in spec.T_max))
    assert instantiation_token(other, False) != instantiation_token(spec, False)
    assert instantiation_token(spec, True) != instantiation_token(spec, False)
    assert instantiation_token(spec, False) == instantiation_token(load_spec("seed"), False)


# ---- closed loop against the directly called C controller -------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_closed_loop_reproduces_c_controller(spec, fmus, c_library, rk4, version):
    T_ref, st_ref = c_reference(spec, c_library, rk4, CLOSED_LOOP_STEPS)
    ctl = Slave(fmus[(False, version)], "controller")
    T_fmu, st_fmu = fmu_closed_loop(spec, ctl, CLOSED_LOOP_STEPS, rk4=rk4)
    ctl.free()
    err = float(np.max(np.abs(T_fmu - T_ref)))
    print(f"FMI {version}: max |T_fmu - T_c| over {CLOSED_LOOP_STEPS} steps = {err:.3e}")
    assert err <= 1e-12
    assert np.array_equal(st_fmu, st_ref)


def test_closed_loop_with_plant_fmu_and_tension_limits(spec, fmus, c_library, rk4):
    """Controller FMU + plant FMU, 10 s: gamma = 1 keeps [0, 5] N; gamma = 5 violates at t = 0."""
    steps = int(round(10.0 / spec.controller.period))
    ctl, plant = Slave(fmus[(False, 2)], "controller"), Slave(fmus[(True, 2)], "plant")
    T1, st1 = fmu_closed_loop(spec, ctl, steps, plant=plant, gamma=1.0)
    ctl.free()
    plant.free()
    print(f"gamma = 1, FMU + plant FMU, 10 s: T in [{T1.min():.4f}, {T1.max():.4f}] N")
    assert T1.min() >= 0.0 and T1.max() <= 5.0
    assert not np.any(st1 & STATUS_LIMITS_VIOLATED)
    # Same loop with the directly called C controller driving the CasADi plant.
    T_ref, _ = c_reference(spec, c_library, rk4, steps)
    print(f"gamma = 1: max |T_fmu+plantfmu - T_c+casadi| = {np.max(np.abs(T1 - T_ref)):.3e}")
    assert np.max(np.abs(T1 - T_ref)) < 1e-6

    ctl, plant = Slave(fmus[(False, 3)], "controller"), Slave(fmus[(True, 3)], "plant")
    T5, st5 = fmu_closed_loop(spec, ctl, 5, plant=plant, gamma=5.0)
    ctl.free()
    plant.free()
    print(f"gamma = 5, t = 0: T in [{T5[0].min():.4f}, {T5[0].max():.4f}] N, status {st5[0]}")
    assert T5[0].min() < 0.0 or T5[0].max() > 5.0
    assert st5[0] & STATUS_LIMITS_VIOLATED


@pytest.mark.parametrize("version", [2, 3])
def test_plant_fmu_matches_casadi_rk4(spec, fmus, rk4, version):
    plant = Slave(fmus[(True, version)], "plant")
    # the seed wall x + y = 1 (the FMU's default wall is tangent to the task path instead)
    plant.start(reals={"wall_nx": 1.0, "wall_ny": 1.0, "wall_offset": 1.0 / math.sqrt(2.0), "k_e": 100.0})
    plant.fmu.setBoolean([plant.vr["wall_enabled"]], [True])  # tunable: settable in step mode
    h = spec.controller.period
    rng = np.random.default_rng(1)
    q, dq = start_configuration(spec), np.zeros(spec.nq)
    energy = Plant(RobotModel(spec)).energy
    fk = RobotModel(spec).functions()["fk"]
    t = 0.0
    for _ in range(300):
        T = rng.uniform(0.0, 5.0, spec.nt)
        plant.set_real(dict(zip(tension_names(spec), T)))
        plant.do_step(t, h)
        t += h
        qn, dqn = rk4(q, dq, T, h, SEED_WALL)
        q, dq = np.array(qn).ravel(), np.array(dqn).ravel()
    out = plant.get_real("q1", "q2", "dq1", "dq2", "x", "y", "E_robot", "E_wall")
    e_robot, e_wall = (float(e) for e in energy(q, dq, SEED_WALL))
    ref = np.concatenate([q, dq, np.array(fk(q)).ravel(), [e_robot, e_wall]])
    plant.free()
    assert np.max(np.abs(out - ref)) < 1e-10


# ---- rebuilding from the sources ------------------------------------------------------------

@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy.build needs cmake (.ci/run installs it)")
@pytest.mark.parametrize("plant", [False, True], ids=["controller", "plant"])
@pytest.mark.parametrize("version", [2, 3])
def test_source_only_fmu_rebuilds_with_fmpy(spec, fmus, tmp_path, plant, version):
    src_fmu = build_fmu(spec, tmp_path / "src", fmi_version=version, plant=plant,
                        options=FmuBuildOptions(with_binary=False))
    names = zipfile.ZipFile(src_fmu).namelist()
    assert not any(n.startswith("binaries/") for n in names)
    assert validate_fmu(str(src_fmu)) == []
    unzipdir = tmp_path / "unzipped"
    extract(str(src_fmu), str(unzipdir))
    build_platform_binary(str(unzipdir), build_dir=None)
    rebuilt = Slave(src_fmu, "rebuilt", unzipdir=str(unzipdir))
    packaged = Slave(fmus[(plant, version)], "packaged")
    if plant:
        names_in, names_out = tension_names(spec), ["q1", "q2", "dq1", "dq2", "x", "y", "E_robot"]
        values = {n: 1.0 + 0.5 * i for i, n in enumerate(names_in)}
    else:
        names_in, names_out = joint_names(spec), tension_names(spec) + ["E_aug", "gamma_min", "gamma_max"]
        values = dict(zip(names_in, [*start_configuration(spec), 0.1, -0.2]))
    results = []
    for s in (rebuilt, packaged):
        s.start()
        outs = []
        for k in range(50):
            s.set_real(values)
            outs.append(s.get_real(*names_out))
            s.do_step(k * 1e-3, 1e-3)
        results.append(np.array(outs))
        s.free()
    assert np.max(np.abs(results[0] - results[1])) <= 1e-12


def test_packaging_is_reproducible(spec, tmp_path):
    a = build_fmu(spec, tmp_path / "a", 2, options=FmuBuildOptions(with_binary=False))
    b = build_fmu(spec, tmp_path / "b", 2, options=FmuBuildOptions(with_binary=False))
    assert a.name == fmu_filename(spec, 2) == "seed_fmi2.fmu"
    assert a.read_bytes() == b.read_bytes()


# ---- instances, FMU state, reset ------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_two_instances_do_not_interfere(spec, fmus, rk4, version):
    """Two instances stepped alternately with different gamma each match a solo run."""
    h = spec.controller.period
    steps = 300

    def solo(gamma):
        s = Slave(fmus[(False, version)], f"solo{gamma}")
        T, _ = fmu_closed_loop(spec, s, steps, rk4=rk4, gamma=gamma)
        s.free()
        return T

    ref = {g: solo(g) for g in (1.0, 2.5)}
    pair = {g: Slave(fmus[(False, version)], f"pair{g}") for g in (1.0, 2.5)}
    state = {}
    for g, s in pair.items():
        q = start_configuration(spec)
        s.start(reals={"gamma_nominal": g, **dict(zip(joint_names(spec), [*q, 0.0, 0.0]))})
        state[g] = (q, np.zeros(spec.nq))
    got = {g: [] for g in pair}
    t = 0.0
    for _ in range(steps):
        for g, s in pair.items():
            q, dq = state[g]
            s.set_real(dict(zip(joint_names(spec), [*q, *dq])))
            T = s.get_real(*tension_names(spec))
            got[g].append(T)
            qn, dqn = rk4(q, dq, T, h, NO_WALL)
            state[g] = (np.array(qn).ravel(), np.array(dqn).ravel())
            s.do_step(t, h)
        t += h
    for g, s in pair.items():
        s.free()
        assert np.array_equal(np.array(got[g]), ref[g]), g
    assert not np.allclose(ref[1.0], ref[2.5])  # the two runs really differ


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_state_get_set_serialize_round_trip(spec, fmus, version):
    s = Slave(fmus[(False, version)], "stateful")
    s.start()
    h = spec.controller.period
    inputs = dict(zip(joint_names(spec), [*start_configuration(spec), 0.05, -0.05]))

    def run(t0, n):
        out = []
        for k in range(n):
            s.set_real(inputs)
            out.append(s.get_real(*tension_names(spec), "E_aug"))
            s.do_step(t0 + k * h, h)
        return np.array(out)

    run(0.0, 20)
    t_mark = 20 * h
    if version == 2:
        snap = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(snap)
    else:
        snap = s.fmu.getFMUState()
        blob = s.fmu.serializeFMUState(snap)
    first = run(t_mark, 30)
    if version == 2:
        s.fmu.setFMUstate(snap)
    else:
        s.fmu.setFMUState(snap)
    assert np.array_equal(run(t_mark, 30), first)
    if version == 2:
        restored = s.fmu.deSerializeFMUstate(blob)
        s.fmu.setFMUstate(restored)
    else:
        restored = s.fmu.deserializeFMUState(blob)
        s.fmu.setFMUState(restored)
    assert np.array_equal(run(t_mark, 30), first)
    assert s.get_real("time")[0] == pytest.approx(t_mark + 30 * h, abs=1e-12)
    # A corrupted blob is refused with a message, not restored.
    bad = bytes(len(blob))
    call = (lambda: s.fmu.deSerializeFMUstate(bad)) if version == 2 else (lambda: s.fmu.deserializeFMUState(bad))
    assert s.status_of(call) == ERROR
    assert any("not made by this FMU" in m for _, _, m in s.messages)
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_reset_returns_to_a_fresh_instance(spec, fmus, version):
    s = Slave(fmus[(False, version)], "reset")
    inputs = dict(zip(joint_names(spec), [*start_configuration(spec), 0.1, 0.2]))
    s.start(reals=inputs)
    fresh = s.get_real(*tension_names(spec), "E_aug")
    for k in range(10):  # the arm moves: the flywheel books the cables' work
        s.set_real({"q1": inputs["q1"] + 1e-3 * (k + 1)})
        s.do_step(k * 1e-3, 1e-3)
    assert not np.array_equal(s.get_real(*tension_names(spec), "E_aug"), fresh)
    s.fmu.reset()
    s.start(reals=inputs)
    assert np.array_equal(s.get_real(*tension_names(spec), "E_aug"), fresh)
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_outputs_follow_inputs_lazily_without_advancing(spec, fmus, c_library, version):
    """Reading outputs any number of times, after any input change, never advances the flywheel."""
    s = Slave(fmus[(False, version)], "lazy")
    q0 = start_configuration(spec)
    s.start(reals=dict(zip(joint_names(spec), [*q0, 0.0, 0.0])))
    c = CController(spec, c_library)
    c.init(q0, np.zeros(spec.nq))
    for trial in (0.1, -0.3, 0.1):
        s.set_real({"dq1": trial})
        T = s.get_real(*tension_names(spec))
        assert np.array_equal(T, s.get_real(*tension_names(spec)))
        probe = CController(spec, c_library)
        ctypes.memmove(ctypes.byref(probe.state), ctypes.byref(c.state), ctypes.sizeof(c.state))
        probe.step(q0, [trial, 0.0], 0.0)
        assert np.array_equal(T, probe.T)
    s.free()


# ---- misuse ------------------------------------------------------------------------------------

def _logged(s: Slave, status: int, *fragments: str) -> bool:
    return any(st == status and all(f in m for f in fragments) for st, _, m in s.messages)


@pytest.mark.parametrize("version", [2, 3])
def test_misuse_is_answered_with_status_and_message(spec, fmus, version):
    s = Slave(fmus[(False, version)], "misuse")
    f = s.fmu
    get_real = f.getReal if version == 2 else f.getFloat64
    set_real = f.setReal if version == 2 else f.setFloat64
    get_int = f.getInteger if version == 2 else f.getInt32
    set_enum = f.setInteger if version == 2 else f.setInt64  # FMI 3 Enumeration: Int64 (was set_int: Int32)

    # wrong state: doStep and reading outputs before initialization
    assert s.status_of(lambda: f.doStep(0.0, 1e-3)) == ERROR
    assert _logged(s, ERROR, "DoStep", "not allowed in instantiated")
    assert s.status_of(lambda: get_real([s.vr["T1"]])) == ERROR
    s.start()
    md_vars = [v for v in s.md.modelVariables if v.causality in ("parameter", "output")]
    reals = [v.name for v in md_vars if v.type in ("Real", "Float64")]
    ints = [v.name for v in md_vars if v.type in ("Integer", "Int32")]
    enums = [v.name for v in md_vars if v.type == "Enumeration"]
    snapshot = (s.get_real(*reals), s.get_int(*ints), s.get_int(*enums))
    # unknown value reference
    assert s.status_of(lambda: get_real([9999])) == ERROR
    assert _logged(s, ERROR, "unknown value reference 9999")
    # wrong type, both ways
    assert s.status_of(lambda: get_int([s.vr["T1"]])) == ERROR
    assert _logged(s, ERROR, "T1", "is Real/Float64, not Integer/Int32")
    assert s.status_of(lambda: get_real([s.vr["status"]])) == ERROR
    assert _logged(s, ERROR, "status", "is Integer/Int32, not Real/Float64")
    assert s.status_of(lambda: f.setBoolean([s.vr["gamma_mode"]], [True])) == ERROR
    # outputs cannot be set; fixed parameters cannot be set after initialization
    assert s.status_of(lambda: set_real([s.vr["T1"]], [1.0])) == ERROR
    assert _logged(s, ERROR, "T1", "output", "cannot be set")
    assert s.status_of(lambda: set_real([s.vr["Ebar"]], [2.0])) == ERROR
    assert _logged(s, ERROR, "fixed parameter Ebar", "step mode")
    # refused values
    assert s.status_of(lambda: set_enum([s.vr["gamma_mode"]], [7])) == ERROR
    assert _logged(s, ERROR, "gamma_mode", "must be in [0, 1]")
    assert s.status_of(lambda: set_real([s.vr["sigma"]], [float("nan")])) == ERROR
    assert _logged(s, ERROR, "parameter sigma", "must be finite")
    # non-positive step size and a wrong communication point
    for h in (0.0, -1e-3, float("nan")):
        assert s.status_of(lambda: f.doStep(0.0, h)) == ERROR
    assert _logged(s, ERROR, "step size must be positive")
    assert s.status_of(lambda: f.doStep(5.0, 1e-3)) == ERROR
    assert _logged(s, ERROR, "does not match the FMU time")
    # none of the refused calls changed any parameter or output, and the instance still works
    np.testing.assert_array_equal(s.get_real(*reals), snapshot[0])
    assert s.get_int(*ints) == snapshot[1] and s.get_int(*enums) == snapshot[2]
    f.doStep(0.0, 1e-3)
    assert s.get_real("time")[0] == pytest.approx(1e-3)

    # NaN input: accepted with a warning; status 4 and a safe tension inside the box
    vr_q1 = s.vr["q1"]
    s.set_real({"dq1": 0.3, "dq2": -0.2})  # moving, so that a flywheel update would show in E_aug
    e_valid = s.get_real("E_aug")[0]
    if version == 2:
        status = f.fmi2SetReal(f.component, (ctypes.c_uint * 1)(vr_q1), 1, (ctypes.c_double * 1)(float("nan")))
    else:
        status = f.fmi3SetFloat64(f.component, (ctypes.c_uint32 * 1)(vr_q1), 1,
                                  (ctypes.c_double * 1)(float("nan")), 1)
    assert status == WARNING
    assert _logged(s, WARNING, "q1", "not finite")
    T = s.get_real(*tension_names(spec))
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT
    assert np.all(np.isfinite(T)) and T.min() >= 0.0 and T.max() <= 5.0
    assert _logged(s, WARNING, "status 4", "bad sample", "safe tension held")
    f.doStep(1e-3, 1e-3)  # the flywheel is held on a bad sample
    assert np.isfinite(s.get_real("E_aug")[0])
    # back to the valid input: a normal sample again, with exactly the energy of before the bad one
    s.set_real({"q1": float(start_configuration(spec)[0])})
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT == 0
    assert s.get_real("E_aug")[0] == e_valid
    # whereas a valid step does move the flywheel: the books take the cables' work on the moving arm
    s.set_real({"q1": float(start_configuration(spec)[0]) + 3e-4, "q2": float(start_configuration(spec)[1]) - 2e-4})
    e_moved = s.get_real("E_aug")[0]
    fly = s.get_real("E_flywheel")[0]
    f.doStep(2e-3, 1e-3)
    s.set_real({"q2": float(start_configuration(spec)[1]) + 4e-4})
    assert s.get_real("E_flywheel")[0] != fly and s.get_real("E_aug")[0] <= e_moved  # the guard caps E_aug
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_instantiation_and_logging_misuse(fmus, version):
    path = fmus[(False, version)]
    md = read_model_description(str(path))
    unzipdir = extract(str(path))
    cls = FMU2Slave if version == 2 else FMU3Slave
    wrong = cls(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrong")
    with pytest.raises(Exception, match="(?i)instantiate"):
        wrong.instantiate()
    s = Slave(path, "logging", unzipdir=unzipdir)
    assert s.status_of(lambda: s.fmu.setDebugLogging(True, ["logNoSuchThing"])) == ERROR
    assert _logged(s, ERROR, "unknown log category", "logNoSuchThing")
    # all categories (the default): initialization is logged as an event
    s.start()
    assert any(cat == "logEvents" and "initialized" in m for _, cat, m in s.messages)
    # only warnings enabled: events are filtered, errors still arrive
    s.fmu.reset()
    s.fmu.setDebugLogging(True, ["logStatusWarning"])
    s.messages.clear()
    s.start()
    assert not any(cat == "logEvents" for _, cat, _ in s.messages)
    assert s.status_of(lambda: s.fmu.doStep(0.0, -1.0)) == ERROR
    assert _logged(s, ERROR, "step size")
    s.free()
    shutil.rmtree(unzipdir, ignore_errors=True)


def test_plant_misuse(spec, fmus):
    s = Slave(fmus[(True, 3)], "plant")
    s.start()
    assert s.status_of(lambda: s.fmu.setInt32([s.vr["substeps"]], [0])) == ERROR
    assert s.status_of(lambda: s.fmu.setFloat64([s.vr["x"]], [1.0])) == ERROR
    s.set_real({"T1": float("inf")})
    assert _logged(s, WARNING, "T1", "not finite")
    q_before = s.get_real("q1", "q2")
    assert s.status_of(lambda: s.fmu.doStep(0.0, 1e-3)) == ERROR
    assert _logged(s, ERROR, "non-finite")
    assert np.array_equal(s.get_real("q1", "q2"), q_before)
    s.free()


# ---- another robot -------------------------------------------------------------------------

def test_arm3c8_fmus_validate_and_run(tmp_path):
    spec = load_spec("arm3c8")
    ctl = Slave(build_fmu(spec, tmp_path, 3), "arm3c8")
    plant_path = build_fmu(spec, tmp_path, 2, plant=True)
    assert validate_fmu(str(tmp_path / "arm3c8_fmi3.fmu")) == [] and validate_fmu(str(plant_path)) == []
    md = ctl.md
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["q1", "q2", "q3", "dq1", "dq2", "dq3"]
    ctl.start()
    T = ctl.get_real(*tension_names(spec))
    assert T.shape == (8,) and np.all(np.isfinite(T))
    ctl.free()


# ---- fixes from review: corrupt states, calls in the wrong mode, NULL arrays, per-cable limits ----

def _serialize(s: Slave) -> bytes:
    if s.version == 2:
        return bytes(s.fmu.serializeFMUstate(s.fmu.getFMUstate()))
    return bytes(s.fmu.serializeFMUState(s.fmu.getFMUState()))


def _deserialize_status(s: Slave, blob: bytes) -> int:
    call = (lambda: s.fmu.deSerializeFMUstate(blob)) if s.version == 2 else (lambda: s.fmu.deserializeFMUState(blob))
    return s.status_of(call)


def _first_difference(a: bytes, b: bytes) -> int:
    return next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)


@pytest.mark.parametrize("version", [2, 3])
def test_a_state_blob_with_a_valid_header_but_corrupt_content_is_refused(spec, fmus, version):
    s = Slave(fmus[(False, version)], "corrupt")
    if version == 2:
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
    else:
        s.fmu.enterInitializationMode(startTime=0.0)
    in_init = _serialize(s)
    s.fmu.exitInitializationMode()
    in_step = _serialize(s)
    # the mode field is where the two blobs first differ (INIT = 2, STEP = 4): both bits at once is corrupt
    i = _first_difference(in_init, in_step)
    assert (in_init[i], in_step[i]) == (2, 4)
    assert _deserialize_status(s, in_step) == OK  # the untouched blob is fine
    crafted = bytearray(in_step)
    crafted[i] = 6
    assert _deserialize_status(s, bytes(crafted)) == ERROR
    assert _logged(s, ERROR, "serialized state is corrupt", "mode 6")
    # an integer parameter out of its range
    s.set_int({"gamma_mode": 1})
    mode1 = _serialize(s)
    j = _first_difference(in_step, mode1)
    crafted = bytearray(mode1)
    crafted[j] = 7
    assert _deserialize_status(s, bytes(crafted)) == ERROR
    assert _logged(s, ERROR, "serialized state is corrupt", "gamma_mode = 7")
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_terminate_is_refused_before_the_first_step(fmus, version):
    s = Slave(fmus[(False, version)], "early")
    if version == 2:
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
    else:
        s.fmu.enterInitializationMode(startTime=0.0)
    assert s.status_of(lambda: s.fmu.terminate()) == ERROR
    assert _logged(s, ERROR, "erminate", "not allowed in initialization")
    s.fmu.exitInitializationMode()
    assert s.status_of(lambda: s.fmu.terminate()) == OK
    s.free()


def test_setup_experiment_refuses_a_nan_start_time(fmus):
    s = Slave(fmus[(False, 2)], "nan_start")
    f = s.fmu
    assert s.status_of(lambda: f.setupExperiment(startTime=float("nan"))) == ERROR
    assert _logged(s, ERROR, "fmi2SetupExperiment", "must be finite")
    assert s.status_of(lambda: f.setupExperiment(startTime=1.0, stopTime=0.5)) == ERROR  # stop before start
    assert s.status_of(lambda: f.setupExperiment(startTime=0.0, stopTime=10.0)) == OK
    s.free()


def test_fmi3_get_boolean_with_null_values_is_an_error_not_a_crash(fmus):
    s = Slave(fmus[(True, 3)], "nullbool")
    s.start()
    f = s.fmu
    vr = (ctypes.c_uint32 * 1)(s.vr["wall_enabled"])
    assert s.status_of(lambda: f.fmi3GetBoolean(f.component, vr, 1, None, 1)) == ERROR
    assert _logged(s, ERROR, "fmi3GetBoolean", "NULL")
    s.free()


def test_per_cable_limits_get_one_parameter_per_cable(spec, tmp_path, c_library):
    """A spec with per-cable limits: the FMU exposes T_min1..n / T_max1..n beside the broadcast scalars
    T_min / T_max (which read the tightest cable), setting every parameter to its start value changes
    nothing, and the tensions equal the C controller with the same limits."""
    T_min = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    T_max = (3.0, 5.0, 5.0, 5.0, 5.0, 5.0)
    limited = dataclasses.replace(spec, T_min=T_min, T_max=T_max)
    path = build_fmu(limited, tmp_path, fmi_version=2)
    md = read_model_description(str(path))
    names = {v.name: v for v in md.modelVariables}
    assert float(names["T_min"].start) == 1.0 and float(names["T_max"].start) == 3.0  # the tightest cable
    assert validate_fmu(str(path)) == []
    assert [float(names[f"T_max{i + 1}"].start) for i in range(6)] == list(T_max)
    q0 = start_configuration(spec)
    inputs = dict(zip(joint_names(spec), [*q0, 0.1, -0.1]))

    def tensions(set_starts: bool) -> np.ndarray:
        s = Slave(path, "limits")
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        if set_starts:
            s.set_real({v.name: float(v.start) for v in md.modelVariables
                        if v.causality == "parameter" and v.type == "Real"})
        s.set_real(inputs)
        s.fmu.exitInitializationMode()
        T = s.get_real(*tension_names(spec))
        s.free()
        return T

    T = tensions(False)
    np.testing.assert_array_equal(tensions(True), T)
    src = tmp_path / "c"
    write_files(render_controller(limited), src)
    c = CController(limited, build_shared(limited, src, src / "lib.so"))
    c.init(q0, np.array([0.1, -0.1]))
    c.step(q0, np.array([0.1, -0.1]), spec.controller.period)
    np.testing.assert_allclose(T, c.T, rtol=1e-12, atol=1e-12)
    assert T[0] <= 3.0 + 1e-12 or c.output.status & 32
