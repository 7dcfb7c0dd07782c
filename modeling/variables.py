"""The one variable list of the controller interface.

The C parameter struct, the CasADi parameter vector, the FMU value references and
modelDescription.xml, and the generated API docs are all rendered from `controller_variables`,
so they cannot drift apart.
"""
from __future__ import annotations

from dataclasses import dataclass

from .fields import field_class
from .spec import RobotSpec

# Status bits of the step function (DESIGN.md section 7, plus 32).
STATUS_GAMMA_SATURATED = 1
STATUS_TENSION_CLIPPED = 2
STATUS_INVALID_INPUT = 4
STATUS_SINGULAR = 8
STATUS_EBAR_TOO_SMALL = 16
STATUS_LIMITS_VIOLATED = 32  # fixed mode only: the law's tension leaves the box and is delivered unclipped
STATUS_ENERGY_EXCESS = 64    # the flywheel alone could not absorb the energy to remove: it was emptied

STATUS_BITS = (
    (STATUS_GAMMA_SATURATED, "GAMMA_SATURATED", "adaptive mode moved gamma off gamma_nominal"),
    (STATUS_TENSION_CLIPPED, "TENSION_CLIPPED", "no gamma >= 0 keeps the box; T was clipped into it"),
    (STATUS_INVALID_INPUT, "INVALID_INPUT", "NaN/Inf input or state, or a parameter out of range; safe tension held"),
    (STATUS_SINGULAR, "SINGULAR", "structure matrix A (or task Jacobian J) rank-deficient; safe tension held"),
    (STATUS_EBAR_TOO_SMALL, "EBAR_TOO_SMALL", "Ebar <= V^T M V / 2 here; safe tension held"),
    (STATUS_LIMITS_VIOLATED, "LIMITS_VIOLATED", "fixed mode: T outside [T_min, T_max] (delivered as computed)"),
    (STATUS_ENERGY_EXCESS, "ENERGY_EXCESS", "the robot alone holds more energy than the guard allows (or than the "
     "cables' work left in the flywheel); the flywheel was emptied, the law still runs"),
)
BAD_SAMPLE_MASK = STATUS_INVALID_INPUT | STATUS_SINGULAR | STATUS_EBAR_TOO_SMALL

# Sentinel for an unbounded end of a gamma interval: outputs stay finite.
GAMMA_UNBOUNDED = 1e30


@dataclass(frozen=True)
class Variable:
    name: str          # FMU name and C field name
    size: int          # 1 for scalars; n for per-cable arrays (C arrays; the FMU exposes one scalar)
    unit: str
    description: str
    default: float = 0.0
    integer: bool = False


def parameter_variables(spec: RobotSpec) -> tuple[Variable, ...]:
    """Tunable parameters, in the order of the CasADi parameter vector `p`."""
    c = spec.controller
    n = spec.nt
    common = [
        Variable("gamma_nominal", 1, "1", "nominal coupling gain gamma", c.gamma),
        Variable("gamma_mode", 1, "", "0 fixed (the paper), 1 adaptive (clamped into the box interval)",
                 0.0 if c.gamma_mode == "fixed" else 1.0, integer=True),
        Variable("Ebar", 1, "J", "augmented kinetic energy Ebar", c.Ebar),
        Variable("m_f", 1, "kg", "flywheel inertia per axis", c.m_f),
        Variable("T_min", n, "N", "lower cable tension limit", spec.T_min[0]),
        Variable("T_max", n, "N", "upper cable tension limit", spec.T_max[0]),
        Variable("energy_guard", 1, "", "1: the augmented energy at every sample is capped at Ebar (energy above "
                 "it is taken out of the flywheel); 0: no cap (the paper's law)", 1.0 if c.energy_guard else 0.0,
                 integer=True),
        Variable("flywheel_update", 1, "", "1: the flywheel books the work the cables did on the robot since the "
                 "previous sample (energy-consistent); 0: explicit Euler (the paper's)",
                 1.0 if c.flywheel_update == "energy" else 0.0, integer=True),
    ]
    fcls = field_class(spec.field.kind)
    values = dict(spec.field.params)
    common += [Variable(fp.name, 1, fp.unit, fp.description, values[fp.name]) for fp in fcls.params]
    return tuple(common)


def parameter_vector_default(spec: RobotSpec) -> list[float]:
    """Default parameter vector, per-cable limits expanded from the spec."""
    out: list[float] = []
    for v in parameter_variables(spec):
        if v.name == "T_min":
            out += list(spec.T_min)
        elif v.name == "T_max":
            out += list(spec.T_max)
        else:
            out.append(v.default)
    return out


def parameter_slices(spec: RobotSpec) -> dict[str, slice]:
    """Where each parameter sits in the packed parameter vector, in the list's order."""
    out, i = {}, 0
    for v in parameter_variables(spec):
        out[v.name] = slice(i, i + v.size)
        i += v.size
    return out


def parameter_index(spec: RobotSpec, name: str) -> int:
    """Position of parameter `name` (its first entry) in the packed parameter vector."""
    try:
        return parameter_slices(spec)[name].start
    except KeyError as exc:
        raise KeyError(f"no parameter {name!r} for robot {spec.name!r}") from exc


def parameter_size(spec: RobotSpec) -> int:
    return sum(v.size for v in parameter_variables(spec))


def input_variables(spec: RobotSpec) -> tuple[Variable, ...]:
    m = spec.nq
    return tuple([Variable(f"q{i + 1}", 1, "rad", f"joint angle {i + 1} (relative)") for i in range(m)]
                 + [Variable(f"dq{i + 1}", 1, "rad/s", f"joint velocity {i + 1}") for i in range(m)])


def output_variables(spec: RobotSpec) -> tuple[Variable, ...]:
    n, m = spec.nt, spec.nq
    return tuple(
        [Variable(f"T{i + 1}", 1, "N", f"tension of cable {i + 1}") for i in range(n)]
        + [Variable(f"tau{i + 1}", 1, "N.m", f"joint torque {i + 1} (= A T)") for i in range(m)]
        + [Variable("gamma", 1, "1", "gamma used in this sample"),
           Variable("gamma_min", 1, "1", "lower end of the exact box interval (-1e30: unbounded)"),
           Variable("gamma_max", 1, "1", "upper end of the exact box interval (+1e30: unbounded)"),
           Variable("E_aug", 1, "J", "augmented kinetic energy (robot + flywheel) after the energy guard"),
           Variable("status", 1, "", "bit flags: 1 gamma saturated, 2 tension clipped, 4 invalid input, "
                    "8 singular A, 16 Ebar too small, 32 limits violated (fixed mode), 64 energy excess",
                    integer=True),
           Variable("E_flywheel", 1, "J", "flywheel energy after the energy guard"),
           Variable("E_removed", 1, "J", "energy the guard took out of the flywheel at this sample"),
           Variable("E_field", 1, "J", "V^T M V / 2 at the sample (must stay below Ebar)"),
           Variable("gamma_paper_lo", 1, "1", "the paper's eq. (34) interval, lower end (necessary only)"),
           Variable("gamma_paper_hi", 1, "1", "the paper's eq. (34) interval, upper end"),
           Variable("gamma_ball_lo", 1, "1", "exact interval of the inscribed ball, lower end"),
           Variable("gamma_ball_hi", 1, "1", "exact interval of the inscribed ball, upper end")]
    )
