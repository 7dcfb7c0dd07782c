"""The FMU variable lists (controller and plant), derived from pvfc.modeling.variables.

One list drives modelDescription.xml (FMI 2 and 3), the value-reference enum and the
C variable table of the adapter, so they cannot drift apart. Value reference == index in
the list; 0 is the independent variable `time`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pvfc.modeling.plant import WALL_PARAMS
from pvfc.modeling.spec import RobotSpec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import input_variables, output_variables, parameter_variables

# Fixed parameters define the flywheel's starting energy; changing them mid-run would
# silently break E_aug = Ebar, so they can only be set before exitInitializationMode.
FIXED_CONTROLLER_PARAMETERS = ("Ebar", "m_f")

# SI base-unit exponents of every unit an FMU variable may carry (FMI <BaseUnit>).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
}


class FmuVariableError(ValueError):
    pass


@dataclass(frozen=True)
class FmuVariable:
    vr: int
    name: str
    type: str          # "Real" | "Integer" | "Boolean"
    causality: str     # "independent" | "parameter" | "input" | "output"
    variability: str   # "continuous" | "discrete" | "fixed" | "tunable"
    unit: str          # "" when dimensionless by nature (flags, counts)
    description: str
    start: float | int | bool | None
    field: str         # ModelData member holding the value ("" for time)
    min: int | None = None
    max: int | None = None

    @property
    def start_xml(self) -> str:
        if self.type == "Boolean":
            return "true" if self.start else "false"
        if self.type == "Integer":
            return str(int(self.start))
        return repr(float(self.start))


def _add(out: list[FmuVariable], **kw) -> None:
    out.append(FmuVariable(vr=len(out), **kw))


def _time(out: list[FmuVariable]) -> None:
    _add(out, name="time", type="Real", causality="independent", variability="continuous", unit="s",
         description="simulation time", start=None, field="")


def controller_variables(spec: RobotSpec) -> tuple[FmuVariable, ...]:
    """time, inputs q, dq, the outputs of DESIGN.md section 7, then the parameters."""
    out: list[FmuVariable] = []
    _time(out)
    m = spec.nq
    q0 = start_configuration(spec)
    for i, v in enumerate(input_variables(spec)):
        idx = i % m
        member = f"q[{idx}]" if i < m else f"dq[{idx}]"
        start = float(q0[idx]) if i < m else 0.0
        _add(out, name=v.name, type="Real", causality="input", variability="continuous", unit=v.unit,
             description=v.description, start=start, field=member)
    n = spec.nt
    for i, v in enumerate(output_variables(spec)):
        if v.name == "status":
            member, typ, var = "status", "Integer", "discrete"
        elif i < n:
            member, typ, var = f"out.T[{i}]", "Real", "continuous"
        elif i < n + m:
            member, typ, var = f"out.tau[{i - n}]", "Real", "continuous"
        elif v.name.endswith(("_lo", "_hi")):  # the two ends of an interval: out.gamma_paper[0], [1]
            member, typ, var = f"out.{v.name[:-3]}[{int(v.name.endswith('_hi'))}]", "Real", "continuous"
        else:
            member, typ, var = f"out.{v.name}", "Real", "continuous"
        _add(out, name=v.name, type=typ, causality="output", variability=var, unit=v.unit,
             description=v.description, start=None, field=member)
    limits = {"T_min": spec.T_min, "T_max": spec.T_max}
    for v in parameter_variables(spec):
        variability = "fixed" if v.name in FIXED_CONTROLLER_PARAMETERS else "tunable"
        if v.size > 1 and len(set(limits[v.name])) > 1:
            # Per-cable limits in the spec: one FMU parameter per cable (T_min1..T_minn), so that
            # setting every parameter to its start value, as importers do, changes nothing.
            for i, value in enumerate(limits[v.name]):
                _add(out, name=f"{v.name}{i + 1}", type="Real", causality="parameter", variability=variability,
                     unit=v.unit, description=f"{v.description}, cable {i + 1}", start=float(value),
                     field=f"par.{v.name}[{i}]")
            continue
        if v.size > 1:
            # DESIGN.md section 7: one FMU scalar per limit, broadcast to every cable when set.
            member, desc = v.name, f"{v.description}, every cable"
        else:
            member, desc = f"par.{v.name}", v.description
        if v.integer:
            _add(out, name=v.name, type="Integer", causality="parameter", variability=variability, unit="",
                 description=desc, start=int(round(v.default)), field=member, min=0, max=1)
        else:
            _add(out, name=v.name, type="Real", causality="parameter", variability=variability, unit=v.unit,
                 description=desc, start=float(v.default), field=member)
    result = tuple(out)
    check_units(result)
    return result


# Seed wall of DESIGN.md section 6: the line x + y = 1, free space where x + y > 1.
WALL_DEFAULTS = {"wall_enabled": False, "wall_nx": 1.0, "wall_ny": 1.0, "wall_offset": 1.0 / math.sqrt(2.0),
                 "k_e": 100.0, "d_e": 20.0}
WALL_DESCRIPTIONS = {
    "wall_enabled": ("", "compliant wall on"),
    "wall_nx": ("1", "wall normal, x (into free space; normalised inside)"),
    "wall_ny": ("1", "wall normal, y"),
    "wall_offset": ("m", "wall line n.x = offset, n the unit normal (x + y = 1: 1/sqrt(2))"),
    "k_e": ("N/m", "wall stiffness k_e"),
    "d_e": ("N.s/m", "wall damping d_e"),
}
# FMU names of the CasADi wall vector entries, in the order of pvfc.modeling.plant.WALL_PARAMS.
WALL_FMU_NAMES = ("wall_enabled", "wall_nx", "wall_ny", "wall_offset", "k_e", "d_e")
assert len(WALL_FMU_NAMES) == len(WALL_PARAMS)

PLANT_MAX_SUBSTEPS = 100000


def plant_variables(spec: RobotSpec) -> tuple[FmuVariable, ...]:
    """time, inputs T, outputs q, dq, x, y, energies, then wall and start-state parameters."""
    out: list[FmuVariable] = []
    _time(out)
    m, n = spec.nq, spec.nt
    for i in range(n):
        _add(out, name=f"T{i + 1}", type="Real", causality="input", variability="continuous", unit="N",
             description=f"tension of cable {i + 1} (held over the step)", start=0.0, field=f"T[{i}]")
    for i in range(m):
        _add(out, name=f"q{i + 1}", type="Real", causality="output", variability="continuous", unit="rad",
             description=f"joint angle {i + 1} (relative)", start=None, field=f"q[{i}]")
    for i in range(m):
        _add(out, name=f"dq{i + 1}", type="Real", causality="output", variability="continuous", unit="rad/s",
             description=f"joint velocity {i + 1}", start=None, field=f"dq[{i}]")
    for axis in ("x", "y"):
        _add(out, name=axis, type="Real", causality="output", variability="continuous", unit="m",
             description=f"end-effector position, {axis}", start=None, field=axis)
    _add(out, name="E_robot", type="Real", causality="output", variability="continuous", unit="J",
         description="kinetic energy of the robot", start=None, field="E_robot")
    _add(out, name="E_wall", type="Real", causality="output", variability="continuous", unit="J",
         description="potential energy stored in the wall", start=None, field="E_wall")
    for name in WALL_FMU_NAMES:
        unit, desc = WALL_DESCRIPTIONS[name]
        if name == "wall_enabled":
            _add(out, name=name, type="Boolean", causality="parameter", variability="tunable", unit="",
                 description=desc, start=WALL_DEFAULTS[name], field=name)
        else:
            _add(out, name=name, type="Real", causality="parameter", variability="tunable", unit=unit,
                 description=desc, start=WALL_DEFAULTS[name], field=name)
    q0 = start_configuration(spec)
    for i in range(m):
        _add(out, name=f"q0_{i + 1}", type="Real", causality="parameter", variability="fixed", unit="rad",
             description=f"start joint angle {i + 1} (default: the start of {spec.source})",
             start=float(q0[i]), field=f"q0[{i}]")
    for i in range(m):
        _add(out, name=f"dq0_{i + 1}", type="Real", causality="parameter", variability="fixed", unit="rad/s",
             description=f"start joint velocity {i + 1}", start=0.0, field=f"dq0[{i}]")
    _add(out, name="substeps", type="Integer", causality="parameter", variability="fixed", unit="",
         description="RK4 steps per communication step", start=1, field="substeps", min=1,
         max=PLANT_MAX_SUBSTEPS)
    result = tuple(out)
    check_units(result)
    return result


def check_units(variables: tuple[FmuVariable, ...]) -> None:
    for v in variables:
        if v.unit and v.unit not in UNITS:
            raise FmuVariableError(f"FMU variable {v.name}: unit {v.unit!r} has no SI definition in "
                                   f"pvfc.fmu.variables.UNITS")


def used_units(variables: tuple[FmuVariable, ...]) -> list[tuple[str, dict[str, int]]]:
    names = sorted({v.unit for v in variables if v.unit})
    return [(u, UNITS[u]) for u in names]
