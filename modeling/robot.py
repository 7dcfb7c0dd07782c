"""Cable robots: kinematics, Lagrangian dynamics, structure matrix (docs/method.md).

Two families share one interface: the planar serial arm (`RobotModel`, joint angles) and the parallel robots
whose end effector is one body (`ParallelModel`: a point mass, a planar or a spatial platform, in position
and orientation coordinates). `robot_model(spec)` picks the one a spec asks for.

Everything that is a derivative (Jacobians, dM/dq for the Christoffel symbols, dl/dq for the structure
matrix, dU/dq for gravity, the angular velocity from dR/dq) is produced by CasADi from the position-level
model; nothing is differentiated by hand.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from .spec import ORIENTATION_DOF, RobotSpec, inertia_tensor


def _rot(theta: ca.SX) -> ca.SX:
    return ca.vertcat(ca.cos(theta), ca.sin(theta))


_SING_EPS = 1e-30  # also representable in float


def christoffel(M: ca.SX, q: ca.SX, dq: ca.SX) -> ca.SX:
    """C_ij = sum_k 0.5 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) dq_k, the factorisation that makes
    dM/dt - 2C skew-symmetric (needed by the passivity argument)."""
    m = q.numel()
    dM = [ca.jacobian(M[:, k], q) for k in range(m)]  # dM[k][i, j'] = dM_ik / dq_j'
    C = ca.SX.zeros(m, m)
    for i in range(m):
        for j in range(m):
            acc = ca.SX(0)
            for k in range(m):
                acc += 0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i]) * dq[k]
            C[i, j] = acc
    return C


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

        self.C = christoffel(self.M, q, self.dq)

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
        # gravity in the arm's plane: U = -sum_i m_i g . com_i
        self._potential(sum((link.mass * com for link, com in zip(spec.links, self.coms)), ca.SX.zeros(2)))
        self.points = ca.horzcat(*self.joints, self.x)

    def _potential(self, mass_moment: ca.SX) -> None:
        """U = -g . (sum of mass times COM position), and the generalised gravity force g(q) = dU/dq."""
        if self.spec.has_gravity:
            self.U = -ca.dot(ca.DM(self.spec.gravity), mass_moment)
            self.g = ca.gradient(self.U, self.q)
        else:  # exactly zero: the zero-gravity law keeps its expressions
            self.U = ca.SX(0)
            self.g = ca.SX.zeros(self.spec.nq)

    @property
    def rest(self) -> ca.SX:
        """Coordinates besides the task point (a platform's orientation); none for the serial arm."""
        return ca.SX.zeros(0)

    def field_velocity(self, p: dict[str, ca.SX]) -> ca.SX:
        """The desired velocity V(q) in joint space: J^-1 V_xy (m = 2), or the inertia-weighted
        (kinetic-energy-minimising) pseudo-inverse M^-1 J^T (J M^-1 J^T)^-1 V_xy for m > 2."""
        from .fields import field_class

        V_xy = field_class(self.spec.field.kind).velocity(self.x, p)
        J = self.J
        if self.spec.nq == 2:
            return ca.solve(J, V_xy)
        Minv_Jt = ca.solve(self.M, J.T)
        return Minv_Jt @ ca.solve(J @ Minv_Jt, V_xy)

    def singularity_measure(self) -> ca.SX:
        """det(J J^T) / (tr(J J^T)/2)^2: 0 where the task Jacobian loses rank, 1 at best."""
        JJt = self.J @ self.J.T
        tr = ca.trace(JJt) / 2.0
        return ca.det(JJt) / ca.fmax(tr * tr, _SING_EPS)

    def _held_stiffness(self) -> ca.Function:
        """(q, T) -> d(A(q) T - g(q))/dq with T held: how the generalised force of held tensions changes as
        the robot moves within a period (the design check's sampling check)."""
        T = ca.SX.sym("T", self.spec.nt)
        K = ca.jacobian(self.A @ T - self.g, self.q)
        return ca.Function(f"{self.spec.name}_held_stiffness", [self.q, T], [K], ["q", "T"], ["dF_dq"])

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
            "points": ca.Function(f"{name}_link_points", [q], [self.points], ["q"], ["P"]),
            "gravity": ca.Function(f"{name}_gravity_force", [q], [self.g], ["q"], ["g"]),
            "attachments": ca.Function(f"{name}_cable_attachments", [q], [ca.horzcat(*self.attachments)],
                                       ["q"], ["P"]),
            "held_stiffness": self._held_stiffness(),
            "potential": ca.Function(f"{name}_potential_energy", [q], [self.U], ["q"], ["U"]),
        }


