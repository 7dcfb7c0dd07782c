"""Regression tests for the defects of an adversarial review of the C controller and the FMUs.

Each test names the defect it covers; every one of them failed on the code before the fix:
- symbols: two pvfc FMUs in one process (one loaded with RTLD_GLOBAL), and linked into one program;
- step size and absurd gamma: a bad sample never damages the flywheel;
- one valid range per parameter, in the spec parser, the FMU and the C step; the safe tension stays in the box;
- FMU state blobs: every field validated, plus a checksum;
- FMU time overflow; errors without a message; a failed init that stays visible;
- outputs saturated and flagged instead of silently zeroed; the fixed-mode clip tolerance on tiny boxes;
- FMU polish: ranges and enumerations in the modelDescription, broadcast limit scalars, the plant's wall.
"""
from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import shutil
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from test_fmu import ERROR, OK, WARNING, Slave, _logged

from pvfc.codegen.cbuild import CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.fmu.build import build_fmu, fmi_headers_dir
from pvfc.fmu.render import render_fmu
from pvfc.fmu.variables import wall_defaults
from pvfc.modeling.controller import Controller
from pvfc.modeling.fields import field_class
from pvfc.modeling.spec import SpecError, builtin_spec_path, load_spec, parse_spec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import (
    FLYWHEEL_ENERGY_FACTOR,
    OUTPUT_MAX,
    PARAMETER_RANGES,
    STATUS_EBAR_TOO_SMALL,
    STATUS_INVALID_INPUT,
    STATUS_LIMITS_VIOLATED,
    STATUS_SINGULAR,
    TENSION_MAX,
    parameter_error,
    parameter_range,
    parameter_slices,
    parameter_variables,
    parameter_vector_default,
)

BAD = STATUS_INVALID_INPUT | STATUS_SINGULAR | STATUS_EBAR_TOO_SMALL


@pytest.fixture(scope="module")
def spec():
    return load_spec("seed")


@pytest.fixture(scope="module")
def fmus(seed_fmus):
    return seed_fmus  # built once for both FMU modules (conftest)


@pytest.fixture(scope="module")
def lib(c_libraries):
    return c_libraries[("seed", "double")]  # built once per session (conftest)


def _ctl(spec, lib, dq=(0.3, -0.2)) -> CController:
    c = CController(spec, lib)
    assert c.init(start_configuration(spec), np.array(dq)) == 0
    return c


def _state(c: CController) -> dict[str, np.ndarray]:
    return {name: np.array(getattr(c.state, name), dtype=float).copy() for name, _ in c.State._fields_}


def _in_box(T, lo, hi) -> bool:
    return bool(np.all(np.isfinite(T)) and np.all(T >= lo) and np.all(T <= hi))


# ---- 1. symbols: only the FMI entry points are exported, two FMUs share a process and a program -----------

def _binary(fmu: Path, tmp: Path) -> Path:
    root = Path(extract(str(fmu), str(tmp / fmu.stem)))
    return next(root.glob("binaries/*/*.so"))


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils nm not installed")
def test_fmu_binaries_export_only_the_fmi_functions(fmus, tmp_path):
    for (_, version), path in fmus.items():
        out = subprocess.run(["nm", "-D", "--defined-only", str(_binary(path, tmp_path))], capture_output=True,
                             text=True, check=True).stdout
        names = [line.split()[-1] for line in out.splitlines() if line.strip()]
        assert names and all(n.startswith(f"fmi{version}") for n in names), [n for n in names
                                                                              if not n.startswith("fmi")]


