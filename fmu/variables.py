"""The FMU variable lists (controller and plant), derived from pvfc.modeling.variables.

One list drives modelDescription.xml (FMI 2 and 3), the value-reference enum and the
C variable table of the adapter, so they cannot drift apart. Value reference == index in
the list; 0 is the independent variable `time`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvfc.modeling import interface as itf
from pvfc.modeling.fields import field_class
from pvfc.modeling.interface import output_variables
from pvfc.modeling.plant import WALL_PARAMS
from pvfc.modeling.spec import RobotSpec, coordinates
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import input_variables, parameter_variables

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
    "m/s": {"m": 1, "s": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
}


# Enumeration types of the switch parameters (FMI 2 <SimpleType><Enumeration>, FMI 3 <EnumerationType>):
# parameter name -> (type name, ((item, value, description), ...)). Values are the C parameter's.
ENUMERATIONS: dict[str, tuple[str, tuple[tuple[str, int, str], ...]]] = {
    "gamma_mode": ("GammaMode", (("fixed", 0, "gamma = gamma_nominal (the paper)"),
                                 ("adaptive", 1, "gamma clamped into the box interval"))),
    "tension_distribution": ("TensionDistribution", (
        ("paper", 0, "the paper's: one point of the null space (T0 + A^+(tau - A T0) + gamma A^+ tau_R)"),
        ("null_space", 1, "the whole null space: a tension in the box whenever one delivers the wrench"))),
    "energy_guard": ("EnergyGuard", (("off", 0, "no cap on the augmented energy (the paper)"),
                                     ("on", 1, "augmented energy capped at Ebar at every sample"))),
    "flywheel_update": ("FlywheelUpdate", (("euler", 0, "explicit Euler (the paper)"),
                                           ("energy", 1, "the flywheel books the cables' work"))),
}


class FmuVariableError(ValueError):
    pass


@dataclass(frozen=True)
class FmuVariable:
    vr: int
    name: str
    type: str          # "Real" | "Integer" | "Boolean" | "Enumeration"
    causality: str     # "independent" | "parameter" | "input" | "output"
    variability: str   # "continuous" | "discrete" | "fixed" | "tunable"
    unit: str          # "" when dimensionless by nature (flags, counts)
    description: str
    start: float | int | bool | None
    field: str         # ModelData member holding the value ("" for time)
    min: float | int | None = None  # valid range (parameters): in modelDescription.xml, checked when set
    max: float | int | None = None
    declared_type: str = ""         # Enumeration: its type in ENUMERATIONS

    @property
    def start_xml(self) -> str:
        if self.type == "Boolean":
            return "true" if self.start else "false"
        if self.type in ("Integer", "Enumeration"):
            return str(int(self.start))
        return repr(float(self.start))

    def _xml_number(self, x: float | int) -> str:
        return str(int(x)) if self.type in ("Integer", "Enumeration") else repr(float(x))

    @property
    def min_c(self) -> str:
        return "0.0" if self.min is None else repr(float(self.min))

    @property
    def max_c(self) -> str:
        return "0.0" if self.max is None else repr(float(self.max))

    @property
    def min_xml(self) -> str:
        return self._xml_number(self.min)

    @property
    def max_xml(self) -> str:
        return self._xml_number(self.max)


def enumeration_types() -> list[tuple[str, tuple[tuple[str, int, str], ...]]]:
    return list(ENUMERATIONS.values())


def _add(out: list[FmuVariable], **kw) -> None:
    out.append(FmuVariable(vr=len(out), **kw))


def _time(out: list[FmuVariable]) -> None:
    _add(out, name="time", type="Real", causality="independent", variability="continuous", unit="s",
         description="simulation time", start=None, field="")


def controller_variables(spec: RobotSpec) -> tuple[FmuVariable, ...]:
    """time, inputs q, dq, the outputs (modeling.interface), then the parameters."""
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
    for v in output_variables(spec):
        if v.integer:  # the status bits: an Integer output next to the C struct's unsigned int
            member, typ, var = "status", "Integer", "discrete"
        else:
            member, typ, var = f"out.{v.member}", "Real", "continuous"
        _add(out, name=v.name, type=typ, causality="output", variability=var, unit=v.unit,
             description=v.description, start=None, field=member)
    limits = {"T_min": spec.T_min, "T_max": spec.T_max}
    # T_min / T_max are always one FMU scalar each, broadcast to every cable when set;
    # the per-cable limits T_min1..n / T_max1..n follow the other parameters. The scalar reads the
    # tightest per-cable value (largest T_min_i, smallest T_max_i), and setting it to the value it reads
    # changes nothing, so that setting every parameter to its start value, as importers do, in any order,
    # leaves per-cable limits of the spec as they are.
    tightest = {"T_min": max, "T_max": min}
    per_cable = []
    for v in parameter_variables(spec):
        variability = "fixed" if v.name in FIXED_CONTROLLER_PARAMETERS else "tunable"
        if v.size > 1:
            reads = "largest" if v.name == "T_min" else "smallest"
            _add(out, name=v.name, type="Real", causality="parameter", variability=variability, unit=v.unit,
                 description=f"{v.description}, every cable: setting it sets {v.name}1..{spec.nt} (unless it is set "
                             f"to the value it reads); it reads the {reads} of them",
                 start=float(tightest[v.name](limits[v.name])), field=v.name, min=v.min, max=v.max)
            per_cable.append(v)
        elif v.name in ENUMERATIONS:
            type_name, items = ENUMERATIONS[v.name]
            desc = f"{v.description}: " + ", ".join(f"{value} {item}" for item, value, _ in items)
            _add(out, name=v.name, type="Enumeration", causality="parameter", variability=variability, unit="",
                 description=desc, start=int(round(v.default)), field=f"par.{v.name}",
                 min=int(v.min), max=int(v.max), declared_type=type_name)
        else:
            _add(out, name=v.name, type="Real", causality="parameter", variability=variability, unit=v.unit,
                 description=v.description, start=float(v.default), field=f"par.{v.name}", min=v.min, max=v.max)
    for v in per_cable:
        variability = "fixed" if v.name in FIXED_CONTROLLER_PARAMETERS else "tunable"
        for i, value in enumerate(limits[v.name]):
            _add(out, name=f"{v.name}{i + 1}", type="Real", causality="parameter", variability=variability,
                 unit=v.unit, description=f"{v.description}, cable {i + 1}", start=float(value),
                 field=f"par.{v.name}[{i}]", min=v.min, max=v.max)
    result = tuple(out)
    check_units(result)
    return result


WALL_DESCRIPTIONS = {itf.fmu_name(p): (p.unit, p.description) for p in itf.WALL}
WALL_STIFFNESS, WALL_DAMPING = 100.0, 20.0
PLANT_PARAMETER_RANGES = {"k_e": (0.0, 1e9), "d_e": (0.0, 1e9)}


def wall_defaults(spec: RobotSpec) -> dict[str, float | bool]:
    """The plant FMU's default wall for this robot's own workspace: the line tangent to the task path on the
    side of the robot's base (joint 1, the origin), normal along base -> path centre, free space on the
    path's side. Enabled, it touches the path without cutting into it: contact only where the arm strays
    towards the base. Off by default. A spatial robot's default is the vertical plane on that line (nz = 0)."""
    fcls = field_class(spec.field.kind)
    values = dict(spec.field.params)
    centre = np.array([values["center_x"], values["center_y"]])
    dist = float(np.hypot(*centre))
    normal = centre / dist if dist > 0.0 else np.array([1.0, 0.0])
    points = fcls.path_points(values, 20000)[:, :2]  # the wall is vertical: x, y
    offset = float(np.min(points @ normal))  # support line of the sampled path (sampling error < 2e-8 R)
    return {"wall_enabled": False, "wall_nx": float(normal[0]), "wall_ny": float(normal[1]), "wall_nz": 0.0,
            "wall_offset": offset, "k_e": WALL_STIFFNESS, "d_e": WALL_DAMPING}


