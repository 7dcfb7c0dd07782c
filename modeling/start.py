"""Start configuration of a spec: joint angles from `[start] q`, or from `[start] position` by IK."""
from __future__ import annotations

import math

import numpy as np

from .spec import RobotSpec, SpecError


def two_link_ik(l1: float, l2: float, x: float, y: float, elbow: str) -> np.ndarray:
    """Closed-form inverse kinematics of a planar 2-link arm; elbow 'positive' means q2 > 0."""
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 <= c2 <= 1.0:
        raise ValueError(f"point ({x:g}, {y:g}) is out of reach of links {l1:g} m and {l2:g} m")
    q2 = math.acos(c2) * (1.0 if elbow == "positive" else -1.0)
    q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return np.array([q1, q2])


def orientation_target(spec: RobotSpec, values: dict[str, float] | None = None) -> np.ndarray:
    """A platform's orientation target: from `values` (field parameters by name, e.g. a scenario's), else
    from [field] (empty for the other kinds)."""
    from .fields import ORIENTATION_PARAMS

    values = dict(spec.field.params) if values is None else values
    return np.array([values[fp.name] for fp in ORIENTATION_PARAMS.get(spec.kind, ())], dtype=float)


def start_configuration(spec: RobotSpec, position: tuple[float, ...] | None = None,
                        elbow: str | None = None, where: str = "start.position",
                        field_values: dict[str, float] | None = None) -> np.ndarray:
    """Coordinates of the spec's start (or of `position`: the serial arm's end effector, with the spec's
    elbow branch; a parallel robot's reference point, at the field's orientation target)."""
    if position is None and spec.start.q is not None:
        return np.array(spec.start.q, dtype=float)
    pos = position if position is not None else spec.start.position
    if pos is None:  # the spec parser requires q or position; a hand-built spec may have neither
        raise SpecError(f"{spec.source}: {where}: the spec gives neither start.q nor start.position")
    if spec.parallel:
        if len(pos) != spec.space:
            raise SpecError(f"{spec.source}: {where} = {list(pos)}: needs {spec.space} entries (x, y"
                            f"{', z' if spec.space == 3 else ''})")
        return np.concatenate([np.asarray(pos, dtype=float), orientation_target(spec, field_values)])
    if spec.nq != 2:
        raise SpecError(f"{spec.source}: {where}: a start position needs inverse kinematics, available for "
                        f"2 links only; this robot has {spec.nq}: give start.q instead")
    try:
        return two_link_ik(spec.links[0].length, spec.links[1].length, pos[0], pos[1],
                           elbow or spec.start.elbow)
    except ValueError as exc:
        raise SpecError(f"{spec.source}: {where} = {list(pos)}: {exc}") from exc