_GLOBAL_LOAD = textwrap.dedent("""
    import ctypes, glob, json, os, sys
    from fmpy import extract, simulate_fmu
    first, second = sys.argv[1], sys.argv[2]
    lib = glob.glob(os.path.join(extract(first), "binaries", "*", "*.so"))[0]
    ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)  # its symbols now come first for every library loaded later
    res = simulate_fmu(second, stop_time=0.02, output_interval=1e-3)
    print(json.dumps([list(map(float, row)) for row in res]))
""")


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("global_first", ["controller", "plant"])
def test_two_fmus_in_one_process_with_rtld_global(fmus, tmp_path, version, global_first):
    """Defect: with one pvfc FMU loaded RTLD_GLOBAL, the other crashed (or answered Error / wrong values),
    as both exported pf_*, model_*, model_variables under the same names."""
    ctl, plant = fmus[(False, version)], fmus[(True, version)]
    first, second = (ctl, plant) if global_first == "controller" else (plant, ctl)
    script = tmp_path / "global_load.py"
    script.write_text(_GLOBAL_LOAD)
    proc = subprocess.run([sys.executable, str(script), str(first), str(second)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = np.array(json.loads(proc.stdout.splitlines()[-1]))
    ref = simulate_fmu(str(second), stop_time=0.02, output_interval=1e-3)  # this process: no RTLD_GLOBAL
    np.testing.assert_array_equal(got, np.array([list(map(float, row)) for row in ref]))


_MAIN = textwrap.dedent("""
    /* one program, both FMUs (FMI 3, prefixed entry points): a short closed loop */
    #include <stdio.h>
    #include "fmi3FunctionTypes.h"
    #define DECL(p) extern fmi3InstantiateCoSimulationTYPE p##fmi3InstantiateCoSimulation; \\
        extern fmi3EnterInitializationModeTYPE p##fmi3EnterInitializationMode; \\
        extern fmi3ExitInitializationModeTYPE p##fmi3ExitInitializationMode; \\
        extern fmi3GetFloat64TYPE p##fmi3GetFloat64; extern fmi3SetFloat64TYPE p##fmi3SetFloat64; \\
        extern fmi3DoStepTYPE p##fmi3DoStep; extern fmi3FreeInstanceTYPE p##fmi3FreeInstance;
    DECL(seed_pvfc_)
    DECL(seed_plant_)
    int main(void) {
        const fmi3ValueReference ctl_in[4] = {CTL_IN}, ctl_T[6] = {CTL_T}, plant_T[6] = {PLANT_T},
                                 plant_x[4] = {PLANT_X};
        fmi3Float64 x[4], T[6], t = 0.0, h = 1e-3;
        fmi3Boolean a, b, c;
        int k, bad = 0;
        fmi3Instance ctl = seed_pvfc_fmi3InstantiateCoSimulation("ctl", CTL_TOKEN, "", 0, 0, 0, 0, NULL, 0,
                                                                  NULL, NULL, NULL);
        fmi3Instance plant = seed_plant_fmi3InstantiateCoSimulation("plant", PLANT_TOKEN, "", 0, 0, 0, 0, NULL,
                                                                    0, NULL, NULL, NULL);
        if (!ctl || !plant) return 2;
        bad |= seed_plant_fmi3EnterInitializationMode(plant, 0, 0.0, 0.0, 0, 0.0);
        bad |= seed_plant_fmi3ExitInitializationMode(plant);
        bad |= seed_plant_fmi3GetFloat64(plant, plant_x, 4, x, 4);
        bad |= seed_pvfc_fmi3EnterInitializationMode(ctl, 0, 0.0, 0.0, 0, 0.0);
        bad |= seed_pvfc_fmi3SetFloat64(ctl, ctl_in, 4, x, 4);
        bad |= seed_pvfc_fmi3ExitInitializationMode(ctl);
        for (k = 0; k < 100; ++k) {
            bad |= seed_pvfc_fmi3SetFloat64(ctl, ctl_in, 4, x, 4);
            bad |= seed_pvfc_fmi3GetFloat64(ctl, ctl_T, 6, T, 6);
            bad |= seed_plant_fmi3SetFloat64(plant, plant_T, 6, T, 6);
            bad |= seed_plant_fmi3DoStep(plant, t, h, 0, &a, &b, &c, NULL);
            bad |= seed_plant_fmi3GetFloat64(plant, plant_x, 4, x, 4);
            bad |= seed_pvfc_fmi3DoStep(ctl, t, h, 0, &a, &b, &c, NULL);
            t += h;
        }
        printf("%.17g %.17g %.17g %.17g\\n", x[0], x[1], x[2], x[3]);
        seed_pvfc_fmi3FreeInstance(ctl);
        seed_plant_fmi3FreeInstance(plant);
        return bad ? 1 : 0;
    }
""")


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_controller_and_plant_sources_link_into_one_program(spec, fmus, tmp_path):
    """Defect: the sources of the two FMUs defined the same pf_*, model_* and <robot>_forward_kinematics."""
    mds = {}
    objects = []
    for plant, prefix in ((False, "seed_pvfc_"), (True, "seed_plant_")):
        files = render_fmu(spec, 3, plant)
        src = tmp_path / prefix
        for rel, text in files.items():
            if rel.startswith("sources/"):
                (src / Path(rel).name).parent.mkdir(parents=True, exist_ok=True)
                (src / Path(rel).name).write_text(text)
        mds[plant] = read_model_description(str(fmus[(plant, 3)]))
        for c_file in sorted(src.glob("*.c")):
            obj = tmp_path / f"{prefix}{c_file.stem}.o"
            subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O1", "-c",
                            f"-DFMI3_FUNCTION_PREFIX={prefix}", f"-I{src}", f"-I{fmi_headers_dir()}", str(c_file),
                            "-o", str(obj)], check=True, capture_output=True, text=True)
            objects.append(str(obj))
    vr = {plant: {v.name: v.valueReference for v in md.modelVariables} for plant, md in mds.items()}
    joints = ["q1", "q2", "dq1", "dq2"]
    defines = {"CTL_IN": [vr[False][n] for n in joints], "CTL_T": [vr[False][f"T{i}"] for i in range(1, 7)],
               "PLANT_T": [vr[True][f"T{i}"] for i in range(1, 7)], "PLANT_X": [vr[True][n] for n in joints]}
    main = tmp_path / "main.c"
    main.write_text(_MAIN)
    flags = [f"-D{k}={','.join(map(str, v))}" for k, v in defines.items()]
    flags += [f'-DCTL_TOKEN="{mds[False].guid}"', f'-DPLANT_TOKEN="{mds[True].guid}"']
    # both FMUs in one shared library and in one executable: any duplicate symbol fails the link
    subprocess.run(["cc", "-shared", *objects, "-o", str(tmp_path / "both.so"), "-lm"], check=True,
                   capture_output=True, text=True)
    exe = tmp_path / "both"
    link = subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", f"-I{fmi_headers_dir()}", *flags, str(main),
                           *objects, "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert link.returncode == 0, link.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    got = np.array([float(x) for x in run.stdout.split()])
    # the same loop through fmpy, each FMU from its own binary
    inst = {}
    for plant in (False, True):
        md = mds[plant]
        s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmus[(plant, 3)])),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"ref{int(plant)}")
        s.instantiate()
        inst[plant] = s
    ctl, pl = inst[False], inst[True]
    pl.enterInitializationMode(startTime=0.0)
    pl.exitInitializationMode()
    x = pl.getFloat64(defines["PLANT_X"])
    ctl.enterInitializationMode(startTime=0.0)
    ctl.setFloat64(defines["CTL_IN"], x)
    ctl.exitInitializationMode()
    t = 0.0
    for _ in range(100):
        ctl.setFloat64(defines["CTL_IN"], x)
        T = ctl.getFloat64(defines["CTL_T"])
        pl.setFloat64(defines["PLANT_T"], T)
        pl.doStep(t, 1e-3)
        x = pl.getFloat64(defines["PLANT_X"])
        ctl.doStep(t, 1e-3)
        t += 1e-3
    for s in inst.values():
        s.freeInstance()
    np.testing.assert_allclose(got, np.array(x), rtol=1e-12, atol=1e-12)


