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


def _pull(d: ca.SX, length: ca.SX) -> ca.SX:
    """The unit vector u = -d / l along which a cable pulls its point (d = point - anchor, l = |d| = dl/dp . d), with
    one reciprocal shared by the components: -1 / l stays a single division, where d * (1 / l) CasADi would turn
    back into a division per component."""
    return d * (-1.0 / length)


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
    # (body inertia, first row) of a body-frame angular velocity in the twist: its gyroscopic moment
    _gyroscopic: tuple[ca.DM, int] | None = field(init=False, default=None)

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
        rows, weights = [], []
        for link, com, th in zip(spec.links, self.coms, self.theta):
            Jv = ca.jacobian(com, q)
            Jw = ca.jacobian(th, q)
            M += link.mass * (Jv.T @ Jv) + link.inertia * (Jw.T @ Jw)
            rows += [Jv, Jw]
            weights += [link.mass, link.mass, link.inertia]
        self.M = ca.simplify(M)
        self._set_twist(ca.vertcat(*rows), ca.DM(ca.diag(ca.DM(weights))))

        self.C = christoffel(self.M, q, self.dq)

        # Cables: l_i = |p_i(q) - a_i|, A = -(dl/dq)^T (m x n): column i is (dp_i/dq)^T u_i with u_i the pull (_pull),
        # the point's Jacobian CasADi's. The lengths' jacobian gives the same matrix with a division by 2 l_i per
        # joint.
        lengths, columns = [], []
        self.attachments = []
        for cable in spec.cables:
            k = cable.link - 1
            p = self.joints[k] + cable.attach * _rot(self.theta[k])
            self.attachments.append(p)
            d = p - ca.DM(cable.anchor)
            length = ca.sqrt(ca.sumsqr(d))
            lengths.append(length)
            columns.append(ca.jacobian(p, q).T @ _pull(d, length))
        self.lengths = ca.vertcat(*lengths)
        self.A = ca.horzcat(*columns)
        # gravity in the arm's plane: U = -sum_i m_i g . com_i
        self._potential(sum((link.mass * com for link, com in zip(spec.links, self.coms)), ca.SX.zeros(2)))
        self.points = ca.horzcat(*self.joints, self.x)

    def _set_twist(self, J: ca.SX, D: ca.DM) -> None:
        """The kinetic energy as q'^T J(q)^T D J(q) q' / 2 with D constant (the mass matrix M = J^T D J): the
        stacked velocities of the bodies' centres of mass and their angular velocities (in the body frame for a
        spatial body) and the masses and inertias. Products with M and the Christoffel C are taken from this
        factorisation (mass_times, coriolis_times) where that is the cheaper expression."""
        self.twist_J, self.twist_D = J, D

    def _factored(self) -> bool:
        """Whether M v and C(q, q') v from the factorisation cost fewer operations than from M and C (decided
        once, on the law's pair M V, C V and the momentum M q', with M itself where the field needs it; force_times
        and a redundant arm's M' V follow the same choice)."""
        if not hasattr(self, "_use_factored"):
            v = ca.SX.sym("v", self.q.numel())
            args = [self.q, self.dq, v]
            also = [self.M] if self._field_needs_M else []
            cost = [ca.Function("cost", args, outs, {"cse": True}).n_instructions() for outs in (
                [self.M @ v, self.M @ self.dq, self.C @ v],
                [self._mass_factored(v), self._mass_factored(self.dq), self._coriolis_factored(v), *also])]
            self._use_factored = cost[1] < cost[0]
        return self._use_factored

    def _mass_factored(self, x: ca.SX) -> ca.SX:
        J, D = self.twist_J, self.twist_D
        return J.T @ (D @ (J @ x))

    def _coriolis_factored(self, v: ca.SX, rate: ca.SX | None = None) -> ca.SX:
        """C(q, q') v with C the Christoffel matrix of M = J^T D J, from two directional derivatives of the twist
        (with `rate`, M rate + C(q, q') v, one product with J^T D for both).
        The Christoffel product is symmetric bilinear in (q', v), and on the diagonal it is the Coriolis force of
        the bodies' Newton-Euler equations, c(x) = J^T D (dJ/dt along x) x + the gyroscopic moment of the rows in
        a body frame (Jw_b^T (w x I w), w = Jw_b x). Polarised, c(q', v) = (c(q' + v) - c(q') - c(v)) / 2:
            J^T D (H(q', v) + H(v, q')) / 2 + Jw_b^T (w_q x I w_v + w_v x I w_q) / 2,  H(a, b) = (dJ/dq . a) b,
        each H one forward derivative (CasADi's jtimes). Where the rows are world-frame velocities and planar
        angle rates (serial arms, point masses, planar platforms) there is no gyroscopic moment."""
        J, D, q, dq = self.twist_J, self.twist_D, self.q, self.dq
        s = ca.SX.sym("s", q.numel())   # v held constant while differentiating: V(q) enters after
        twist = ca.jtimes(J @ dq, q, s) + ca.jtimes(J @ s, q, dq)
        gyro = ca.SX.zeros(q.numel())
        if self._gyroscopic is not None:
            inertia, row = self._gyroscopic
            Jw = J[row:row + 3, :]
            w_q, w_v = Jw @ dq, Jw @ s
            gyro = Jw.T @ (ca.cross(w_q, inertia @ w_v) + ca.cross(w_v, inertia @ w_q))
        if rate is None:
            return ca.substitute(0.5 * (J.T @ (D @ twist) + gyro), s, v)
        return ca.substitute(J.T @ (D @ (J @ rate + 0.5 * twist)) + 0.5 * gyro, s, v)

    def mass_times(self, x: ca.SX) -> ca.SX:
        """M(q) x."""
        return self._mass_factored(x) if self._factored() else self.M @ x

    def coriolis_times(self, v: ca.SX) -> ca.SX:
        """C(q, q') v, C the Christoffel matrix (the same in exact arithmetic either way)."""
        return self._coriolis_factored(v) if self._factored() else self.C @ v

    def force_times(self, rate: ca.SX, v: ca.SX) -> ca.SX:
        """M(q) rate + C(q, q') v: from the factorisation one product with J^T D for both."""
        return self._coriolis_factored(v, rate) if self._factored() else self.M @ rate + self.C @ v

    def _potential(self, mass_moment: ca.SX) -> None:
        """U = -g . (sum of mass times COM position), and the generalised gravity force g(q) = dU/dq."""
        if self.spec.has_gravity:
            self.U = -ca.dot(ca.DM(self.spec.gravity), mass_moment)
            self.g = ca.gradient(self.U, self.q)
        else:  # exactly zero: the zero-gravity law keeps its expressions
            self.U = ca.SX(0)
            self.g = ca.SX.zeros(self.spec.nq)

    @property
    def _field_needs_M(self) -> bool:
        """field_velocity solves with M (a redundant serial arm)."""
        return self.spec.nq > 2

    @property
    def rest(self) -> ca.SX:
        """Coordinates besides the task point (a platform's orientation); none for the serial arm."""
        return ca.SX.zeros(0)

    def field_force(self, p: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
        """(V, M dV/dt + C(q, q') V along q'): the desired velocity V(q) in joint space, J^-1 V_xy (m = 2) or the
        inertia-weighted (kinetic-energy-minimising) pseudo-inverse M^-1 J^T (J M^-1 J^T)^-1 V_xy (m > 2), and
        the law's force term, the rate from the factors of V's own solves, differentiating
        J V = V_xy: for m = 2, V = J^-1 V_xy and J dV/dt = V_xy' - J' V; for m > 2, V = Y lam with Y = M^-1 J^T
        and (J Y) lam = V_xy, both solves by one L D L^T factor of M and the 2 x 2 J Y's, and from M Y = J^T
            M dV/dt = J'^T lam + J^T lam' - M' V,  J dV/dt = V_xy' - J' V
        (lam' from the second, no product with M), with J' = dJ/dt, M' V = d(M v)/dt at v = V held and
        V_xy' = dV_xy/dt CasADi's directional derivatives. CasADi's derivative of V itself differentiates
        through the symbolic solves (seed: 143 operations for V and its rate against 121 this way; arm3c8: 725
        against 461, and M dV/dt without M's product)."""
        from .fields import field_class
        from .tension import SPDFactor

        q, dq = self.q, self.dq
        V_xy = field_class(self.spec.field.kind).velocity(self.x, p)
        J = self.J
        V_xy_dot = ca.jtimes(V_xy, q, dq)
        J_dot = ca.jtimes(J, q, dq)
        if self.spec.nq == 2:
            V = ca.solve(J, V_xy)
            return V, self.force_times(ca.solve(J, V_xy_dot - J_dot @ V), V)
        M_f = SPDFactor(self.M)
        Y = M_f.solve(J.T)
        G = SPDFactor(J @ Y)
        lam = G.solve(V_xy)
        V = Y @ lam
        v = ca.SX.sym("v", self.spec.nq)  # V held while differentiating M v
        M_dot_V = ca.substitute(ca.jtimes(self.mass_times(v), q, dq), v, V)
        # dV/dt = r + Y lam' with r = M^-1 (J'^T lam - M' V)
        r = M_f.solve(J_dot.T @ lam - M_dot_V)
        lam_dot = G.solve(V_xy_dot - J_dot @ V - J @ r)
        return V, J_dot.T @ lam + J.T @ lam_dot - M_dot_V + self.coriolis_times(V)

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
        return 0.5 * ca.dot(dq, self.mass_times(dq))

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


def _rotation_factors_xyz(a: ca.SX) -> list[ca.SX]:
    ca_, sa, cb, sb, cg, sg = ca.cos(a[0]), ca.sin(a[0]), ca.cos(a[1]), ca.sin(a[1]), ca.cos(a[2]), ca.sin(a[2])
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca_, -sa), ca.horzcat(0, sa, ca_))
    Ry = ca.vertcat(ca.horzcat(cb, 0, sb), ca.horzcat(0, 1, 0), ca.horzcat(-sb, 0, cb))
    Rz = ca.vertcat(ca.horzcat(cg, -sg, 0), ca.horzcat(sg, cg, 0), ca.horzcat(0, 0, 1))
    return [Rx, Ry, Rz]


