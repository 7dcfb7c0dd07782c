"""The one variable list of the controller interface.

The C parameter struct, the CasADi parameter vector, the FMU value references and
modelDescription.xml, and the generated API docs are all rendered from `controller_variables`,
so they cannot drift apart.

Every tunable parameter has one valid range, [min, max] inclusive (`parameter_range`): the spec parser
(modeling.spec), the FMU (min/max in modelDescription.xml, checked by setReal/setFloat64 and on restored
states) and the C step (status INVALID_INPUT, safe tension held) check exactly these numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

from .fields import field_params
from .ranges import FIELD_COORDINATE_RANGE as FIELD_COORDINATE_RANGE  # re-exported: the variable list's names
from .ranges import FIELD_POSITIVE_RANGE as FIELD_POSITIVE_RANGE
from .ranges import FLYWHEEL_ENERGY_FACTOR as FLYWHEEL_ENERGY_FACTOR
from .ranges import H_MAX_FACTOR as H_MAX_FACTOR
from .ranges import PARAMETER_RANGES as PARAMETER_RANGES
from .ranges import TENSION_MAX as TENSION_MAX
from .ranges import parameter_error as parameter_error
from .ranges import parameter_range
from .spec import RobotSpec, coordinates

# Status bits of the step function (docs/method.md).
STATUS_GAMMA_SATURATED = 1
STATUS_TENSION_CLIPPED = 2
STATUS_INVALID_INPUT = 4
STATUS_SINGULAR = 8
STATUS_EBAR_TOO_SMALL = 16
STATUS_LIMITS_VIOLATED = 32  # fixed mode only: the law's tension leaves the box and is delivered unclipped
STATUS_ENERGY_EXCESS = 64    # the flywheel alone could not absorb the energy to remove: it was emptied

# Fixed mode counts a tension as outside the box (bit 32) when it leaves [T_min_i, T_max_i] by more than
# min(CLIP_TOL, CLIP_TOL_REL * (T_max_i - T_min_i)): round-off on a box of ordinary width, a fixed small
# share of a tiny one (so that a box narrower than 1e-9 N still reports a violation).
CLIP_TOL = 1e-9        # N
CLIP_TOL_REL = 1e-6    # of the box width

STATUS_BITS = (
    (STATUS_GAMMA_SATURATED, "GAMMA_SATURATED", "adaptive mode moved gamma off gamma_nominal"),
    (STATUS_TENSION_CLIPPED, "TENSION_CLIPPED", "adaptive mode: no gamma >= 0 has a tension in the box (over the "
     "whole null space, or on the paper's line); T was clipped into it"),
    (STATUS_INVALID_INPUT, "INVALID_INPUT", "NaN/Inf or absurd input or state, a parameter out of its range, "
     "h outside [0, h_max], not initialised, or an output that would not be representable; safe tension held, "
     "flywheel held"),
    (STATUS_SINGULAR, "SINGULAR", "structure matrix A (or task Jacobian J) rank-deficient; safe tension held"),
    (STATUS_EBAR_TOO_SMALL, "EBAR_TOO_SMALL", "Ebar <= V^T M V / 2 here; safe tension held"),
    (STATUS_LIMITS_VIOLATED, "LIMITS_VIOLATED", "fixed mode, no tension in the box delivers gamma_nominal's wrench "
     "(over the whole null space, or on the paper's line): T outside [T_min, T_max] by more than "
     f"min({CLIP_TOL:g} N, {CLIP_TOL_REL:g} x the box width) (delivered as computed)"),
    (STATUS_ENERGY_EXCESS, "ENERGY_EXCESS", "the robot alone holds more energy than the guard allows (or than the "
     "cables' work left in the flywheel); the flywheel was emptied, the law still runs"),
)
BAD_SAMPLE_MASK = STATUS_INVALID_INPUT | STATUS_SINGULAR | STATUS_EBAR_TOO_SMALL
STATUS_ALL_BITS = sum(bit for bit, _, _ in STATUS_BITS)


def status_description() -> str:
    """The status output as a bit field, for the FMU's variable description and the docs."""
    return ("bit field, the sum of the set bits: "
            + "; ".join(f"{bit} {label}: {text}" for bit, label, text in STATUS_BITS)
            + f"; any of {' or '.join(str(b) for b, _, _ in STATUS_BITS if b & BAD_SAMPLE_MASK)}: a bad sample, "
            "a safe tension was held")