# ---- 3. step size and absurd gamma: a bad sample never damages the flywheel --------------------------------

@pytest.mark.parametrize("h", [1.0, 1e20, 1e300, -1e-3, float("nan"), 0.01 * (1 + 1e-9)])
@pytest.mark.parametrize("update,guard", [(1, 1), (0, 0)])
def test_step_size_outside_its_range_is_flagged_and_holds_the_flywheel(spec, lib, h, update, guard):
    """Defect: h = 1 s was accepted with status 0 and raised E_aug (1.0 -> 4.3 J); h >= 1e20 left status 4
    forever after."""
    c = _ctl(spec, lib)
    c.params.flywheel_update, c.params.energy_guard = update, guard
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    assert c.step(q, dq, 1e-3) == 0
    before = _state(c)
    status = c.step(q, dq, h)
    assert status & STATUS_INVALID_INPUT
    assert _in_box(c.T, 0.0, 5.0)
    np.testing.assert_array_equal(c.qf, before["qf"])  # the flywheel is held
    np.testing.assert_array_equal(c.state.T_hold[:], before["T_hold"])
    # the next sample at the real period is a normal one, with the energy of before (the paper's Euler
    # flywheel moves by its first-order exchange term only: q, dq are held here, the robot does not move)
    assert c.step(q, dq, 1e-3) == 0
    assert c.output.E_aug <= 1.0 + (1e-9 if guard else 1e-2)
    # h_max itself is valid
    assert c.step(q, dq, c.params.h_max) == 0


def test_h_max_is_a_parameter_with_the_documented_default(spec, lib):
    v = {v.name: v for v in parameter_variables(spec)}["h_max"]
    assert v.default == pytest.approx(10 * spec.controller.period) and (v.min, v.max) == parameter_range("h_max")
    c = _ctl(spec, lib)
    c.params.h_max = 2.0
    assert c.step(start_configuration(spec), np.array([0.3, -0.2]), 1.0) == 0


@pytest.mark.parametrize("gamma", [1e30, 1e7, -1e-3])
def test_a_gamma_out_of_range_is_refused_without_touching_the_state(spec, lib, gamma):
    """Defect: one sample of gamma_nominal = 1e30 in fixed mode damaged the flywheel like h = 1e20."""
    c = _ctl(spec, lib)
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    c.step(q, dq, 1e-3)
    before = _state(c)
    c.params.gamma_nominal = gamma
    assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT
    assert _in_box(c.T, 0.0, 5.0)
    np.testing.assert_array_equal(c.qf, before["qf"])
    c.params.gamma_nominal = 1.0
    assert c.step(q, dq, 1e-3) == 0 and c.output.E_aug <= 1.0 + 1e-9


def test_a_gamma_in_range_that_would_make_the_flywheel_absurd_is_refused(spec, lib):
    """gamma = 1e6 (its range's end) with the paper's Euler flywheel: the next flywheel would hold far more than
    FLYWHEEL_ENERGY_FACTOR x Ebar. Refused like a bad input; the state stays as it was."""
    c = _ctl(spec, lib)
    c.params.flywheel_update, c.params.energy_guard = 0, 0
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    c.step(q, dq, 1e-3)
    before = _state(c)
    c.params.gamma_nominal = 1e6
    assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT
    np.testing.assert_array_equal(c.qf, before["qf"])
    assert _in_box(c.T, 0.0, 5.0)