def rotation_xyz(a: ca.SX) -> ca.SX:
    """R = Rx(alpha) Ry(beta) Rz(gamma): XYZ Euler angles, body frame to world."""
    ca_, sa, cb, sb, cg, sg = ca.cos(a[0]), ca.sin(a[0]), ca.cos(a[1]), ca.sin(a[1]), ca.cos(a[2]), ca.sin(a[2])
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca_, -sa), ca.horzcat(0, sa, ca_))
    Ry = ca.vertcat(ca.horzcat(cb, 0, sb), ca.horzcat(0, 1, 0), ca.horzcat(-sb, 0, cb))
    Rz = ca.vertcat(ca.horzcat(cg, -sg, 0), ca.horzcat(sg, cg, 0), ca.horzcat(0, 0, 1))
    return Rx @ Ry @ Rz


def _vee(S: ca.SX) -> ca.SX:
    """The vector of a skew-symmetric 3 x 3 matrix."""
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])


class ParallelModel(RobotModel):
    """One body pulled by cables from a fixed frame. q = (position of the reference point, orientation):
    (x, y) for a point mass, (x, y, theta) for a planar platform, (x, y, z, alpha, beta, gamma) with XYZ
    Euler angles for a spatial one. A body point r (body frame) is at position + R r."""

    def _build(self) -> None:
        spec, q = self.spec, self.q
        body = spec.body
        assert body is not None, "a parallel spec has a [body]"
        space = spec.space
        pos = q[:space]
        self.x = pos
        self.J = ca.jacobian(self.x, q)
        if spec.kind == "point_mass":
            R = ca.SX.eye(2)
            com_w = pos
            M = body.mass * ca.SX.eye(2)
        elif spec.kind == "planar_platform":
            th = q[2]
            R = ca.vertcat(ca.horzcat(ca.cos(th), -ca.sin(th)), ca.horzcat(ca.sin(th), ca.cos(th)))
            com_w = pos + R @ ca.DM(body.com)
            Jv = ca.jacobian(com_w, q)
            Jw = ca.jacobian(th, q)
            M = body.mass * (Jv.T @ Jv) + body.inertia[0] * (Jw.T @ Jw)
        else:
            R = rotation_xyz(q[3:6])
            com_w = pos + R @ ca.DM(body.com)
            Jv = ca.jacobian(com_w, q)
            # world angular velocity: skew(w) = R' R^T, R' = sum_i dR/dq_i q'_i; column i of Jw is vee(dR/dq_i R^T)
            Jw = ca.horzcat(*[_vee(ca.jacobian(R, q[i]).reshape((3, 3)) @ R.T) for i in range(6)])
            I_body = ca.DM(inertia_tensor(body.inertia))
            M = body.mass * (Jv.T @ Jv) + Jw.T @ (R @ I_body @ R.T) @ Jw
        self.R = R
        self.M = ca.simplify(M) if spec.kind != "spatial_platform" else M
        self.C = christoffel(self.M, q, self.dq)
        self.attachments = [pos + R @ ca.DM(c.point) if c.point else pos for c in spec.cables]
        self.lengths = ca.vertcat(*[ca.sqrt(ca.sumsqr(p - ca.DM(c.anchor)))
                                    for p, c in zip(self.attachments, spec.cables)])
        self.A = -ca.jacobian(self.lengths, q).T
        self._potential(body.mass * com_w)
        self.points = ca.horzcat(pos, *self.attachments)

    @property
    def rest(self) -> ca.SX:
        return self.q[self.spec.space:self.spec.space + ORIENTATION_DOF[self.spec.kind]]

    def field_velocity(self, p: dict[str, ca.SX]) -> ca.SX:
        from .fields import configuration_velocity

        return configuration_velocity(self.spec, self.x, self.rest, p)

    def singularity_measure(self) -> ca.SX:
        """cos(beta)^2 for XYZ Euler angles (0 at gimbal lock, where M is singular); 1 for the planar kinds,
        whose coordinates have no singularity."""
        if self.spec.kind == "spatial_platform":
            return ca.cos(self.q[4]) ** 2
        return ca.SX(1.0)


def robot_model(spec: RobotSpec) -> RobotModel:
    """The symbolic model of a spec, of its kind."""
    return RobotModel(spec) if spec.kind == "serial" else ParallelModel(spec)