def rotation_xyz(a: ca.SX) -> ca.SX:
    """R = Rx(alpha) Ry(beta) Rz(gamma): XYZ Euler angles, body frame to world."""
    Rx, Ry, Rz = _rotation_factors_xyz(a)
    return Rx @ Ry @ Rz


def angular_jacobians_xyz(a: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(Jw, Jw_b), 3 x 3: the angular velocity in the world and in the body frame per unit rate of the XYZ Euler
    angles a. By the product rule on R = R1 R2 R3, R^T R' = sum_k (R_k+1 ... R3)^T (R_k^T R_k') (R_k+1 ... R3) and
    R' R^T = sum_k (R1 ... R_k-1) (R_k' R_k^T) (R1 ... R_k-1)^T, each factor's own rate CasADi's derivative of that
    factor: the same matrices as vee(R^T dR/da_k) and vee(dR/da_k R^T), without differentiating through the
    product (94 -> 19 operations for Jw_b)."""
    F = _rotation_factors_xyz(a)
    rate = [ca.jacobian(F[k], a[k]).reshape((3, 3)) for k in range(3)]
    own_b = [_vee(F[k].T @ rate[k]) for k in range(3)]
    own_w = [_vee(rate[k] @ F[k].T) for k in range(3)]
    Jw_b = ca.horzcat((F[1] @ F[2]).T @ own_b[0], F[2].T @ own_b[1], own_b[2])
    Jw = ca.horzcat(own_w[0], F[0] @ own_w[1], (F[0] @ F[1]) @ own_w[2])
    return Jw, Jw_b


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
            twist = (ca.SX.eye(2), body.mass * ca.DM.eye(2))
            Jw = None
        elif spec.kind == "planar_platform":
            th = q[2]
            R = ca.vertcat(ca.horzcat(ca.cos(th), -ca.sin(th)), ca.horzcat(ca.sin(th), ca.cos(th)))
            com_w = pos + R @ ca.DM(body.com)
            Jv = ca.jacobian(com_w, q)
            Jw = ca.jacobian(th, q)
            M = body.mass * (Jv.T @ Jv) + body.inertia[0] * (Jw.T @ Jw)
            twist = (ca.vertcat(Jv, Jw), ca.DM(ca.diag(ca.DM([body.mass, body.mass, body.inertia[0]]))))
        else:
            R = rotation_xyz(q[3:6])
            com_w = pos + R @ ca.DM(body.com)
            Jv = ca.jacobian(com_w, q)
            # world angular velocity: skew(w) = R' R^T, so column i of Jw is vee(dR/dq_i R^T); in the body frame,
            # where the inertia is constant, vee(R^T dR/dq_i) (the position columns are zero)
            Jw_angles, Jw_b_angles = angular_jacobians_xyz(q[3:6])
            Jw = ca.horzcat(ca.SX.zeros(3, 3), Jw_angles)
            Jw_body = ca.horzcat(ca.SX.zeros(3, 3), Jw_b_angles)
            I_body = ca.DM(inertia_tensor(body.inertia))
            M = body.mass * (Jv.T @ Jv) + Jw.T @ (R @ I_body @ R.T) @ Jw
            twist = (ca.vertcat(Jv, Jw_body), ca.diagcat(body.mass * ca.DM.eye(3), I_body))
            self._gyroscopic = (I_body, 3)  # body-frame angular velocity rows 3..5 of the twist
        self._set_twist(*twist)
        self.R = R
        self.M = ca.simplify(M) if spec.kind != "spatial_platform" else M
        self.C = christoffel(self.M, q, self.dq)
        self.attachments = [pos + R @ ca.DM(c.point) if c.point else pos for c in spec.cables]
        d = [p - ca.DM(c.anchor) for p, c in zip(self.attachments, spec.cables)]
        lengths = [ca.sqrt(ca.sumsqr(di)) for di in d]
        self.lengths = ca.vertcat(*lengths)
        self._pose = (pos, R, Jw)
        self.A = ca.horzcat(*[self._cable_column(di, li, R, Jw, ca.DM(c.point) if c.point else None)
                              for di, li, c in zip(d, lengths, spec.cables)])
        self._potential(body.mass * com_w)
        self.points = ca.horzcat(pos, *self.attachments)

    def _cable_column(self, d: ca.SX, length: ca.SX, R: ca.SX, Jw: ca.SX | None, point: ca.SX | ca.DM | None) -> ca.SX:
        """A cable's column of A = -(dl/dq)^T of a rigid body: the cable pulls along u = -d / l at the body point
        r = R c, so its column is the wrench (u, r x u) mapped by the body's Jacobians, J^T u + Jw^T (r x u), with
        J the reference point's and Jw the angular velocity's Jacobian (CasADi's, from dR/dq). The same matrix as
        CasADi's jacobian of the lengths (the point's dp/dq = J - [r x] Jw), in about half the operations for a
        spatial body: differentiating R c through the product of three rotations does not see that dR/dq R^T is
        skew. point: c (None: the cable is attached at the reference point)."""
        u = _pull(d, length)
        col = self.J.T @ u
        if point is not None and Jw is not None:
            r = R @ point
            moment = r[0] * u[1] - r[1] * u[0] if r.numel() == 2 else ca.cross(r, u)
            col = col + Jw.T @ moment
        return col

    def pose_terms(self) -> ca.SX:
        """What a cable's column of A needs of q (cable_column_step): the reference point, R and Jw, column by
        column; dense (Jw's structural zeros held too), so that the C array holds every entry where the step reads
        it."""
        pos, R, Jw = self._pose
        return ca.densify(ca.vertcat(pos, ca.vec(R), *([ca.vec(Jw)] if Jw is not None else [])))

    def cable_column_step(self, name: str = "cable_column") -> ca.Function:
        """(pose_terms at q, a cable's body point c and anchor) -> its column of A: the model's column
        (_cable_column) with the cable's geometry as inputs, so that one cable's code runs over a table of them (a
        cable attached at the reference point: c = 0, whose moment is an exact zero)."""
        pos, R, Jw = self._pose
        space = pos.numel()
        pose = ca.SX.sym("pose", self.pose_terms().numel())
        pos_s = pose[:space]
        R_s = ca.reshape(pose[space:space + space * space], space, space)
        Jw_s = (ca.reshape(pose[space + space * space:], Jw.shape[0], Jw.shape[1]) if Jw is not None else None)
        point, anchor = ca.SX.sym("point", space), ca.SX.sym("anchor", space)
        d = pos_s + R_s @ point - anchor
        col = self._cable_column(d, ca.sqrt(ca.sumsqr(d)), R_s, Jw_s, point)
        return ca.Function(name, [pose, point, anchor], [ca.densify(col)], ["pose", "point", "anchor"], ["column"],
                           {"cse": True})

    @property
    def _field_needs_M(self) -> bool:
        return False

    @property
    def rest(self) -> ca.SX:
        return self.q[self.spec.space:self.spec.space + ORIENTATION_DOF[self.spec.kind]]

    def field_force(self, p: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
        """(V, M dV/dt + C(q, q') V along q'), dV/dt CasADi's forward derivative of the field (no solve in it)."""
        from .fields import configuration_velocity

        V = configuration_velocity(self.spec, self.x, self.rest, p)
        return V, self.force_times(ca.jtimes(V, self.q, self.dq), V)

    def singularity_measure(self) -> ca.SX:
        """cos(beta)^2 for XYZ Euler angles (0 at gimbal lock, where M is singular); 1 for the planar kinds,
        whose coordinates have no singularity."""
        if self.spec.kind == "spatial_platform":
            return ca.cos(self.q[4]) ** 2
        return ca.SX(1.0)


def robot_model(spec: RobotSpec) -> RobotModel:
    """The symbolic model of a spec, of its kind."""
    return RobotModel(spec) if spec.kind == "serial" else ParallelModel(spec)