def _do_step(s: Slave, t: float, h: float) -> int:
    """Status of doStep through the raw FMI function (fmpy's FMI 3 doStep returns no status)."""
    f = s.fmu
    if s.version == 2:
        return s.status_of(lambda: f.fmi2DoStep(f.component, t, h, 1))
    flags = [ctypes.c_bool(False) for _ in range(3)]
    last = ctypes.c_double(0.0)
    return s.status_of(lambda: f.fmi3DoStep(f.component, t, h, True, *(ctypes.byref(x) for x in flags),
                                            ctypes.byref(last)))


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_do_step_above_h_max_warns_and_holds_the_flywheel(spec, fmus, version):
    s = Slave(fmus[(False, version)], "hmax")
    q0 = start_configuration(spec)
    s.start(reals={"q1": q0[0], "q2": q0[1], "dq1": 0.3, "dq2": -0.2})
    assert _do_step(s, 0.0, 1e-3) == OK
    fly = s.get_real("E_flywheel")[0]
    assert _do_step(s, 1e-3, 1.0) == WARNING
    assert _logged(s, WARNING, "above h_max", "flywheel was held")
    # held: only the books restart (the next sample takes the flywheel's own energy), no 1-s Euler step
    assert abs(s.get_real("E_flywheel")[0] - fly) < 1e-6 and s.get_real("E_aug")[0] <= 1.0 + 1e-9
    assert s.get_real("time")[0] == pytest.approx(1.001)
    s.free()


# ---- 4. one valid range per parameter -------------------------------------------------------------------

def test_parameter_range_is_the_one_table(spec):
    for v in parameter_variables(spec):
        assert (v.min, v.max) == parameter_range(v.name)
    assert parameter_range("Ebar") == PARAMETER_RANGES["Ebar"] and parameter_range("T_max")[1] == TENSION_MAX
    assert parameter_range("radius_x")[0] > 0.0  # an ellipse parameter, not of the seed's field
    assert parameter_error("Ebar", 1.0) is None
    assert "must be in" in parameter_error("Ebar", 1e300) and "must be in" in parameter_error("m_f", math.nan)
    with pytest.raises(KeyError):
        parameter_range("no_such_parameter")


@pytest.mark.parametrize("path,value,key", [
    (("controller", "Ebar"), 1e300, "controller.Ebar"),
    (("controller", "gamma"), 1e300, "controller.gamma"),
    (("controller", "m_f"), 1e-300, "controller.m_f"),
    (("limits", "T_max"), 1e39, "limits.T_max"),
    (("limits", "T_max"), 1.7e308, "limits.T_max"),
    (("field", "sigma"), 1e300, "field.sigma"),
    (("field", "center"), [1e300, 0.8], "field.center"),
    (("controller", "period"), 1e-12, "controller.period"),
])
def test_the_spec_parser_checks_the_ranges(path, value, key):
    """Defect: limits between 1e38 and DBL_MAX, gamma or Ebar = 1e300 passed spec validation."""
    import copy
    import tomllib

    data = tomllib.loads(builtin_spec_path("seed").read_text())
    node = copy.deepcopy(data)
    target = node
    for k in path[:-1]:
        target = target[k]
    target[path[-1]] = value
    with pytest.raises(SpecError, match=rf"{key.replace('.', '[.]')}: .*must be in \["):
        parse_spec(node, "t.toml")


@pytest.mark.parametrize("version", [2, 3])
def test_the_fmu_declares_and_checks_the_ranges(spec, fmus, version):
    """Defect: setReal accepted Ebar = 1e300 and limits above 1e38; no min/max in the modelDescription."""
    md = read_model_description(str(fmus[(False, version)]))
    declared = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    for v in parameter_variables(spec):
        names = [v.name] + ([f"{v.name}{i}" for i in range(1, spec.nt + 1)] if v.size > 1 else [])
        for name in names:
            assert (float(declared[name].min), float(declared[name].max)) == (v.min, v.max), name
    s = Slave(fmus[(False, version)], "ranges")
    for name, value in (("Ebar", 1e300), ("gamma_nominal", 1e300), ("T_max", 1e39), ("T_max3", 1.7e308),
                        ("m_f", 1e-300), ("sigma", -1.0)):
        assert s.status_of(lambda: s.set_real({name: value})) == ERROR, name
        assert _logged(s, ERROR, name, "must be in [")
    s.start()
    assert s.get_real("T_max", "T_max3", "Ebar").tolist() == [5.0, 5.0, 1.0]
    s.free()


def test_c_step_refuses_every_parameter_just_outside_its_range(spec, lib):
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    for v in parameter_variables(spec):
        for value in (v.min - max(1e-3, abs(v.min) * 1e-3), v.max * (1 + 1e-3) + 1e-3):
            c = _ctl(spec, lib)
            if v.integer:
                value = int(math.floor(value)) if value < v.min else int(math.ceil(value))
            if v.size > 1:
                getattr(c.params, v.name)[2] = value
            else:
                setattr(c.params, v.name, value)
            assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT, (v.name, value)
            assert np.all(np.isfinite(c.T)) and np.all(c.T >= 0.0)


