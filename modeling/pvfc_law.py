"""Augmented system and the PVFC coupling law (docs/method.md; paper eqs. 14-21)."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .robot import RobotModel


@dataclass(frozen=True)
class LawTerms:
    V: ca.SX          # joint-space desired velocity (m)
    Vbar: ca.SX       # augmented desired velocity (n)
    E_field: ca.SX    # V^T M V / 2
    rho_f: ca.SX      # flywheel field speed (clamped at 0 when Ebar is too small)
    ebar_ok: ca.SX    # 1 where Ebar > V^T M V / 2
    tau_G: ca.SX      # G qbar'  (n)
    tau_R: ca.SX      # R qbar'  (n)
    E_aug: ca.SX      # qbar'^T Mbar qbar' / 2
    jac_measure: ca.SX  # RobotModel.singularity_measure: 0 where the coordinates or J are singular


def pvfc_terms(model: RobotModel, qf_dot: ca.SX, p: dict[str, ca.SX]) -> LawTerms:
    spec = model.spec
    m, k = spec.nq, spec.nf
    # w_q = M dV/dt + C V, the robot's part of w = Mbar dVbar/dt + Cbar Vbar, is the model's (RobotModel.field_force):
    # along q' (the field is time-invariant), for a platform by a forward directional derivative of V, for an arm
    # from the factors of V's own solves; where M is factored, M dV/dt and C V in one product with J^T D
    V, w_q = model.field_force(p)

    MV = model.mass_times(V)
    # rho_f as an expression of a stand-in for E_field, so its rate below is CasADi's derivative of this formula
    E_sym = ca.SX.sym("E_field")
    slack_of = p["Ebar"] - E_sym
    # The factor k is missing in the paper's (19); with it Vbar^T Mbar Vbar / 2 = Ebar exactly.
    rho_of = ca.sqrt(ca.fmax(slack_of, 0) * 2.0 / (p["m_f"] * k))
    E_field = 0.5 * ca.dot(V, MV)
    slack = p["Ebar"] - E_field
    ebar_ok = slack > 0
    rho_f = ca.substitute(rho_of, E_sym, E_field)
    Vbar = ca.vertcat(V, rho_f * ca.DM.ones(k))

    # dE_field/dt = V^T M dV/dt + V^T dM/dt V / 2 = V^T w_q, as dM/dt = C + C^T for the Christoffel C: the rate of
    # the flywheel's field speed without differentiating M (spatial8: 690 -> about 300 operations for dVbar/dt)
    dE_field = ca.dot(V, w_q)
    d_rho = ca.substitute(ca.jtimes(rho_of, E_sym, dE_field), E_sym, E_field)

    qbar_dot = ca.vertcat(model.dq, qf_dot)

    def mbar(v: ca.SX) -> ca.SX:  # Mbar v with Mbar = diag(M, m_f I_k), without forming Mbar
        return ca.vertcat(model.mass_times(v[:m]), p["m_f"] * v[m:])

    p_mom = mbar(qbar_dot)                               # p = Mbar qbar'
    P = mbar(Vbar)                                       # P = Mbar Vbar
    w = ca.vertcat(w_q, p["m_f"] * d_rho * ca.DM.ones(k))  # w = Mbar dVbar/dt + Cbar Vbar

    # G qbar' and R qbar' without forming the n x n skew matrices.
    P_qd, w_qd, p_qd = ca.dot(P, qbar_dot), ca.dot(w, qbar_dot), ca.dot(p_mom, qbar_dot)
    tau_G = (w * P_qd - P * w_qd) / (2.0 * p["Ebar"])
    tau_R = P * p_qd - p_mom * P_qd

    jac_measure = model.singularity_measure()

    E_aug = 0.5 * ca.dot(qbar_dot, p_mom)
    return LawTerms(V=V, Vbar=Vbar, E_field=E_field, rho_f=rho_f, ebar_ok=ebar_ok,
                    tau_G=tau_G, tau_R=tau_R, E_aug=E_aug, jac_measure=jac_measure)


def skew_matrices(model: RobotModel, qf_dot: ca.SX, p: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """G and R of eq. (21) as explicit matrices; used by tests to check they are skew."""
    k = model.spec.nf
    t = pvfc_terms(model, qf_dot, p)
    Mbar = ca.diagcat(model.M, p["m_f"] * ca.DM.eye(k))
    qbar_dot = ca.vertcat(model.dq, qf_dot)
    dVbar = ca.jacobian(t.Vbar, model.q) @ model.dq
    P = Mbar @ t.Vbar
    pm = Mbar @ qbar_dot
    w = Mbar @ dVbar + ca.vertcat(model.C @ t.V, ca.DM.zeros(k))
    G = (w @ P.T - P @ w.T) / (2.0 * p["Ebar"])
    R = P @ pm.T - pm @ P.T
    return G, R
