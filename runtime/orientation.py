"""Orientation error of a platform: how far its orientation is from the field's constant target, as an angle.

- planar platform: |theta - theta_target| wrapped into [0, pi];
- spatial platform: the rotation angle of R_target^T R(q), with R the XYZ Euler rotation of
  modeling/robot.py (`rotation_xyz`, evaluated by CasADi, so the convention is the model's own), computed as
  atan2(|vee(R_rel - R_rel^T)| / 2, (trace(R_rel) - 1) / 2): accurate near 0 and near pi, where arccos of the
  trace is not.
Serial arms and point masses have no orientation coordinates: `orientation_of` gives None for them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from pvfc.modeling.fields import ORIENTATION_PARAMS
from pvfc.modeling.robot import rotation_xyz
from pvfc.modeling.spec import KIND_SPACE, ORIENTATION_DOF

KINDS = tuple(ORIENTATION_PARAMS)


@lru_cache(maxsize=1)
def _spatial_error() -> ca.Function:
    """(angles[3], target[3]) -> rotation angle of R(target)^T R(angles) [rad]."""
    a, b = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    rel = rotation_xyz(b).T @ rotation_xyz(a)
    skew = ca.vertcat(rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1])
    angle = ca.atan2(ca.norm_2(skew) / 2.0, (ca.trace(rel) - 1.0) / 2.0)
    return ca.Function("spatial_orientation_error", [a, b], [angle], ["angles", "target"], ["angle"])


def wrapped_angle_error(theta: np.ndarray, target: float) -> np.ndarray:
    """|theta - target| wrapped into [0, pi] (a planar platform turned by 2 pi is at its target)."""
    d = np.asarray(theta, dtype=float) - float(target)
    return np.abs(np.mod(d + math.pi, 2.0 * math.pi) - math.pi)


def rotation_angle_error(angles: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation angle [0, pi] between R(angles[k]) and R(target) for XYZ Euler angles (rows of `angles`)."""
    angles = np.asarray(angles, dtype=float).reshape(-1, 3)
    if angles.shape[0] == 0:
        return np.zeros(0)
    out = _spatial_error().map(angles.shape[0])(angles.T, np.asarray(target, dtype=float).reshape(3, 1))
    return np.array(out).ravel()


@dataclass(frozen=True)
class Orientation:
    """The orientation coordinates of a platform's q and their target."""

    kind: str
    target: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} has no orientation; kinds with one: {', '.join(KINDS)}")
        if len(self.target) != ORIENTATION_DOF[self.kind]:
            raise ValueError(f"a {self.kind} has {ORIENTATION_DOF[self.kind]} orientation targets, "
                             f"got {len(self.target)}")

    @property
    def columns(self) -> slice:
        """Where the orientation coordinates are in q."""
        start = KIND_SPACE[self.kind]
        return slice(start, start + ORIENTATION_DOF[self.kind])

    def angles(self, q: np.ndarray) -> np.ndarray:
        """The orientation coordinates of the rows of q (n x dof)."""
        return np.asarray(q, dtype=float)[:, self.columns]

    def error(self, q: np.ndarray) -> np.ndarray:
        """Orientation error [rad] of every row of q."""
        rest = self.angles(q)
        if self.kind == "planar_platform":
            return wrapped_angle_error(rest[:, 0], self.target[0])
        return rotation_angle_error(rest, np.array(self.target))


def orientation_of(kind: str, values: dict[str, float]) -> Orientation | None:
    """The orientation of a robot of `kind` with the run-time parameter `values` (by name), None without one."""
    targets = ORIENTATION_PARAMS.get(kind)
    if not targets:
        return None
    return Orientation(kind, tuple(float(values[fp.name]) for fp in targets))