def test_the_safe_tension_stays_in_the_valid_part_of_a_bad_box(spec, lib):
    """Defect: T_min = 3, T_max = 1e39: the bad-sample fallback gave tensions below T_min."""
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    c = _ctl(spec, lib)
    c.params.T_min[:] = [3.0] * 6
    c.params.T_max[:] = [1e39] * 6
    assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT
    assert np.all(c.T >= 3.0) and np.all(np.isfinite(c.T))
    c = _ctl(spec, lib)
    c.params.T_min[1] = float("nan")  # a bad lower limit: never negative, never above the valid T_max
    assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT
    assert _in_box(c.T, 0.0, 5.0)


# ---- 5. FMU state blobs -----------------------------------------------------------------------------------

def _blob(s: Slave) -> bytes:
    if s.version == 2:
        return bytes(s.fmu.serializeFMUstate(s.fmu.getFMUstate()))
    return bytes(s.fmu.serializeFMUState(s.fmu.getFMUState()))


def _restore_status(s: Slave, blob: bytes) -> int:
    def call():
        if s.version == 2:
            s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        else:
            s.fmu.setFMUState(s.fmu.deserializeFMUState(blob))
    return s.status_of(call)


def _patch(blob: bytes, old: bytes, new: bytes, occurrence: int = 0) -> bytes:
    i = -1
    for _ in range(occurrence + 1):
        i = blob.index(old, i + 1)
    return blob[:i] + new + blob[i + len(new):]


def _d(x: float) -> bytes:
    return struct.pack("<d", x)


@pytest.mark.parametrize("version", [2, 3])
def test_mutated_controller_blobs_are_refused_with_a_message(spec, fmus, lib, version):
    """Defect: mutated blobs were accepted: a cached NaN output returned with OK and status 0, a hidden
    per-cable T_max = 100 while T_max read 5, qf = 1e30 gave status 4 forever."""
    s = Slave(fmus[(False, version)], "blobs")
    q0 = start_configuration(spec)
    s.start(reals={"q1": q0[0], "q2": q0[1], "dq1": 0.3, "dq2": -0.2, "T_max2": 5.25})
    tau1 = s.get_real("tau1")[0]  # evaluates: the cached outputs are in the blob
    qf = _ctl(spec, lib).qf[0]  # the flywheel the FMU started with: the same C code
    good = _blob(s)
    assert _restore_status(s, good) == OK
    cases = [
        (_patch(good, _d(tau1), _d(math.nan)), "out.tau"),
        (_patch(good, _d(qf) * 4, _d(1e30)), "st.qf"),
        (_patch(good, _d(5.0), _d(4.0)), "T_max (not the smallest"),  # the broadcast scalar comes first
        (_patch(good, _d(5.25), _d(100.0)), "checksum"),              # a per-cable limit: in range, but changed
        (good[:-1] + bytes([good[-1] ^ 1]), "checksum"),
    ]
    for blob, fragment in cases:
        s.messages.clear()
        assert _restore_status(s, blob) == ERROR, fragment
        assert _logged(s, ERROR, "serialized state is corrupt", fragment), (fragment, s.messages)
    # none was applied: the instance still has the state of before
    assert s.get_real("tau1")[0] == tau1 and s.get_int("status")[0] == 0
    s.free()


def _fnv1a(data: bytes) -> bytes:
    h = 14695981039346656037
    for c in data:
        h = ((h ^ c) * 1099511628211) & (2 ** 64 - 1)
    return struct.pack("<Q", h)


