"""The discrete-time PVFC controller as CasADi Functions.

`step` computes one sample: the energy books and guard on the flywheel, the tensions for [t, t+h], the gamma
intervals, the status flags, and the flywheel state for the next sample. `init` sets the flywheel so that
the augmented kinetic energy equals Ebar. Ports (names, order, sizes) come from modeling.interface; tunable
parameters are the vector `p` (layout: modeling.variables.parameter_variables), so one build of the
generated C serves them all. All safety logic lives here, so the C code, the FMU and the Python runtime
share it.

Sampled-data passivity (docs/method.md): with tensions held over a period, the explicit Euler flywheel
gains O(h^2) energy per sample. Two mechanisms, each a parameter, remove it:
- `flywheel_update` = 1 books, at each sample, the work W = -T_hold^T (l(q) - l_prev) that the held
  tensions did on the robot since the previous sample (exact for a zero-order hold, whatever the robot's
  inertia) and sets the flywheel energy to its previous value minus W, keeping the Euler direction;
- `energy_guard` = 1 then caps the measured augmented energy at Ebar, taking any excess out of the
  flywheel before the law is evaluated.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca

from . import interface as itf
from . import tension as tn
from .fields import field_class
from .pvfc_law import pvfc_terms
from .robot import RobotModel
from .spec import RobotSpec
from .variables import (BAD_SAMPLE_MASK, GAMMA_UNBOUNDED, STATUS_EBAR_TOO_SMALL, STATUS_ENERGY_EXCESS,
                        STATUS_GAMMA_SATURATED, STATUS_INVALID_INPUT, STATUS_LIMITS_VIOLATED, STATUS_SINGULAR,
                        STATUS_TENSION_CLIPPED, parameter_size, parameter_slices)

# Finite-check threshold: representable in float as well as double, so the same generated C
# detects Inf in both precisions (a float literal 1.8e308 would itself be Inf). No physical input
# of a cable robot comes near it.
_FINITE_MAX = 1e38
# Below this flywheel energy [J] its direction is unknown: a refilled flywheel spins along Vbar's (1, ..., 1).
_TINY_ENERGY = 1e-30

STEP_INPUTS = tuple(itf.names(itf.STEP_INPUTS))
STEP_OUTPUTS = tuple(itf.names(itf.STEP_OUTPUTS))
INIT_INPUTS = tuple(itf.names(itf.INIT_INPUTS))
INIT_OUTPUTS = tuple(itf.names(itf.INIT_OUTPUTS))


@dataclass(frozen=True)
class ControllerOptions:
    # A is treated as rank-deficient below this value of det(A A^T) / (tr(A A^T)/m)^m.
    singular_tol: float = 1e-8
    # J is treated as singular (field not mappable to joint space) below det(J J^T)/(tr(J J^T)/2)^2.
    jacobian_tol: float = 1e-6
    # Tension excess (N) beyond the box that counts as a violation rather than round-off (fixed mode, bit 32).
    clip_tol: float = 1e-9


def _all(conditions: list[ca.SX]) -> ca.SX:
    out = ca.SX(1)
    for c in conditions:
        out = ca.logic_and(out, c)
    return out


def all_finite(x: ca.SX) -> ca.SX:
    # Element by element on purpose: fmax/mmax ignore NaN in C99, a comparison does not.
    return _all([ca.fabs(x[i]) <= _FINITE_MAX for i in range(x.numel())])


def _clip(x: ca.SX, lo: ca.SX, hi: ca.SX) -> ca.SX:
    return ca.fmin(ca.fmax(x, lo), hi)


def unpack_parameters(spec: RobotSpec, p: ca.SX) -> dict[str, ca.SX]:
    return {name: p[sl.start] if sl.stop - sl.start == 1 else p[sl]
            for name, sl in parameter_slices(spec).items()}


@dataclass(frozen=True)
class EnergyBooks:
    qf: ca.SX          # flywheel velocity the law uses at this sample
    E_flywheel: ca.SX  # its energy
    removed: ca.SX     # energy the guard took out (>= 0)
    excess: ca.SX      # 1 where the flywheel alone could not absorb what had to go (STATUS_ENERGY_EXCESS)


def energy_books(model: RobotModel, par: dict[str, ca.SX], qf: ca.SX, Ef: ca.SX, l_prev: ca.SX,
                 T_hold: ca.SX) -> EnergyBooks:
    """Flywheel correction at a sample, before the law (module docstring). With both switches off the
    flywheel passes through untouched, so the law is the paper's bit for bit."""
    k = model.spec.nf
    m_f, Ebar = par["m_f"], par["Ebar"]
    guard_on = par["energy_guard"] > 0.5
    E_pred = 0.5 * m_f * ca.dot(qf, qf)
    # Work of the tensions held since the previous sample: the power T^T A^T q' = -T^T dl/dt integrates
    # to -T^T (l(q) - l_prev) for constant T. Mass errors do not enter; encoder noise enters only through l.
    work = -ca.dot(T_hold, model.lengths - l_prev)
    books_ok = _all([par["flywheel_update"] > 0.5, Ef >= 0.0,
                     all_finite(ca.vertcat(Ef, l_prev, T_hold, model.q, work))])
    E_booked = ca.if_else(books_ok, Ef - work, E_pred)
    short = ca.logic_and(books_ok, E_booked < 0.0)   # the cables gave the robot more than the flywheel held
    E_target = ca.fmax(E_booked, 0.0)
    over = model.kinetic_energy() + E_target - Ebar   # measured augmented energy above the reference
    E_guarded = ca.if_else(guard_on, ca.fmax(E_target - ca.fmax(over, 0.0), 0.0), E_target)
    too_much = ca.logic_and(guard_on, over > E_target)  # the robot alone is above the reference
    scaled = ca.if_else(E_pred > _TINY_ENERGY, qf * ca.sqrt(E_guarded / ca.fmax(E_pred, _TINY_ENERGY)),
                        ca.sqrt(2.0 * E_guarded / (m_f * k)) * ca.DM.ones(k))
    qf_used = ca.if_else(ca.logic_or(books_ok, guard_on), scaled, qf)
    return EnergyBooks(qf=qf_used, E_flywheel=0.5 * m_f * ca.dot(qf_used, qf_used),
                       removed=E_target - E_guarded, excess=ca.logic_or(short, too_much))


