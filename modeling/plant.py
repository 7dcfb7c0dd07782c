"""The plant: cable robot dynamics (1) with an optional compliant wall.

M(q) q'' + C(q, q') q' + g(q) = A(q) T + J(q)^T f_wall, integrated by fixed-step RK4 with T held (ZOH); g is
gravity's generalised force (zero for the seed's horizontal plane). The wall acts on the task point (an
arm's tip, a platform's reference point, the point mass): a line in x-y for a planar robot (wall_nz is
ignored there), a plane with a 3-D normal for a spatial one.
The wall is the boundary n.x = offset of the half-space n.x >= offset (n a unit normal pointing into free
space);
penetration delta = offset - n.x > 0 gives a force max(0, k_e delta + d_e delta') along n. The damper
resists the penetration rate (delta' > 0 going in): with `- d_e delta'`, as it is sometimes written
when delta is the penetration, the damper would push the arm out on the way back and inject energy.
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from . import interface as itf
from .robot import RobotModel

WALL_PARAMS = tuple(itf.names(itf.WALL))


def wall_vector(enabled: bool, normal: tuple[float, ...], offset: float, k: float, d: float) -> np.ndarray:
    """The plant's wall parameter vector, in the order of WALL_PARAMS (callers use names, not indices);
    `normal` has 2 entries (a line: nz = 0) or 3."""
    if len(normal) not in (2, 3):
        raise ValueError(f"a wall normal has 2 or 3 entries, got {len(normal)} ({list(normal)})")
    nz = normal[2] if len(normal) == 3 else 0.0
    values = {"wall_enabled": 1.0 if enabled else 0.0, "wall_nx": normal[0], "wall_ny": normal[1],
              "wall_nz": nz, "wall_offset": offset, "wall_k": k, "wall_d": d}
    return np.array([float(values[name]) for name in WALL_PARAMS])


def wall_values(vector) -> dict[str, float]:
    """WALL_PARAMS name -> value of a wall parameter vector."""
    return {name: float(v) for name, v in zip(WALL_PARAMS, vector, strict=True)}


class Plant:
    def __init__(self, model: RobotModel):
        self.model = model
        spec = model.spec
        self.T = ca.SX.sym("T", spec.nt)
        self.wall = ca.SX.sym("wall", len(WALL_PARAMS))

    def _wall_terms(self, q_x: ca.SX, xdot: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(force on the task point, in its space; wall potential)."""
        space = q_x.shape[0]
        w = dict(zip(WALL_PARAMS, ca.vertsplit(self.wall)))
        # a planar robot's normal is (nx, ny): the same expressions as before wall_nz existed
        normal = ca.vertcat(*(w[name] for name in ("wall_nx", "wall_ny", "wall_nz")[:space]))
        normal = normal / ca.sqrt(ca.sumsqr(normal))
        delta = w["wall_offset"] - ca.dot(normal, q_x)
        ddelta = -ca.dot(normal, xdot)
        on = ca.logic_and(w["wall_enabled"] > 0.5, delta > 0)
        force = ca.if_else(on, ca.fmax(0.0, w["wall_k"] * delta + w["wall_d"] * ddelta), 0.0) * normal
        potential = ca.if_else(on, 0.5 * w["wall_k"] * delta * delta, 0.0)
        return force, potential

    @cached_property
    def dynamics(self) -> ca.Function:
        """(q, dq, T, wall) -> (ddq, f_wall, wall potential)."""
        m = self.model
        xdot = m.J @ m.dq
        force, potential = self._wall_terms(m.x, xdot)
        rhs = m.A @ self.T + m.J.T @ force - m.C @ m.dq
        if m.spec.has_gravity:
            rhs = rhs - m.g
        ddq = ca.solve(m.M, rhs)
        return ca.Function(f"{m.spec.name}_plant_dynamics", [m.q, m.dq, self.T, self.wall],
                           [ddq, force, potential], ["q", "dq", "T", "wall"], ["ddq", "f_wall", "E_wall"])

    @cached_property
    def energy(self) -> ca.Function:
        """(q, dq, wall) -> (robot kinetic energy, wall potential energy)."""
        m = self.model
        _, potential = self._wall_terms(m.x, m.J @ m.dq)
        return ca.Function(f"{m.spec.name}_plant_energy", [m.q, m.dq, self.wall],
                           [m.kinetic_energy(), potential], ["q", "dq", "wall"], ["E_robot", "E_wall"])

    def rk4_step(self, substeps: int = 1) -> ca.Function:
        """(q, dq, T, h, wall) -> (q, dq) after h, in `substeps` RK4 steps, T held."""
        m = self.model
        n_q = m.spec.nq
        q0, dq0 = ca.SX.sym("q", n_q), ca.SX.sym("dq", n_q)
        h = ca.SX.sym("h")
        f = self.dynamics

        def deriv(x):
            return ca.vertcat(x[n_q:], f(x[:n_q], x[n_q:], self.T, self.wall)[0])

        x = ca.vertcat(q0, dq0)
        dt = h / substeps
        for _ in range(substeps):
            k1 = deriv(x)
            k2 = deriv(x + dt / 2 * k1)
            k3 = deriv(x + dt / 2 * k2)
            k4 = deriv(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function(f"{m.spec.name}_plant_rk4", [q0, dq0, self.T, h, self.wall],
                           [x[:n_q], x[n_q:]], ["q", "dq", "T", "h", "wall"], ["q_next", "dq_next"])