@pytest.mark.parametrize("version", [2, 3])
def test_a_restored_state_does_not_bring_its_own_parameter_checks(spec, fmus, version):
    """Defect (review): a blob whose parameters were each in range but T_min1 > T_max1, with the state's cached
    checks (p_ok) saying valid and a correct checksum, was restored and stepped as valid (status 32). The
    checks are rebuilt on restore: it steps INVALID_INPUT, as an instance given those parameters does."""
    s = Slave(fmus[(False, version)], "crafted")
    q0 = start_configuration(spec)
    t_min = (0.4375, 0.25, 0.125, 0.375, 0.0625, 0.3125)
    s.start(reals={"q1": q0[0], "q2": q0[1], **{f"T_min{i + 1}": x for i, x in enumerate(t_min)}})
    s.do_step(0.0, 1e-3)
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT == 0
    good = _blob(s)
    # par.T_min, the same in the state's packed copy p_seen and in its cached box p_box (lo = T_min where valid)
    limits = b"".join(_d(x) for x in t_min)
    assert good.count(limits) == 3
    crafted = good
    for _ in range(3):
        crafted = _patch(crafted, limits, _d(7.0))  # T_min1 = 7 > T_max1 = 5, the cached box's lo1 too
    assert crafted.count(_d(0.4375)) == 1
    crafted = _patch(crafted, _d(0.4375), _d(7.0))  # the broadcast scalar T_min: the largest T_min<i>
    crafted = crafted[:-8] + _fnv1a(crafted[:-8])
    s.messages.clear()
    assert _restore_status(s, crafted) == OK, s.messages
    assert s.get_real("T_min1")[0] == 7.0
    s.do_step(1e-3, 1e-3)
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_a_restored_state_does_not_bring_its_own_safe_box(spec, fmus, version):
    """The box a safe tension stays in is cached in the state (p_box) beside the checks: a blob whose copy of it
    alone was raised above every limit (checksum correct) is restored with the box rebuilt from its parameters, so a
    bad sample's tension is the one the untouched blob gives, below that forged floor."""
    s = Slave(fmus[(False, version)], "safebox")
    q0 = start_configuration(spec)
    t_min = (0.4375, 0.25, 0.125, 0.375, 0.0625, 0.3125)
    s.start(reals={"q1": q0[0], "q2": q0[1], **{f"T_min{i + 1}": x for i, x in enumerate(t_min)}})
    s.do_step(0.0, 1e-3)
    good = _blob(s)
    limits = b"".join(_d(x) for x in t_min)
    assert good.count(limits) == 3  # par.T_min, p_seen, p_box's lower ends
    crafted = _patch(good, limits, b"".join(_d(4.5) for _ in t_min), occurrence=2)
    crafted = crafted[:-8] + _fnv1a(crafted[:-8])

    def bad_sample_tension(blob: bytes) -> np.ndarray:
        assert _restore_status(s, blob) == OK, s.messages
        s.set_real({"q1": float("nan")})
        s.do_step(1e-3, 1e-3)
        assert s.get_int("status")[0] & STATUS_INVALID_INPUT
        return np.array(s.get_real(*[f"T{i}" for i in range(1, 7)]))

    forged, untouched = bad_sample_tension(crafted), bad_sample_tension(good)
    assert np.all(forged < 4.5), forged
    assert np.array_equal(forged, untouched)
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_mutated_plant_blobs_are_refused(spec, fmus, version):
    """Defect: a plant blob with q = inf was restored and returned inf with OK."""
    s = Slave(fmus[(True, version)], "plantblob")
    s.start()
    s.set_real({f"T{i}": 1.0 + 0.5 * i for i in range(1, 7)})
    for k in range(5):
        s.do_step(k * 1e-3, 1e-3)
    q1 = s.get_real("q1")[0]
    good = _blob(s)
    assert _restore_status(s, good) == OK
    for value in (math.inf, math.nan):
        assert _restore_status(s, _patch(good, _d(q1), _d(value))) == ERROR
        assert _logged(s, ERROR, "serialized state is corrupt (q =")
    assert s.get_real("q1")[0] == q1
    s.free()


def test_an_absurd_flywheel_in_the_c_state_is_flagged_once_then_emptied(spec, lib):
    """Defect: qf = 1e30 in the state gave status 4 on every sample after."""
    c = _ctl(spec, lib)
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    c.state.qf[0] = 1e30
    assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT
    assert 0.5 * np.dot(c.qf, c.qf) <= FLYWHEEL_ENERGY_FACTOR
    assert not c.step(q, dq, 1e-3) & BAD


# ---- 10. FMU time overflow ------------------------------------------------------------------------------

@pytest.mark.parametrize("plant", [False, True], ids=["controller", "plant"])
@pytest.mark.parametrize("version", [2, 3])
def test_a_step_ending_at_a_non_finite_time_is_refused(fmus, plant, version):
    """Defect: doStep(0, 1e308) then doStep(1e308, 1e308) returned OK with time = inf, after which
    doStep(t = 0) was accepted."""
    s = Slave(fmus[(plant, version)], "time")
    s.start()  # the plant at rest without tension stays finite over any step
    assert _do_step(s, 0.0, 1e308) == (OK if plant else WARNING)  # the controller warns: h > h_max
    assert _do_step(s, 1e308, 1e308) == ERROR
    assert _logged(s, ERROR, "DoStep", "not finite")
    assert s.get_real("time")[0] == 1e308
    assert _do_step(s, 0.0, 1e-3) == ERROR
    s.free()


# ---- 11. every Error comes with a message ----------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_null_arguments_of_the_fmu_state_functions_are_logged(fmus, version):
    s = Slave(fmus[(False, version)], "nulls")
    s.start()
    f = s.fmu
    if version == 2:
        state = f.getFMUstate()
        assert s.status_of(lambda: f.fmi2SerializedFMUstateSize(f.component, state, None)) == ERROR
        assert _logged(s, ERROR, "fmi2SerializedFMUstateSize", "size")
        blob = f.serializeFMUstate(state)
        buf = ctypes.create_string_buffer(blob, len(blob))
        assert s.status_of(lambda: f.fmi2DeSerializeFMUstate(f.component, buf, len(blob), None)) == ERROR
        assert _logged(s, ERROR, "fmi2DeSerializeFMUstate", "FMUstate")
        assert s.status_of(lambda: f.fmi2DeSerializeFMUstate(f.component, None, len(blob),
                                                            ctypes.byref(ctypes.c_void_p()))) == ERROR
        assert _logged(s, ERROR, "fmi2DeSerializeFMUstate", "serializedState")
    else:
        state = f.getFMUState()
        assert s.status_of(lambda: f.fmi3SerializedFMUStateSize(f.component, state, None)) == ERROR
        assert _logged(s, ERROR, "fmi3SerializedFMUStateSize", "size")
        blob = f.serializeFMUState(state)
        buf = (ctypes.c_ubyte * len(blob)).from_buffer_copy(blob)
        assert s.status_of(lambda: f.fmi3DeserializeFMUState(f.component, buf, len(blob), None)) == ERROR
        assert _logged(s, ERROR, "fmi3DeserializeFMUState", "FMUState")
        assert s.status_of(lambda: f.fmi3GetNumberOfContinuousStates(f.component, None)) == ERROR
        assert _logged(s, ERROR, "fmi3GetNumberOfContinuousStates", "NULL")
    s.free()


