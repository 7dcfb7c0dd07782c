"""One interface table: a port added to a copy of modeling.interface reaches every layer (the CasADi
Function, the C struct and its wiring, the compiled C, the ctypes mirror, the runtime's records, the
FMU's variables and modelDescription, the CSV columns)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pvfc.codegen.cbuild import CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.modeling import interface as itf
from pvfc.modeling.controller import Controller
from pvfc.modeling.interface import output_variables
from pvfc.modeling.start import start_configuration

EXTRA = itf.Port("E_twice", "1", "J", "twice the augmented energy (a port added in a test)")


@pytest.fixture
def extended(monkeypatch):
    """The step's output table with one more port before the status, and its value in the controller."""
    outputs = list(itf.STEP_OUTPUTS)
    outputs.insert(itf.index(itf.STEP_OUTPUTS, "status"), EXTRA)
    monkeypatch.setattr(itf, "STEP_OUTPUTS", tuple(outputs))
    monkeypatch.setattr(Controller, "extra_step_values",
                        lambda self, law, books, values: {"E_twice": 2.0 * values["E_aug"]})


def test_a_new_port_reaches_every_layer(extended, seed_spec, tmp_path):
    spec = seed_spec
    ctl = Controller(spec)
    # CasADi
    assert "E_twice" in ctl.step.name_out()
    # C: the struct member, the wiring, a strict build, the ctypes mirror and the value
    files = render_controller(spec, ctl)
    assert "seed_real E_twice;" in files["seed_pvfc.h"]
    assert "= &out->E_twice;" in files["seed_pvfc.c"]
    write_files(files, tmp_path)
    c = CController(spec, build_shared(spec, tmp_path, tmp_path / "lib.so"))
    q = start_configuration(spec)
    c.init(q, np.zeros(spec.nq))
    c.step(q, np.array([0.1, -0.2]), 1e-3)
    assert c.output.E_twice == pytest.approx(2.0 * c.output.E_aug, rel=1e-15)
    # runtime records, FMU variables and modelDescription, CSV columns
    from pvfc.fmu.render import render_fmu
    from pvfc.fmu.variables import controller_variables
    from pvfc.runtime.backends import record_keys
    from pvfc.runtime.outputs import csv_columns

    assert "E_twice" in record_keys()
    assert "E_twice" in [v.name for v in output_variables(spec)]
    fmu_var = next(v for v in controller_variables(spec) if v.name == "E_twice")
    assert fmu_var.causality == "output" and fmu_var.field == "out.E_twice"
    assert 'name="E_twice"' in render_fmu(spec, 3, False)["modelDescription.xml"]
    assert "E_twice" in csv_columns(spec)


def test_the_table_drives_the_c_struct_order(seed_spec, c_libraries):
    """Without changes: the ctypes mirror's members are the output ports, in the table's order."""
    c = CController(seed_spec, c_libraries[("seed", "double")])
    assert [f[0] for f in c.Output._fields_] == [p.name for p in itf.output_ports()]
    assert [f[0] for f in c.State._fields_] == [p.name for p in itf.STATE]
    assert list(Controller(seed_spec).step.name_out()) == itf.names(itf.STEP_OUTPUTS)


def test_a_port_without_a_value_is_refused(monkeypatch, seed_spec):
    monkeypatch.setattr(itf, "STEP_OUTPUTS", (*itf.STEP_OUTPUTS, EXTRA))
    with pytest.raises(KeyError, match="E_twice"):
        Controller(seed_spec).step  # noqa: B018


@pytest.mark.parametrize("robot", ["seed", "spatial8"])
def test_the_plant_and_wall_tables_drive_the_plant_fmu_and_the_wall_vector(robot, specs):
    from pvfc.fmu.variables import WALL_FMU_NAMES, plant_variables, wall_fmu_names
    from pvfc.modeling.plant import WALL_PARAMS, wall_values
    from pvfc.runtime.scenario import Wall

    spec = specs[robot]
    v = plant_variables(spec)
    expanded = {"input": [], "output": []}
    for causality, ports in (("input", itf.PLANT_INPUTS), ("output", itf.plant_outputs(spec))):
        for p in ports:
            n = p.dim(spec)
            expanded[causality] += [p.name] if n == 1 else [f"{p.name}{i + 1}" for i in range(n)]
    assert [x.name for x in v if x.causality == "input"] == expanded["input"]
    assert [x.name for x in v if x.causality == "output"] == expanded["output"]
    assert ("z" in expanded["output"]) == (spec.space == 3)
    assert list(WALL_PARAMS) == itf.names(itf.WALL)
    assert list(WALL_FMU_NAMES) == [itf.fmu_name(p) for p in itf.WALL]
    exposed = [x.name for x in v if x.name in WALL_FMU_NAMES]
    assert exposed == list(wall_fmu_names(spec)) == [n for n in WALL_FMU_NAMES if n != "wall_nz" or spec.space == 3]
    w = wall_values(Wall.from_line((1.0, 1.0, 1.0), k=100.0, d=20.0).vector())
    assert (w["wall_k"], w["wall_d"], w["wall_enabled"], w["wall_nz"]) == (100.0, 20.0, 1.0, 0.0)


def test_an_extra_port_from_the_delivered_tension_is_refused_with_a_reason(monkeypatch, seed_spec):
    """A port computed from T would carry the law's tension on a bad sample (the safe kernel replaces T after
    the law kernel): building the kernels says so instead of generating code that disagrees with CasADi."""
    outputs = list(itf.STEP_OUTPUTS)
    outputs.insert(itf.index(itf.STEP_OUTPUTS, "status"), EXTRA)
    monkeypatch.setattr(itf, "STEP_OUTPUTS", tuple(outputs))
    monkeypatch.setattr(Controller, "extra_step_values",
                        lambda self, law, books, values: {EXTRA.name: ca.sum1(values["T"])})
    with pytest.raises(ValueError, match="uses 'T', which the safe kernel replaces"):
        _ = Controller(seed_spec).kernels
