"""The one valid range of every controller parameter, and the bounds the step checks against.

Below modeling.spec (which checks a spec's values against these ranges) and above modeling.reader and
modeling.fields only, so that the spec, the variable list and the interface import downward.
"""
from __future__ import annotations

from .reader import EULER_BETA_MAX

# Largest cable tension magnitude any limit can describe [N] (the upper end of T_min's and T_max's range).
# A law tension beyond it (fixed mode, absurd gamma) is refused like a non-finite one.
TENSION_MAX = 1e6
# A flywheel holding more than this many times Ebar is absurd (the guard keeps it <= Ebar; without the guard
# it only drifts by the O(h^2) Euler error): such a state is invalid, a step that would produce one is refused.
FLYWHEEL_ENERGY_FACTOR = 1e6
# Default upper end of the valid step size: h_max = H_MAX_FACTOR x the spec's period. A sample asked to
# hold its tensions longer is flagged INVALID_INPUT with a safe tension, and the flywheel is held.
H_MAX_FACTOR = 10.0

# [min, max] of every parameter, by name. Field parameters not listed here get FIELD_POSITIVE_RANGE when
# the field requires them > 0 (and for sigma), FIELD_COORDINATE_RANGE otherwise.
FIELD_COORDINATE_RANGE = (-1e6, 1e6)
FIELD_POSITIVE_RANGE = (1e-9, 1e6)
PARAMETER_RANGES: dict[str, tuple[float, float]] = {
    "gamma_nominal": (0.0, 1e6),
    "gamma_mode": (0.0, 1.0),
    "tension_distribution": (0.0, 1.0),
    "Ebar": (1e-9, 1e9),
    "m_f": (1e-6, 1e6),
    "T_min": (0.0, TENSION_MAX),
    "T_max": (0.0, TENSION_MAX),
    "energy_guard": (0.0, 1.0),
    "flywheel_update": (0.0, 1.0),
    "h_max": (1e-9, 10.0),
    "energy_refill": (0.0, 1e6),
    "center_x": FIELD_COORDINATE_RANGE,
    "center_y": FIELD_COORDINATE_RANGE,
    "sigma": FIELD_POSITIVE_RANGE,
    "speed": (1e-6, 1e3),
    "theta_target": (-1e3, 1e3),
    "alpha_target": (-1e3, 1e3),
    # XYZ Euler angles are singular at beta = +-pi/2: a target near it is refused at run time too
    "beta_target": (-EULER_BETA_MAX, EULER_BETA_MAX),
    "gamma_target": (-1e3, 1e3),
    "sigma_rot": FIELD_POSITIVE_RANGE,
}


def parameter_range(name: str) -> tuple[float, float]:
    """Valid range [min, max] (inclusive) of controller parameter `name`, whatever the robot.

    Per-cable limits: the range of each entry; T_min_i < T_max_i is required besides (check_limits)."""
    if name in PARAMETER_RANGES:
        return PARAMETER_RANGES[name]
    from .fields import all_field_params, field_kinds  # fields builds CasADi expressions: imported when needed

    if name in all_field_params():
        positive = any(name in cls.positive for cls in field_kinds().values())
        return FIELD_POSITIVE_RANGE if positive else FIELD_COORDINATE_RANGE
    raise KeyError(f"no controller parameter {name!r}")


def parameter_error(name: str, value: float) -> str | None:
    """None when `value` is in the range of parameter `name`, else the reason (for error messages)."""
    lo, hi = parameter_range(name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= float(value) <= hi:
        shown = f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else repr(value)
        return f"must be in [{lo:g}, {hi:g}], got {shown}"
    return None