# ---- 12. a failed init stays visible -------------------------------------------------------------------

def test_a_failed_c_init_keeps_every_step_invalid_until_an_init_succeeds(spec, lib):
    """Defect: m_f = 1e-300: init returned 4 with the flywheel at rest, but the following steps returned 0."""
    c = CController(spec, lib)
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    c.params.m_f = 1e-300
    assert c.init(q, dq) & STATUS_INVALID_INPUT and c.state.ready == 0.0
    c.params.m_f = 1.0  # fixing the parameter is not enough: the flywheel was never started
    for _ in range(3):
        assert c.step(q, dq, 1e-3) & STATUS_INVALID_INPUT
        assert _in_box(c.T, 0.0, 5.0)
        np.testing.assert_allclose(c.output.tau[:], 0.0, atol=1e-12)  # the zero-torque safe tension
    assert c.init(q, dq) == 0 and c.state.ready == 1.0
    assert c.step(q, dq, 1e-3) == 0
    # a state that was never initialised (zeroed) is not ready either
    fresh = CController(spec, lib)
    assert fresh.step(q, dq, 1e-3) & STATUS_INVALID_INPUT


@pytest.mark.parametrize("version", [2, 3])
def test_a_failed_fmu_init_is_an_error(spec, fmus, version):
    """Defect: exitInitializationMode returned OK (with a warning) after a failed init."""
    s = Slave(fmus[(False, version)], "badinit")
    f = s.fmu
    if version == 2:
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
    else:
        f.enterInitializationMode(startTime=0.0)
    s.set_real({"dq1": math.nan})  # an input: accepted with a warning, the start then fails
    assert s.status_of(lambda: f.exitInitializationMode()) == ERROR
    assert _logged(s, ERROR, "ExitInitializationMode", "cannot start", "status 4")
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT  # getters still answer
    assert s.status_of(lambda: f.doStep(0.0, 1e-3)) == ERROR
    f.reset()
    s.start()
    assert s.get_int("status")[0] == 0
    s.free()


# ---- 13. outputs saturated and flagged, never silently zeroed --------------------------------------------

def test_a_torque_that_is_not_representable_is_never_silently_zero(spec, lib):
    """Defect: fixed mode with gamma near 1e37.45: |A T| > 1e38 was output as tau = 0 with status 32 only."""
    q, dq = start_configuration(spec), np.array([0.3, -0.2])
    A = np.array(Controller(spec).model.functions()["structure"](q))
    for k in np.arange(36.0, 38.5, 0.05):
        c = _ctl(spec, lib)
        c.params.gamma_nominal = 10.0 ** k
        status = c.step(q, dq, 1e-3)
        tau = np.array(c.output.tau[:])
        assert np.all(np.abs(tau) <= OUTPUT_MAX)
        if not status & BAD:
            np.testing.assert_allclose(tau, A @ c.T, rtol=1e-9)
        else:
            assert status & STATUS_INVALID_INPUT


def test_energies_above_the_output_range_are_saturated_not_zeroed(spec, lib):
    """Defect: E_aug and E_field above 1e38 were output as 0 (E_aug with status 16 only)."""
    c = _ctl(spec, lib)
    status = c.step(np.array([0.7, 1.0]), np.array([1e20, 0.0]), 1e-3)
    assert status & STATUS_INVALID_INPUT and c.output.E_aug == OUTPUT_MAX
    # links of 1e40 kg: V^T M V / 2 ~ 1e40 x the seed's, finite in double but beyond the output range
    heavy = dataclasses.replace(spec, links=tuple(dataclasses.replace(link, mass=1e40, inertia=1e40)
                                                  for link in spec.links))
    ctl = Controller(heavy)
    q = start_configuration(spec)
    e_field = float(ctl.field_function(q, parameter_vector_default(heavy))[2])
    assert OUTPUT_MAX < e_field < math.inf
    lengths = np.array(ctl.model.functions()["lengths"](q)).ravel()
    out = ctl.step(q=q, dq=np.zeros(2), qf=np.full(4, 0.5), Ef=-1.0, l_prev=lengths, T_hold=np.full(6, 2.5),
                   h=1e-3, p=parameter_vector_default(heavy))
    assert int(out["status"]) & STATUS_EBAR_TOO_SMALL and float(out["E_field"]) == OUTPUT_MAX


# ---- 9. fixed mode's clip tolerance follows the box width ------------------------------------------------

