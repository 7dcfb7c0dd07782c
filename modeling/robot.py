"""Planar serial arm with cables: kinematics, Lagrangian dynamics, structure matrix (docs/method.md).

Everything that is a derivative (Jacobians, dM/dq for the Christoffel symbols, dl/dq for the structure
matrix) is produced by CasADi from the position-level model; nothing is differentiated by hand.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from .spec import RobotSpec


def _rot(theta: ca.SX) -> ca.SX:
    return ca.vertcat(ca.cos(theta), ca.sin(theta))


@dataclass
class RobotModel:
    """Symbolic model of one robot spec. `q` are relative joint angles, joint 1 at the origin."""

    spec: RobotSpec
    q: ca.SX = field(init=False)
    dq: ca.SX = field(init=False)

    def __post_init__(self) -> None:
        m = self.spec.nq
        self.q = ca.SX.sym("q", m)
        self.dq = ca.SX.sym("dq", m)
        self._build()

    # Positions of joints and absolute link angles; joints[i] is the proximal joint of link i.
    def _build(self) -> None:
        spec, q = self.spec, self.q
        theta = ca.SX(0)
        joint = ca.SX.zeros(2)
        self.theta, self.joints, self.coms = [], [], []
        for i, link in enumerate(spec.links):
            theta = theta + q[i]
            self.theta.append(theta)
            self.joints.append(joint)
            self.coms.append(joint + link.com * _rot(theta))
            joint = joint + link.length * _rot(theta)
        self.x = joint  # end effector: tip of the last link
        self.J = ca.jacobian(self.x, q)

        # M(q) = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i
        M = ca.SX.zeros(spec.nq, spec.nq)
        for link, com, th in zip(spec.links, self.coms, self.theta):
            Jv = ca.jacobian(com, q)
            Jw = ca.jacobian(th, q)
            M += link.mass * (Jv.T @ Jv) + link.inertia * (Jw.T @ Jw)
        self.M = ca.simplify(M)

        # Christoffel factorisation C_ij = sum_k 0.5 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) dq_k,
        # the one that makes dM/dt - 2C skew-symmetric (needed by the passivity argument).
        m = spec.nq
        dM = [ca.jacobian(self.M[:, k], q) for k in range(m)]  # dM[k][i, j'] = dM_ik / dq_j'
        C = ca.SX.zeros(m, m)
        for i in range(m):
            for j in range(m):
                acc = ca.SX(0)
                for k in range(m):
                    acc += 0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i]) * self.dq[k]
                C[i, j] = acc
        self.C = C

        # Cables: l_i = |p_i(q) - a_i|, A = -(dl/dq)^T (m x n)
        lengths = []
        self.attachments = []
        for cable in spec.cables:
            k = cable.link - 1
            p = self.joints[k] + cable.attach * _rot(self.theta[k])
            self.attachments.append(p)
            d = p - ca.DM(cable.anchor)
            lengths.append(ca.sqrt(ca.sumsqr(d)))
        self.lengths = ca.vertcat(*lengths)
        self.A = -ca.jacobian(self.lengths, q).T

    def kinetic_energy(self, dq: ca.SX | None = None) -> ca.SX:
        dq = self.dq if dq is None else dq
        return 0.5 * ca.dot(dq, self.M @ dq)

    # Numeric Functions, handy for checks, plants and tests.
    def functions(self) -> dict[str, ca.Function]:
        q, dq = self.q, self.dq
        name = self.spec.name
        return {
            "fk": ca.Function(f"{name}_forward_kinematics", [q], [self.x], ["q"], ["x"]),
            "jacobian": ca.Function(f"{name}_task_jacobian", [q], [self.J], ["q"], ["J"]),
            "mass": ca.Function(f"{name}_mass_matrix", [q], [self.M], ["q"], ["M"]),
            "coriolis": ca.Function(f"{name}_coriolis_matrix", [q, dq], [self.C], ["q", "dq"], ["C"]),
            "structure": ca.Function(f"{name}_structure_matrix", [q], [self.A], ["q"], ["A"]),
            "lengths": ca.Function(f"{name}_cable_lengths", [q], [self.lengths], ["q"], ["l"]),
            "points": ca.Function(f"{name}_link_points", [q],
                                  [ca.horzcat(*self.joints, self.x)], ["q"], ["P"]),
        }