# FMU names of the CasADi wall vector entries, in the order of pvfc.modeling.plant.WALL_PARAMS.
WALL_FMU_NAMES = tuple(itf.fmu_name(p) for p in itf.WALL)
assert len(WALL_FMU_NAMES) == len(WALL_PARAMS)


def wall_fmu_names(spec: RobotSpec) -> tuple[str, ...]:
    """The wall parameters of this robot's plant FMU (a planar robot's has no wall_nz)."""
    return tuple(itf.fmu_name(p) for p in itf.wall_ports(spec))

PLANT_MAX_SUBSTEPS = 100000


def _coordinate_text(spec: RobotSpec, i: int, rate: bool) -> str:
    """The words of coordinate i (modeling.spec.coordinates), or of its rate."""
    text = coordinates(spec)[i][0]
    return f"rate of {text}" if rate else text


def plant_variables(spec: RobotSpec) -> tuple[FmuVariable, ...]:
    """time, inputs T, outputs q, dq, the task point's x, y (and z in 3-D), energies, then wall and
    start-state parameters."""
    out: list[FmuVariable] = []
    _time(out)
    m = spec.nq
    # inputs and outputs from the plant's port table: arrays as <name>1..n (C member <name>[i])
    for causality, ports in (("input", itf.PLANT_INPUTS), ("output", itf.plant_outputs(spec))):
        for port in ports:
            width = port.dim(spec)
            element = {"nt": "cable", "nq": "joint"}.get(port.size, "")
            for i in range(width):
                name, field = (port.name, port.name) if width == 1 else (f"{port.name}{i + 1}", f"{port.name}[{i}]")
                if port.size == "nq":  # each coordinate its own words: an angle, or a platform's position
                    desc = _coordinate_text(spec, i, rate=port.name == "dq")
                else:
                    desc = port.description if width == 1 else f"{port.description}, {element} {i + 1}"
                _add(out, name=name, type="Real", causality=causality, variability="continuous",
                     unit=itf.element_unit(spec, port, i),
                     description=desc, start=0.0 if causality == "input" else None, field=field)
    defaults = wall_defaults(spec)
    shape = "line" if spec.space == 2 else "vertical plane on the line"
    placement = (f" (default: the {shape} tangent to the task path of {spec.source} on the side of the base, "
                 f"normal along base -> path centre: {defaults['wall_nx']:.6g} x + {defaults['wall_ny']:.6g} y = "
                 f"{defaults['wall_offset']:.6g})")
    for name in wall_fmu_names(spec):
        unit, desc = WALL_DESCRIPTIONS[name]
        if name in ("wall_nx", "wall_ny", "wall_nz", "wall_offset"):
            desc += placement
        if name == "wall_enabled":
            _add(out, name=name, type="Boolean", causality="parameter", variability="tunable", unit="",
                 description=desc, start=defaults[name], field=name)
        else:
            lo, hi = PLANT_PARAMETER_RANGES.get(name, (None, None))
            _add(out, name=name, type="Real", causality="parameter", variability="tunable", unit=unit,
                 description=desc, start=defaults[name], field=name, min=lo, max=hi)
    q0 = start_configuration(spec)
    units = [unit for _, unit in coordinates(spec)]
    for i in range(m):
        _add(out, name=f"q0_{i + 1}", type="Real", causality="parameter", variability="fixed", unit=units[i],
             description=f"start {_coordinate_text(spec, i, rate=False)} (default: the start of {spec.source})",
             start=float(q0[i]), field=f"q0[{i}]")
    for i in range(m):
        _add(out, name=f"dq0_{i + 1}", type="Real", causality="parameter", variability="fixed",
             unit=f"{units[i]}/s", description=f"start {_coordinate_text(spec, i, rate=True)}", start=0.0,
             field=f"dq0[{i}]")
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