def test_a_tiny_box_still_reports_a_limit_violation(spec, lib):
    """Defect: box [0, 2.1e-10] N: a tension of -6.5e-11 N passed with status 0 (absolute 1e-9 N tolerance)."""
    c = _ctl(spec, lib, dq=(0.0, 0.0))
    c.params.T_max[:] = [2.1e-10] * 6
    c.params.gamma_nominal = 0.0
    c.params.tension_distribution = 0  # the paper's line (the whole null space finds a tension in this box)
    q = np.array([1.47125426, 0.31704293])
    status = c.step(q, np.zeros(2), 1e-3)
    assert c.T.min() < -1e-11  # the law's tension leaves the box ...
    assert status & STATUS_LIMITS_VIOLATED  # ... and is reported
    # on an ordinary box, round-off below 1e-9 N is not a violation: the default run is clean
    c = _ctl(spec, lib)
    assert c.step(start_configuration(spec), np.array([0.3, -0.2]), 1e-3) == 0


# ---- FMU polish -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_model_description_polish(spec, fmus, version):
    path = fmus[(False, version)]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    by_name = {v.name: v for v in md.modelVariables}
    assert md.defaultExperiment.tolerance is not None and float(md.defaultExperiment.tolerance) > 0.0
    for name, items in (("gamma_mode", ["fixed", "adaptive"]), ("energy_guard", ["off", "on"]),
                        ("flywheel_update", ["euler", "energy"])):
        v = by_name[name]
        assert v.type == "Enumeration" and [item.name for item in v.declaredType.items] == items
    desc = by_name["status"].description
    assert "bit field" in desc and all(f"{bit} " in desc for bit in (1, 2, 4, 8, 16, 32, 64))
    # the seed's limits as scalars and per cable
    assert {"T_min", "T_max", "T_min1", "T_max6"} <= set(by_name)


def test_broadcast_limit_names_do_not_depend_on_the_limits(spec, tmp_path):
    """Defect: per-cable limits in the spec turned T_max into T_max1..n, so start_values={'T_max': ...} failed."""
    limited = dataclasses.replace(spec, T_min=(0.0, 0.0, 0.0, 0.0, 0.0, 1.0), T_max=(3.0, 5.0, 5.0, 5.0, 5.0, 5.0))
    path = build_fmu(limited, tmp_path, fmi_version=3)
    assert validate_fmu(str(path)) == []
    res = simulate_fmu(str(path), stop_time=0.003, start_values={"T_max": 4.0, "T_min": 0.5})
    assert len(res) > 0 and np.all(np.isfinite(np.array([res[f"T{i}"] for i in range(1, 7)])))
    s = Slave(path, "broadcast")
    s.start()
    assert s.get_real("T_min", "T_max").tolist() == [1.0, 3.0]  # the tightest cable
    s.set_real({"T_max": 3.0})  # the value it reads: per-cable limits stay
    assert s.get_real("T_max2")[0] == 5.0
    s.set_real({"T_max": 4.5})  # another value: every cable
    assert s.get_real(*[f"T_max{i}" for i in range(1, 7)]).tolist() == [4.5] * 6
    s.set_real({"T_max3": 4.0})
    assert s.get_real("T_max")[0] == 4.0
    s.free()


@pytest.mark.parametrize("robot", ["seed", "arm3c8"])
def test_default_wall_is_tangent_to_the_robots_own_path_on_the_base_side(robot, specs):
    spec = specs[robot]
    wall = wall_defaults(spec)
    values = dict(spec.field.params)
    n = np.array([wall["wall_nx"], wall["wall_ny"]])
    centre = np.array([values["center_x"], values["center_y"]])
    assert not wall["wall_enabled"] and np.linalg.norm(n) == pytest.approx(1.0)
    np.testing.assert_allclose(n, centre / np.linalg.norm(centre))  # base -> path centre
    path = field_class(spec.field.kind).path_points(values, 3600)
    d = path @ n - wall["wall_offset"]
    assert d.min() >= -1e-8 and d.min() <= 1e-6  # touches the path, does not cut into it
    assert wall["wall_offset"] > 0.0  # the base (origin) is behind the wall
    assert wall["wall_offset"] == pytest.approx(centre @ n - values["radius"], abs=1e-7)
    md = render_fmu(spec, 2, plant=True)["modelDescription.xml"]
    assert "tangent to the task path" in md


def test_generated_c_stays_clean_and_keeps_the_interface(spec, tmp_path):
    """The hardened kernels still build with -std=c99 -pedantic -Wall -Wextra -Werror in both precisions
    (build_shared fails on any diagnostic) and the parameter vector matches the C struct."""
    write_files(render_controller(spec), tmp_path)
    for use_float in (False, True):
        from pvfc.codegen.cbuild import BuildOptions

        lib = build_shared(spec, tmp_path, tmp_path / f"lib{int(use_float)}.so", BuildOptions(use_float=use_float))
        c = CController(spec, lib, use_float=use_float)
        c.set_parameter_vector(np.array(parameter_vector_default(spec)))
        assert c.init(start_configuration(spec), np.zeros(2)) == 0
        assert c.params.h_max == pytest.approx(parameter_vector_default(spec)[parameter_slices(spec)["h_max"]][0])