class Controller:
    def __init__(self, spec: RobotSpec, options: ControllerOptions = ControllerOptions()):
        self.spec = spec
        self.options = options
        self.model = RobotModel(spec)

    def _symbols(self, ports: tuple[itf.Port, ...]) -> dict[str, ca.SX]:
        model = self.model
        given = {"q": model.q, "dq": model.dq}
        return {p.name: given.get(p.name, ca.SX.sym(p.name, p.dim(self.spec))) for p in ports}

    @cached_property
    def step(self) -> ca.Function:
        spec, opt, model = self.spec, self.options, self.model
        m, n, k = spec.nq, spec.nt, spec.nf
        sym = self._symbols(itf.STEP_INPUTS)
        q, dq, qf, T_hold, h, p = (sym[x] for x in ("q", "dq", "qf", "T_hold", "h", "p"))
        par = unpack_parameters(spec, p)
        T_min, T_max = par["T_min"], par["T_max"]
        T0 = (T_min + T_max) / 2.0
        half = (T_max - T_min) / 2.0

        # --- input validation -----------------------------------------------------------------
        finite_in = all_finite(ca.vertcat(q, dq, qf, h, p))
        limits_ok = _all([T_max[i] > T_min[i] for i in range(n)])
        params_ok = _all([par["m_f"] > 0, par["Ebar"] > 0, h >= 0, limits_ok,
                          field_class(spec.field.kind).parameters_valid(par)])
        valid_in = ca.logic_and(finite_in, params_ok)

        # --- energy books and guard, then the law with the corrected flywheel ---------------------
        books = energy_books(model, par, qf, sym["Ef"], sym["l_prev"], T_hold)
        law = pvfc_terms(model, books.qf, par)
        A = model.A
        tt = tn.tension_terms(A, law.tau_G[:m], law.tau_R[:m], T0)
        singular = ca.logic_or(tt.rank_measure < opt.singular_tol, law.jac_measure < opt.jacobian_tol)
        r = tn.inscribed_radius(T_min, T_max)
        paper = tn.paper_interval(tt.a, tt.b, T0, r)
        ball = tn.ball_interval(tt.a, tt.b, T0, r)
        box = tn.box_interval(tt.a, tt.b, T_min, T_max)

        gamma_nom = par["gamma_nominal"]
        adaptive = par["gamma_mode"] > 0.5
        lo_plus = ca.fmax(box.lo, 0.0)
        feasible = lo_plus <= box.hi
        gamma_adapt = ca.if_else(feasible, ca.fmin(ca.fmax(gamma_nom, lo_plus), box.hi),
                                 tn.minimax_gamma(tt.a, tt.b, T0, half, gamma_nom))
        gamma = ca.if_else(adaptive, gamma_adapt, gamma_nom)
        T_law = tt.a + gamma * tt.b
        T_clip = _clip(T_law, T_min, T_max)
        excess = ca.mmax(ca.fabs(T_law - T_clip))
        outside = excess > opt.clip_tol

        bad = ca.logic_or(ca.logic_or(ca.logic_not(valid_in), singular),
                          ca.logic_or(ca.logic_not(law.ebar_ok), ca.logic_not(all_finite(T_law))))
        good = ca.logic_not(bad)

        # --- safe tension for bad samples -----------------------------------------------------
        # Preferred: T0 projected onto the null space of A (zero joint torque), clipped into the box.
        # Where A is unusable: the last valid tension (clipped), else T0, else 0 when even the limits are bad.
        T_null = _clip(T0 - tt.A_pinv @ (A @ T0), T_min, T_max)
        # A depends on q only: a NaN velocity, a bad field parameter or a singular J leave it usable.
        A_usable = _all([all_finite(ca.vertcat(q, T_min, T_max)), limits_ok, tt.rank_measure >= opt.singular_tol,
                         all_finite(T_null)])
        hold_ok = all_finite(T_hold)
        T_fallback = ca.if_else(all_finite(ca.vertcat(T_min, T_max)),
                                _clip(ca.if_else(hold_ok, T_hold, T0), T_min, T_max),
                                ca.if_else(hold_ok, T_hold, ca.DM.zeros(n)))
        T_safe = ca.if_else(A_usable, T_null, T_fallback)

        T_good = ca.if_else(adaptive, T_clip, T_law)
        T_out = ca.if_else(bad, T_safe, T_good)
        tau_raw = A @ T_out
        tau_out = ca.if_else(all_finite(tau_raw), tau_raw, ca.DM.zeros(m))

        def flag(cond: ca.SX, bit: int) -> ca.SX:
            return ca.if_else(cond, float(bit), 0.0)

        # Saturation and clipping follow from the interval, not from comparing numbers: where the box
        # interval is not empty the clip only removes round-off (about 5e-7 N in float at a box edge).
        infeasible = ca.logic_not(feasible)
        status = (flag(_all([good, adaptive, ca.logic_or(gamma != gamma_nom, infeasible)]), STATUS_GAMMA_SATURATED)
                  + flag(_all([good, adaptive, infeasible]), STATUS_TENSION_CLIPPED)
                  + flag(ca.logic_or(ca.logic_not(valid_in),
                                     _all([ca.logic_not(singular), law.ebar_ok, ca.logic_not(all_finite(T_law))])),
                         STATUS_INVALID_INPUT)
                  + flag(ca.logic_and(valid_in, singular), STATUS_SINGULAR)
                  + flag(_all([valid_in, ca.logic_not(singular), ca.logic_not(law.ebar_ok)]),
                         STATUS_EBAR_TOO_SMALL)
                  + flag(ca.logic_and(good, ca.logic_and(ca.logic_not(adaptive), outside)),
                         STATUS_LIMITS_VIOLATED)
                  + flag(ca.logic_and(good, books.excess), STATUS_ENERGY_EXCESS))

        empty = tn.Interval.empty()
        box_out = box.select(good, empty)
        paper_out = paper.select(good, empty)
        ball_out = ball.select(good, empty)
        gamma_out = ca.if_else(good, gamma, ca.if_else(ca.fabs(gamma_nom) <= GAMMA_UNBOUNDED, gamma_nom, 0.0))

        def finite_or_zero(x: ca.SX) -> ca.SX:
            return ca.if_else(all_finite(x), x, 0.0)

        # Explicit Euler on the flywheel with the gamma actually used; bad samples hold it and restart the books.
        tau_f = law.tau_G[m:] + gamma * law.tau_R[m:]
        qf_euler = books.qf + h * tau_f / par["m_f"]
        qf_hold = ca.if_else(all_finite(qf), qf, ca.DM.zeros(k))
        qf_next = ca.if_else(ca.logic_and(good, all_finite(qf_euler)), qf_euler, qf_hold)
        E_fly = finite_or_zero(books.E_flywheel)
        Ef_next = ca.if_else(ca.logic_and(good, all_finite(books.E_flywheel)), books.E_flywheel, -1.0)
        l_prev = sym["l_prev"]
        l_next = ca.if_else(all_finite(model.lengths), model.lengths,
                            ca.if_else(all_finite(l_prev), l_prev, ca.DM.zeros(n)))

        values = {
            "T": T_out, "tau": tau_out, "gamma": gamma_out, "gamma_min": box_out.lo, "gamma_max": box_out.hi,
            "gamma_paper": ca.vertcat(paper_out.lo, paper_out.hi), "gamma_ball": ca.vertcat(ball_out.lo, ball_out.hi),
            "E_aug": finite_or_zero(law.E_aug), "E_field": finite_or_zero(law.E_field),
            "E_flywheel": ca.if_else(good, E_fly, finite_or_zero(0.5 * par["m_f"] * ca.dot(qf_hold, qf_hold))),
            "E_removed": ca.if_else(good, finite_or_zero(books.removed), 0.0),
            "status": status, "qf_next": qf_next, "Ef_next": Ef_next, "l_next": l_next,
        }
        # cse: the model builds sin(q_i), M(q), ... in several places; sharing them shrinks the kernel ~17%
        return ca.Function(f"{spec.name}_pvfc_step_raw", [sym[x] for x in STEP_INPUTS],
                           [values[x] for x in STEP_OUTPUTS], list(STEP_INPUTS), list(STEP_OUTPUTS), {"cse": True})

    @cached_property
    def init(self) -> ca.Function:
        spec, model = self.spec, self.model
        k, n = spec.nf, spec.nt
        sym = self._symbols(itf.INIT_INPUTS)
        q, dq, p = sym["q"], sym["dq"], sym["p"]
        par = unpack_parameters(spec, p)
        valid = _all([all_finite(ca.vertcat(q, dq, p)), par["m_f"] > 0, par["Ebar"] > 0])
        ke = model.kinetic_energy()
        slack = par["Ebar"] - ke
        enough = slack > 0
        speed = ca.sqrt(ca.fmax(slack, 0.0) * 2.0 / (par["m_f"] * k))
        # an overflowing speed (absurd m_f or Ebar) is an invalid input too, never a non-finite state
        valid = ca.logic_and(valid, all_finite(ca.vertcat(speed, ke)))
        qf = ca.if_else(ca.logic_and(valid, enough), speed * ca.DM.ones(k), ca.DM.zeros(k))
        E_fly = 0.5 * par["m_f"] * ca.dot(qf, qf)
        status = (ca.if_else(valid, 0.0, float(STATUS_INVALID_INPUT))
                  + ca.if_else(ca.logic_and(valid, ca.logic_not(enough)), float(STATUS_EBAR_TOO_SMALL), 0.0))
        values = {
            "qf": qf, "Ef": ca.if_else(valid, E_fly, -1.0),
            "l_prev": ca.if_else(all_finite(model.lengths), model.lengths, ca.DM.zeros(n)),
            "status": status, "E_aug": ca.if_else(valid, ke + E_fly, 0.0),
        }
        return ca.Function(f"{spec.name}_pvfc_init_raw", [sym[x] for x in INIT_INPUTS],
                           [values[x] for x in INIT_OUTPUTS], list(INIT_INPUTS), list(INIT_OUTPUTS), {"cse": True})

    @cached_property
    def field_function(self) -> ca.Function:
        """Joint-space field V(q), task field V_xy(x) and V^T M V / 2, for checks and metrics."""
        spec, model = self.spec, self.model
        p = ca.SX.sym("p", parameter_size(spec))
        par = unpack_parameters(spec, p)
        law = pvfc_terms(model, ca.SX.zeros(spec.nf), par)
        V_xy = field_class(spec.field.kind).velocity(model.x, par)
        return ca.Function(f"{spec.name}_field", [model.q, p], [law.V, V_xy, law.E_field],
                           ["q", "p"], ["V", "V_xy", "E_field"])


__all__ = ["Controller", "ControllerOptions", "BAD_SAMPLE_MASK", "STEP_INPUTS", "STEP_OUTPUTS"]