# Sentinel for an unbounded end of a gamma interval: outputs stay finite.
GAMMA_UNBOUNDED = 1e30

# Largest magnitude the step treats as a number (Inf, NaN and anything above are invalid): representable
# in float as well as double, so that the same generated C detects Inf in both precisions. Outputs that
# would exceed it are saturated here (NaN: 0) and flagged INVALID_INPUT unless the sample is already flagged
# SINGULAR or EBAR_TOO_SMALL (where the law, and E_field, are not defined).
OUTPUT_MAX = 1e38
@dataclass(frozen=True)
class Variable:
    name: str          # FMU name and C field name
    size: int          # 1 for scalars; n for per-cable arrays (C arrays; the FMU exposes one scalar)
    unit: str
    description: str
    default: float = 0.0
    integer: bool = False
    min: float | None = None  # valid range of a parameter (None for inputs and outputs)
    max: float | None = None
    member: str = ""          # outputs: the C output-struct member holding the value (e.g. "T[2]")


def _parameter(name: str, size: int, unit: str, description: str, default: float, integer: bool = False) -> Variable:
    lo, hi = parameter_range(name)
    return Variable(name, size, unit, description, default, integer, lo, hi)


def parameter_variables(spec: RobotSpec) -> tuple[Variable, ...]:
    """Tunable parameters, in the order of the CasADi parameter vector `p`."""
    c = spec.controller
    n = spec.nt
    common = [
        _parameter("gamma_nominal", 1, "1", "nominal coupling gain gamma", c.gamma),
        _parameter("gamma_mode", 1, "", "0 fixed (the paper), 1 adaptive (clamped into the box interval)",
                   0.0 if c.gamma_mode == "fixed" else 1.0, integer=True),
        _parameter("Ebar", 1, "J", "augmented kinetic energy Ebar", c.Ebar),
        _parameter("m_f", 1, "kg", "flywheel inertia per axis", c.m_f),
        _parameter("T_min", n, "N", "lower cable tension limit", spec.T_min[0]),
        _parameter("T_max", n, "N", "upper cable tension limit", spec.T_max[0]),
        _parameter("energy_guard", 1, "", "1: the augmented energy at every sample is capped at Ebar (energy above "
                   "it is taken out of the flywheel); 0: no cap (the paper's law)", 1.0 if c.energy_guard else 0.0,
                   integer=True),
        _parameter("flywheel_update", 1, "", "1: the flywheel books the work the cables did on the robot since the "
                   "previous sample (energy-consistent); 0: explicit Euler (the paper's)",
                   1.0 if c.flywheel_update == "energy" else 0.0, integer=True),
        _parameter("energy_refill", 1, "W", "largest power the controller may put back into the flywheel while the "
                   "augmented energy is below Ebar (energy lost to actuator lag, delay or friction); 0: never "
                   "(strictly passive, the default)", c.energy_refill),
        _parameter("h_max", 1, "s", f"largest valid step size h (default {H_MAX_FACTOR:g} x the spec's period): "
                   "a sample with h outside [0, h_max] is flagged INVALID_INPUT, holds a safe tension and the "
                   "flywheel", H_MAX_FACTOR * c.period),
    ]
    if c.null_space_search:  # "paper_only": the generated code has no search, so no switch for it
        common.append(_parameter("tension_distribution", 1, "", "0 the paper's (one point of the null space: "
                                 "T0 + A^+(tau - A T0) + gamma A^+ tau_R), 1 the whole null space: a tension inside "
                                 "the box whenever one delivers the wrench, and gamma's box interval exact over it",
                                 0.0 if c.paper_distribution else 1.0, integer=True))
    values = dict(spec.field.params)
    common += [_parameter(fp.name, 1, fp.unit, fp.description, values[fp.name]) for fp in field_params(spec)]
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
    coords = coordinates(spec)
    return tuple([Variable(f"q{i + 1}", 1, unit, text) for i, (text, unit) in enumerate(coords)]
                 + [Variable(f"dq{i + 1}", 1, f"{unit}/s", f"joint velocity {i + 1}" if spec.kind == "serial"
                             else f"rate of {text}") for i, (text, unit) in enumerate(coords)])
