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

A bad sample never damages the state: every parameter is checked against its range
(modeling.variables.parameter_range), h against [0, h_max], the state for plausibility (a flywheel above
FLYWHEEL_ENERGY_FACTOR x Ebar is absurd), and a sample whose law would produce an absurd tension, torque or
next flywheel state is refused like a non-finite input: INVALID_INPUT, a safe tension inside the box, the
flywheel held.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from . import distribution as dist
from . import interface as itf
from . import tension as tn
from .fields import field_class
from .hoist import hoist
from .pvfc_law import pvfc_terms
from .robot import ParallelModel, RobotModel, robot_model
from .spec import RobotSpec, spec_digest
from .start import start_configuration
from .tail import specialise, split_tail
from .variables import (
    BAD_SAMPLE_MASK,
    CLIP_TOL,
    CLIP_TOL_REL,
    FLYWHEEL_ENERGY_FACTOR,
    GAMMA_UNBOUNDED,
    OUTPUT_MAX,
    STATUS_EBAR_TOO_SMALL,
    STATUS_ENERGY_EXCESS,
    STATUS_GAMMA_SATURATED,
    STATUS_INVALID_INPUT,
    STATUS_LIMITS_VIOLATED,
    STATUS_SINGULAR,
    STATUS_TENSION_CLIPPED,
    TENSION_MAX,
    parameter_range,
    parameter_size,
    parameter_slices,
    parameter_variables,
)

# Finite-check threshold: representable in float as well as double, so the same generated C
# detects Inf in both precisions (a float literal 1.8e308 would itself be Inf). No physical input
# of a cable robot comes near it.
_FINITE_MAX = OUTPUT_MAX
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
    # Tension excess beyond the box that counts as a violation rather than round-off (fixed mode, bit 32):
    # per cable min(clip_tol, clip_tol_rel * (T_max_i - T_min_i)), so a tiny box is still checked.
    clip_tol: float = CLIP_TOL
    clip_tol_rel: float = CLIP_TOL_REL


def _all(conditions: list[ca.SX]) -> ca.SX:
    """Logical and of 0/1 conditions as a product: exact, and in C one multiplication each instead of a
    branching && (the parameter range checks alone are about a hundred of them)."""
    out = ca.SX(1)
    for c in conditions:
        out = out * c
    return out


def all_finite(x: ca.SX) -> ca.SX:
    """1 where every |x_i| <= _FINITE_MAX (NaN: 0), as one comparison of sum_i |x_i|: a NaN or Inf carries into
    the sum, and a sum of nonnegative numbers rounds monotonically, so sum <= bound implies every |x_i| <= bound
    (entries each below the bound whose sum is above it, far beyond any physical value, are refused too). Not an
    fmax chain: fmax ignores NaN in C99, a sum does not. Two operations per entry instead of three."""
    if x.numel() == 0:
        return ca.SX(1)
    acc = ca.fabs(x[0])
    for i in range(1, x.numel()):
        acc = acc + ca.fabs(x[i])
    return acc <= _FINITE_MAX


def all_within(x: ca.SX, bound: float) -> ca.SX:
    """1 where every |x_i| <= bound (NaN: 0)."""
    return _all([ca.fabs(x[i]) <= bound for i in range(x.numel())])


def largest_within(x: ca.SX, bound: float) -> ca.SX:
    """1 where max_i |x_i| <= bound, for an x whose NaN another check refuses: fmax ignores a NaN entry (C99),
    so this is all_within only where x is known to be a number. One operation per entry fewer."""
    return ca.mmax(ca.fabs(x)) <= bound


def saturate(x: ca.SX) -> ca.SX:
    """x clamped to [-OUTPUT_MAX, OUTPUT_MAX] element by element, NaN -> 0: an output is always a number."""
    # one select: outside, M (x > M) - M (x < -M) is +-M, and 0 for NaN (half the operations of nested selects)
    return ca.if_else(ca.fabs(x) <= _FINITE_MAX, x, _FINITE_MAX * ((x > _FINITE_MAX) - (x < -_FINITE_MAX)))


def _finite_or_zero(x: ca.SX) -> ca.SX:
    """x where finite (within the finite-check threshold), else 0: cheaper than saturate, for outputs whose
    non-finite entries carry no meaning."""
    return ca.if_else(ca.fabs(x) <= _FINITE_MAX, x, 0.0)


def _clip(x: ca.SX, lo: ca.SX, hi: ca.SX) -> ca.SX:
    return ca.fmin(ca.fmax(x, lo), hi)


def unpack_parameters(spec: RobotSpec, p: ca.SX) -> dict[str, ca.SX]:
    return {name: p[sl.start] if sl.stop - sl.start == 1 else p[sl]
            for name, sl in parameter_slices(spec).items()}


def _in_range(x: ca.SX, lo: float, hi: float) -> ca.SX:
    return _all([x >= lo, x <= hi])  # NaN: 0


@dataclass(frozen=True)
class ParameterChecks:
    ok: ca.SX          # every parameter in its range, T_min < T_max per cable, the field usable
    energy_ok: ca.SX   # m_f and Ebar in range (flywheel energies can be judged)
    limits_ok: ca.SX   # the box: every T_min_i, T_max_i in range and T_min_i < T_max_i
    lo: ca.SX          # the box a safe tension stays in: [T_min, T_max] when limits_ok, else the part of it
    hi: ca.SX          # that is known (T_min_i if in range, else 0; T_max_i if in range and above, else lo_i)


@dataclass(frozen=True)
class ParameterFlags:
    """What the law needs of ParameterChecks, as the params kernel caches it in the state (p_ok)."""
    ok: ca.SX
    energy_ok: ca.SX


def parameter_flags(spec: RobotSpec, p: ca.SX) -> ca.SX:
    """p_ok = [ok, energy_ok] of parameter_checks as 0/1: what the C API caches in the state, keyed on the bits
    of p."""
    chk = parameter_checks(spec, p)
    return ca.vertcat(ca.if_else(chk.ok, 1.0, 0.0), ca.if_else(chk.energy_ok, 1.0, 0.0))


def parameter_box(spec: RobotSpec, p: ca.SX) -> ca.SX:
    """p_box = [lo; hi; limits_ok as 0/1] of parameter_checks: cached in the state with p_ok, so that the safe and
    the init kernel read the box instead of checking every limit again."""
    chk = parameter_checks(spec, p)
    return ca.vertcat(chk.lo, chk.hi, ca.if_else(chk.limits_ok, 1.0, 0.0))


def cached_box(spec: RobotSpec, p_box: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(lo, hi, limits_ok) of parameter_checks from the state's p_box (parameter_box): the same values."""
    n = spec.nt
    return p_box[:n], p_box[n:2 * n], p_box[2 * n] > 0.5


def parameter_checks(spec: RobotSpec, p: ca.SX) -> ParameterChecks:
    par = unpack_parameters(spec, p)
    slices = parameter_slices(spec)
    in_range = {}
    for v in parameter_variables(spec):
        sl = slices[v.name]
        vmin, vmax = parameter_range(v.name)
        in_range[v.name] = [_in_range(p[i], vmin, vmax) for i in range(sl.start, sl.stop)]
    n = spec.nt
    T_min, T_max = par["T_min"], par["T_max"]
    lo = ca.vertcat(*[ca.if_else(in_range["T_min"][i], T_min[i], 0.0) for i in range(n)])
    hi_ok = [_all([in_range["T_max"][i], T_max[i] > lo[i]]) for i in range(n)]
    hi = ca.vertcat(*[ca.if_else(hi_ok[i], T_max[i], lo[i]) for i in range(n)])
    limits_ok = _all([c for i in range(n) for c in (in_range["T_min"][i], hi_ok[i])])
    ok = _all([c for cs in in_range.values() for c in cs]
              + [limits_ok, field_class(spec.field.kind).parameters_valid(par)])
    energy_ok = _all(in_range["m_f"] + in_range["Ebar"])
    return ParameterChecks(ok=ok, energy_ok=energy_ok, limits_ok=limits_ok, lo=lo, hi=hi)


def flywheel_energy(par: dict[str, ca.SX], qf: ca.SX) -> ca.SX:
    return 0.5 * par["m_f"] * ca.dot(qf, qf)


def flywheel_plausible(par: dict[str, ca.SX], qf: ca.SX, energy_ok: ca.SX) -> ca.SX:
    """1 for a finite flywheel velocity holding at most FLYWHEEL_ENERGY_FACTOR x Ebar (judged only when m_f
    and Ebar are valid; a NaN or an overflow to Inf fails)."""
    bounded = flywheel_energy(par, qf) <= FLYWHEEL_ENERGY_FACTOR * par["Ebar"]
    return ca.logic_and(all_finite(qf), ca.logic_or(ca.logic_not(energy_ok), bounded))


@dataclass(frozen=True)
class EnergyBooks:
    qf: ca.SX          # flywheel velocity the law uses at this sample
    E_flywheel: ca.SX  # its energy
    booked: ca.SX      # the flywheel energy the books carry to the next sample (Ef_next of a good sample)
    removed: ca.SX     # energy the guard took out (>= 0)
    added: ca.SX       # energy the refill put in (>= 0)
    excess: ca.SX      # 1 where the flywheel alone could not absorb what had to go (STATUS_ENERGY_EXCESS)


def with_energy(par: dict[str, ca.SX], qf: ca.SX, E: ca.SX) -> ca.SX:
    """qf rescaled to hold the flywheel energy E >= 0 (its direction kept; from rest: along Vbar's (1, ..., 1))."""
    k = qf.numel()
    E_qf = flywheel_energy(par, qf)
    return ca.if_else(E_qf > _TINY_ENERGY, qf * ca.sqrt(E / ca.fmax(E_qf, _TINY_ENERGY)),
                      ca.sqrt(2.0 * E / (par["m_f"] * k)) * ca.DM.ones(k))


def energy_books(model: RobotModel, par: dict[str, ca.SX], qf: ca.SX, Ef: ca.SX, l_prev: ca.SX,
                 T_hold: ca.SX, U_prev: ca.SX | None = None, h_prev: ca.SX | None = None) -> EnergyBooks:
    """Flywheel correction at a sample, before the law (module docstring). With both switches off the
    flywheel passes through untouched, so the law is the paper's bit for bit. Books that cannot be
    trusted (Ef < 0 or absurd, a non-finite length, a held tension beyond TENSION_MAX) restart from the
    flywheel's own energy (which a good sample with the books on leaves equal to the booked energy:
    _next_state). h_prev, the time since the previous sample, is the refill's budget: the tension of a sample
    does not depend on the step about to be taken, so an FMU can serve it before doStep."""
    Ebar = par["Ebar"]
    guard_on = par["energy_guard"] > 0.5
    E_pred = flywheel_energy(par, qf)
    # Work of the tensions held since the previous sample: the power T^T A^T q' = -T^T dl/dt integrates
    # to -T^T (l(q) - l_prev) for constant T. Mass errors do not enter; encoder noise enters only through l.
    work = -ca.dot(T_hold, model.lengths - l_prev)
    if model.spec.has_gravity and U_prev is not None:
        # gravity did -(U(q) - U_prev) on the robot; the law compensates it, so the flywheel is owed it back
        work = work - (model.U - U_prev)
    books_ok = _all([par["flywheel_update"] > 0.5, Ef >= 0.0, Ef <= FLYWHEEL_ENERGY_FACTOR * Ebar,
                     # a NaN T_hold makes the work NaN, which the finite check refuses
                     largest_within(T_hold, TENSION_MAX), all_finite(ca.vertcat(model.q, l_prev, work))])
    E_booked = ca.if_else(books_ok, Ef - work, E_pred)
    short = ca.logic_and(books_ok, E_booked < 0.0)   # the cables gave the robot more than the flywheel held
    E_target = ca.fmax(E_booked, 0.0)
    added = ca.SX(0.0)
    KE = model.kinetic_energy()
    if h_prev is not None:
        # bounded refill: at most energy_refill x (time since the previous sample) back into the flywheel, never
        # above Ebar (h_prev is written by the step only within [0, h_max])
        deficit = Ebar - KE - E_target
        budget = par["energy_refill"] * ca.fmin(ca.fmax(h_prev, 0.0), par["h_max"])
        added = ca.if_else(par["energy_refill"] > 0.0, ca.fmin(ca.fmax(deficit, 0.0), budget), 0.0)
        E_target = ca.if_else(par["energy_refill"] > 0.0, E_target + added, E_target)
    # The room the robot leaves below Ebar, taken directly: E_target - (KE + E_target - Ebar) cancels when the
    # flywheel holds far more than Ebar (float: E_aug 1.00099 J against Ebar = 1 J).
    room = ca.fmax(Ebar - KE, 0.0)
    E_guarded = ca.if_else(guard_on, ca.fmin(E_target, room), E_target)
    too_much = ca.logic_and(guard_on, KE > Ebar)  # the robot alone is above the reference
    scaled = with_energy(par, qf, E_guarded)
    corrected = ca.logic_or(ca.logic_or(books_ok, guard_on), par["energy_refill"] > 0.0)
    qf_used = ca.if_else(corrected, scaled, qf)
    E_used = flywheel_energy(par, qf_used)
    # The books carry E_guarded itself, not the energy of the rescaled velocity recomputed: in float that
    # recomputation came out low by about 3.5e-8 J per sample on the seed (measured, half a unit in the last
    # place), and booking it drained the augmented energy by 12 % an hour. Booked, the rounding of one sample
    # no longer carries into the next.
    return EnergyBooks(qf=qf_used, E_flywheel=E_used, booked=ca.if_else(corrected, E_guarded, E_used),
                       removed=E_target - E_guarded, added=added, excess=ca.logic_or(short, too_much))


@dataclass(frozen=True)
class GammaChoice:
    nominal: ca.SX
    adaptive: ca.SX     # 1 in adaptive mode
    feasible: ca.SX     # 1 where some gamma >= 0 keeps every tension in the box
    inside: ca.SX       # 1 where gamma_nominal >= 0 gives a line tension inside the box (nominal_inside): no box
    #                     interval is read
    gamma: ca.SX        # the gamma used
    T_law: ca.SX        # a + gamma b
    T_good: ca.SX       # what a good sample delivers: T_law, clipped into the box in adaptive mode
    outside: ca.SX      # 1 where T_law leaves the box by more than the tolerance (fixed mode: bit 32)


def nominal_inside(par: dict[str, ca.SX], tt, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """1 where adaptive mode keeps gamma_nominal without asking for a box interval: gamma_nominal >= 0 and its
    line tension T_a + gamma_nominal T_b inside the box, i.e. gamma_nominal inside the paper's line interval, which
    the interval over the whole null space contains (the line is one of the tensions it searches). Tested on the
    tensions, so the law computes no interval at all. Where round-off puts the line's tension a hair outside the
    box, the interval and the distribution move it back."""
    gamma_nom = par["gamma_nominal"]
    return ca.logic_and(gamma_nom >= 0.0, ca.logic_not(_leaves_box(tt.a + gamma_nom * tt.b, T_min, T_max)))


def _choose_gamma(par: dict[str, ca.SX], tt, box, T0: ca.SX, half: ca.SX,
                  opt: ControllerOptions, minimax: ca.SX | None = None, given: ca.SX | None = None) -> GammaChoice:
    """Fixed mode: gamma_nominal. Adaptive: gamma_nominal where its line tension is inside the box
    (nominal_inside), else gamma_nominal clamped into the box interval intersected with [0, inf), or where that
    is empty the minimax gamma (`minimax`: computed elsewhere), the tension then clipped into the box.

    given (the split law): 1 where the box and the minimax gamma are given, i.e. the law's second run (the finish
    kernel's part of it), which the C API makes only where gamma_nominal's line tension was not inside; 0 on the
    first run, where gamma is
    gamma_nominal, so T_law is that line tension and the inside test reads it instead of a second one. Where the
    first run's tension is not inside, the law runs again: its other values are not used. The gamma and T_law of
    each run are those of the one-piece step."""
    T_min, T_max = par["T_min"], par["T_max"]
    gamma_nom = par["gamma_nominal"]
    adaptive = par["gamma_mode"] > 0.5
    lo_plus = ca.fmax(box.lo, 0.0)
    if minimax is None:
        minimax = tn.minimax_gamma(tt.a, tt.b, T0, half, gamma_nom)
    clamped = ca.fmin(ca.fmax(gamma_nom, lo_plus), box.hi)
    if given is None:
        inside = nominal_inside(par, tt, T_min, T_max)
        feasible = ca.logic_or(inside, holds_nonnegative(box))
        gamma_adapt = ca.if_else(inside, gamma_nom, ca.if_else(feasible, clamped, minimax))
        gamma = ca.if_else(adaptive, gamma_adapt, gamma_nom)
        T_law = tt.a + gamma * tt.b
    else:
        with_box = ca.if_else(holds_nonnegative(box), clamped, minimax)
        gamma = ca.if_else(ca.logic_and(adaptive, given), with_box, gamma_nom)
        T_law = tt.a + gamma * tt.b
        inside = _all([ca.logic_not(given), gamma_nom >= 0.0, ca.logic_not(_leaves_box(T_law, T_min, T_max))])
        feasible = ca.logic_or(inside, holds_nonnegative(box))
    T_clip = _clip(T_law, T_min, T_max)
    return GammaChoice(gamma_nom, adaptive, feasible, inside, gamma, T_law, ca.if_else(adaptive, T_clip, T_law),
                       _outside(T_law, T_min, T_max, opt))


def holds_nonnegative(box: tn.Interval) -> ca.SX:
    """1 where the interval holds some gamma >= 0 (adaptive mode's test; NaN: 0)."""
    return ca.fmax(box.lo, 0.0) <= box.hi


def null_space_mode(par: dict[str, ca.SX]) -> ca.SX | None:
    """1 where the parameters ask for the whole null space (tension_distribution = 1); None where the controller
    is built without the search (controller.tension_distribution = "paper_only": no such parameter)."""
    return par["tension_distribution"] > 0.5 if "tension_distribution" in par else None


def mode_box(par: dict[str, ca.SX], exact: tn.Interval | None, line: tn.Interval) -> tn.Interval:
    """gamma's box interval of the parameters' distribution: exact over the whole null space
    (tension_distribution = 1) or the paper's line (the only one without the search)."""
    null_mode = null_space_mode(par)
    if null_mode is None or exact is None:
        return line
    return tn.Interval(ca.if_else(null_mode, exact.lo, line.lo), ca.if_else(null_mode, exact.hi, line.hi))


def _excess(T: ca.SX, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """How far each cable's T is outside [T_min, T_max] (negative inside): the distance to the box where
    positive, shared by _outside and _leaves_box."""
    return ca.fmax(T_min - T, T - T_max)


def _outside(T: ca.SX, T_min: ca.SX, T_max: ca.SX, opt: ControllerOptions) -> ca.SX:
    """1 where T leaves the box by more than the clip tolerance (fixed mode's LIMITS_VIOLATED)."""
    tol = ca.fmin(opt.clip_tol, opt.clip_tol_rel * (T_max - T_min))
    return ca.mmax(_excess(T, T_min, T_max) - tol) > 0.0


# The distribution's inset: where the line's tension is outside the box, each null-space coordinate goes past
# the nearer end of its interval by up to half the interval's width (modeling.distribution.distribute): off the
# faces of the feasible set, whose vertices switch as the robot moves, so the tension stays continuous.
DIST_INSET = 0.5


@dataclass(frozen=True)
class Distribution:
    T: ca.SX        # the tension delivered where the law asked for the distribution
    failed: ca.SX   # 1 where no tension in the box was found to round-off (then clipped or as computed)


@dataclass(frozen=True)
class DistributionPlan:
    """How the step searches the null space, chosen when the code is generated: by cables (cocircuits of A,
    the cheaper where m <= r: serial arms with many cables) with the basic cables fixed at the spec's start, or
    in an orthonormal null-space basis (the cheaper where m > r: platforms) with its pivots fixed there."""
    by_cables: bool
    order: tuple[int, ...]


def distribution_basis(A: ca.SX, tt: tn.TensionTerms, plan: DistributionPlan) -> ca.SX | None:
    """The null-space basis the distribution searches in (None where it goes by cables): fixed at the spec's start,
    the pivots make it turn continuously with A; where they collapse (N^T N no longer the identity) the pivoted basis,
    well conditioned everywhere, takes over. The interval over the whole null space reads the same basis (it does
    not depend on which)."""
    if plan.by_cables:
        return None
    N_fixed = dist.null_basis(A, tt.A_pinv, plan.order, whitened=tt.W)
    return ca.if_else(dist.basis_ok(N_fixed), N_fixed, dist.null_basis(A, tt.A_pinv, whitened=tt.W))


# Sizes of state members only the built kernels know, per spec and size key: "npre" (the parameter-only values the
# law and the finish kernel read from p_pre: modeling.hoist), "ntail" (the values of the law's first part its
# gamma-dependent part reads: modeling.tail)
_BUILT_SIZES: dict[tuple[str, str], int] = {}


def _built_size(spec: RobotSpec, size: str) -> int:
    """A size `size` of the state's members: known once the kernels are built (kept per spec, so a layer sizing
    the state after them builds nothing)."""
    key = (spec_digest(spec), size)
    if key not in _BUILT_SIZES:
        Controller(spec).kernels  # noqa: B018 (records the sizes)
    return _BUILT_SIZES[key]


def _record_size(spec: RobotSpec, size: str, count: int, what: str, member: str) -> None:
    """Record a built kernel's size `size`: the state table has one per spec, whatever the controller's options."""
    key = (spec_digest(spec), size)
    if _BUILT_SIZES.setdefault(key, count) != count:
        raise RuntimeError(f"{spec.name}: these controller options give the law {count} {what}, another controller "
                           f"of the spec {_BUILT_SIZES[key]}; the state's {member} has one size")


def parameter_terms_size(spec: RobotSpec) -> int:
    """How many parameter-only values the law reads from the state's p_pre (modeling.hoist)."""
    return _built_size(spec, "npre")


def tail_size(spec: RobotSpec) -> int:
    """How many values of the law's first part its gamma-dependent part reads (modeling.tail): the state's tail."""
    return _built_size(spec, "ntail")


itf.register_size("npre", parameter_terms_size)
itf.register_size("ntail", tail_size)


def _distribute(A: ca.SX, N: ca.SX | None, T_law: ca.SX, T_min: ca.SX, T_max: ca.SX, adaptive: ca.SX, tol: ca.SX,
                plan: DistributionPlan, first: tuple[ca.SX, ca.SX] | None = None,
                done: tuple[ca.SX, ca.SX, ca.SX] | None = None,
                last: tuple[ca.SX, ca.SX] | None = None) -> Distribution:
    """T_law moved in null(A) into the box (same wrench): by cables (the basic cables' |det A_B| is checked, ok = 0
    where it collapses; `done`: the free cables fixed by the C API's loop, modeling.distribution.distribute_by_cables)
    or in the basis N of distribution_basis (`first`: the first coordinate's interval from the C API's loop and the
    bounds it used; `last`: the last coordinate's interval from its loop over the cables and the tension before it,
    where first's interval is not read again; modeling.distribution.distribute)."""
    # success: the clip moved the distributed tension by at most 10 x the tolerance (in exact arithmetic it moves
    # it not at all): a decision far from round-off, so the kernels and the one-piece step take it alike
    if plan.by_cables:
        T_d, ok = dist.distribute_by_cables(T_law, A, T_min, T_max, plan.order, rel_tol=tol, inset=DIST_INSET,
                                            ok_tol=10.0 * tol, done=done)
    else:
        assert N is not None, "a distribution in a basis needs distribution_basis's N"
        T_d, ok = dist.distribute(T_law, N, T_min, T_max, rel_tol=tol, inset=DIST_INSET, ok_tol=10.0 * tol,
                                  first=None if first is None else first[0],
                                  bounds=None if first is None else first[1], last=last)
    # where it failed: adaptive mode clips the distributed tension, fixed mode delivers the law's as computed
    return Distribution(ca.if_else(ca.logic_or(ok, adaptive), T_d, T_law), ca.logic_not(ok))


def _leaves_box(T: ca.SX, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """1 where some cable's T is outside [T_min, T_max] at all (where the distribution is asked for)."""
    return ca.mmax(_excess(T, T_min, T_max)) > 0.0


def _bit_set(status: ca.SX, bit: int) -> ca.SX:
    """1 where `bit` is set in a status word held as a float (an exact small integer)."""
    # k - 2 floor(k / 2), not fmod: exact for these small integers (a power-of-two division, floors, a doubling) and
    # a few operations where libm's fmod is a call of dozens of instructions on the safe tension's path; NaN and
    # Inf give NaN, never a set bit, as fmod did
    k = ca.floor(status / bit)
    return k - 2.0 * ca.floor(k / 2.0) > 0.5


def safe_basis(N: ca.SX | None, A: ca.SX, tt: tn.TensionTerms,
               gravity: ca.SX | None) -> tuple[ca.SX, ca.SX] | None:
    """A platform's basis N with what its structure holds after it: the rank measure of A and, under gravity,
    A^+ g, the safe tension's terms (with them and N the safe kernel needs no factor of A A^T of its own); None
    where the distribution has no basis."""
    if N is None:
        return None
    return N, safe_terms(A, tt, gravity)


def safe_terms(A: ca.SX, tt: tn.TensionTerms, gravity: ca.SX | None) -> ca.SX:
    """safe_basis' terms: the rank measure of A and, under gravity, A^+ g."""
    return ca.vertcat(tt.rank_measure, *([tt.pinv_times(A, gravity)] if gravity is not None else []))


def _safe_tension(A: ca.SX, tt, box: tuple[ca.SX, ca.SX, ca.SX], q: ca.SX, T0: ca.SX, T_hold: ca.SX,
                  opt: ControllerOptions, gravity: ca.SX | None = None,
                  basis: tuple[ca.SX, ca.SX] | None = None) -> ca.SX:
    """The tension of a bad sample. Preferred: T0 projected onto the null space of A (zero joint torque;
    under gravity, the tension closest to T0 that holds the robot's weight, A T = g), clipped into the box.
    Where A is unusable: the last valid tension, else the middle of the box, clipped.
    With invalid limits the box is the part of them that is valid (parameter_checks): never below a valid
    T_min, never above a valid T_max, never negative.

    basis: a platform's safe_basis: the projection onto span(N) = null(A), N (N^T N)^-1 N^T T0 (the
    r x r N^T N, not the m x m A A^T, and exact where N is orthonormal only to 1e-3), plus A^+ g.

    box: (lo, hi, limits_ok) of parameter_checks, or as the params kernel cached them (cached_box)."""
    lo, hi, limits_ok = box
    rank_measure = tt.rank_measure
    if basis is not None:
        N, extra = basis
        T_proj = N @ tn.SPDFactor(N.T @ N).solve(N.T @ T0)
        T_null = _clip(T_proj if gravity is None else T_proj + extra[1:], lo, hi)
        rank_measure = extra[0]
    elif gravity is None:
        T_null = _clip(T0 - tt.pinv_times(A, A @ T0), lo, hi)
    else:
        T_null = _clip(T0 + tt.pinv_times(A, gravity - A @ T0), lo, hi)
    # A depends on q only: a NaN velocity, a bad field parameter or a singular J leave it usable.
    A_usable = _all([all_finite(q), limits_ok, rank_measure >= opt.singular_tol, all_finite(T_null)])
    hold_ok = all_within(T_hold, TENSION_MAX)
    T_fallback = _clip(ca.if_else(hold_ok, T_hold, (lo + hi) / 2.0), lo, hi)
    return ca.if_else(A_usable, T_null, T_fallback)


def _status_bits(*, good, g: GammaChoice, invalid, valid_in, singular, ebar_ok, energy_excess, outside,
                 clipped) -> ca.SX:
    """The status word. Saturation and clipping follow from the interval, not from comparing numbers: where
    the box interval is not empty the clip only removes round-off (about 5e-7 N in float at a box edge).
    outside: the delivered tension leaves the box (fixed mode); clipped: a distribution that failed was clipped
    (adaptive mode; where the interval is empty the clip is counted here already)."""
    def flag(cond: ca.SX, bit: int) -> ca.SX:
        return ca.if_else(cond, float(bit), 0.0)

    infeasible = ca.logic_not(g.feasible)
    return (flag(_all([good, g.adaptive, ca.logic_or(g.gamma != g.nominal, infeasible)]), STATUS_GAMMA_SATURATED)
            + flag(ca.logic_or(_all([good, g.adaptive, infeasible]), clipped), STATUS_TENSION_CLIPPED)
            + flag(invalid, STATUS_INVALID_INPUT)
            + flag(ca.logic_and(valid_in, singular), STATUS_SINGULAR)
            + flag(_all([valid_in, ca.logic_not(singular), ca.logic_not(ebar_ok)]), STATUS_EBAR_TOO_SMALL)
            + flag(ca.logic_and(good, ca.logic_and(ca.logic_not(g.adaptive), outside)), STATUS_LIMITS_VIOLATED)
            + flag(ca.logic_and(good, energy_excess), STATUS_ENERGY_EXCESS))


def null_space_interval(A: ca.SX, N: ca.SX | None, a: ca.SX, b: ca.SX, T_min: ca.SX, T_max: ca.SX,
                        tol: ca.SX) -> tn.Interval:
    """gamma's exact box interval over the whole null space of A: the gammas for which some tension in the box
    delivers the wrench of a + gamma b. N: distribution_basis's (None: by cables), read where the cocircuits come
    from a basis; without one, the pivoted basis from A."""
    return tn.Interval(*dist.gamma_interval(a, b, interval_basis(A, N), T_min, T_max, A=A, rel_tol=tol))


def interval_basis(A: ca.SX, N: ca.SX | None) -> ca.SX | None:
    """The basis the interval reads where its cocircuits come from one: the distribution's, or (a robot whose
    distribution goes by cables) the pivoted basis from A; None where they come from A."""
    m, n = A.shape
    if dist.interval_from_rows(m, n):
        return None
    if N is None:
        tt = tn.structure_terms(A)
        N = dist.null_basis(A, tt.A_pinv, whitened=tt.W)
    return N


def matrix_kernel(spec: RobotSpec) -> bool:
    """A kernel making A alone beside the structure kernel, for the finish kernel on the paper's line: where the
    structure holds a null-space basis too (a platform's distribution with the search); elsewhere the structure is
    A alone and serves the finish kernel."""
    return itf.has_basis(spec)


def distribute_from_A(spec: RobotSpec) -> bool:
    """The distribution goes by cables (a serial arm's, cocircuits from A) in a loop: the C API runs each free
    cable's supports (modeling.distribution.by_cables_step), then fixes the cable (by_cables_choose); for m <= 3
    (distribution.loops_from_A), else it is one straight-line kernel."""
    return dist.by_cables(spec.nq, spec.nt) and dist.loops_from_A(spec.nq)


def distribute_loop(spec: RobotSpec) -> bool:
    """The C API runs the distribution in a loop over its supports: by cables (distribute_from_A), or in a basis of
    r >= 2 columns its first coordinate's."""
    if dist.by_cables(spec.nq, spec.nt):
        return distribute_from_A(spec)
    return dist.first_loop(spec.nt, spec.nt - spec.nq)


def interval_from_A(spec: RobotSpec) -> bool:
    """The interval's cocircuits come from A's columns (a serial arm's: cable_support_step), else from a basis
    (support_step)."""
    return dist.interval_from_rows(spec.nq, spec.nt)


def interval_loop(spec: RobotSpec) -> bool:
    """The C API runs the interval over a table of its supports: from a basis, or from A where its supports are
    built one by one (distribution.loops_from_A); else it is one straight-line kernel."""
    return not interval_from_A(spec) or dist.loops_from_A(spec.nq)


def structure_vector(A: ca.SX, basis: tuple[ca.SX, ca.SX] | None, gravity: ca.SX | None = None) -> ca.SX:
    """The structure kernel's output: A and, where the distribution has a basis, its safe_basis, column by column;
    without one, under gravity, the gravity force g at q (the safe tension's, which otherwise would evaluate the
    trigonometry A has just been made from again); dense, so that the C array holds A's structural zeros too."""
    if basis is not None:
        return ca.densify(ca.vertcat(ca.vec(A), ca.vec(basis[0]), basis[1]))
    return ca.densify(ca.vertcat(ca.vec(A), gravity) if gravity is not None else ca.vec(A))


def _unpack_structure(v: ca.SX, A_model: ca.SX, basis: bool) -> tuple[ca.SX, ca.SX | None, ca.SX | None]:
    """A, the basis and its safe-tension terms (safe_basis) from the structure kernel's output v, A with the
    model's structural zeros as exact zeros (a serial arm's cable does not reach the joints beyond its link): the
    kernels that read it fold them away as they did when A came from q."""
    m, n = A_model.shape
    A = ca.SX.zeros(m, n)
    for j in range(n):
        for i in range(m):
            if A_model.has_nz(i, j):
                A[i, j] = v[j * m + i]
    if not basis:  # g at q after A under gravity, else nothing
        return A, None, v[m * n:] if v.numel() > m * n else None
    r = n - m
    return A, ca.reshape(v[m * n:m * n + n * r], n, r), v[m * n + n * r:]


def _gamma_intervals(a: ca.SX, b: ca.SX, T0: ca.SX, T_min: ca.SX, T_max: ca.SX):
    """The paper's eq. (34) interval, the exact inscribed-ball interval and the exact box interval of the line
    a + gamma b (the paper's line interval)."""
    r = tn.inscribed_radius(T_min, T_max)
    return tn.paper_interval(a, b, T0, r), tn.ball_interval(a, b, T0, r), tn.box_interval(a, b, T_min, T_max)


def _next_state(model: RobotModel, par: dict[str, ca.SX], good, qf_ok, qf, qf_euler, books: EnergyBooks):
    """(qf held on a bad sample, qf, Ef and l_prev for the next sample). Bad samples hold the flywheel (an
    implausible one is emptied) and restart the books; the lengths and the potential energy U_next are taken
    where finite, else 0.

    With the books on, a good sample's next flywheel is the Euler direction with the booked energy: its Euler
    magnitude is unbooked (any size: the books alone carry the energy), and a bad sample, which restarts the
    books from the flywheel it holds, would otherwise restart them from that magnitude (639,148 J against
    Ebar = 3 J seen on a spinning spatial platform)."""
    qf_hold = ca.if_else(qf_ok, qf, ca.DM.zeros(model.spec.nf))
    books_on = par["flywheel_update"] > 0.5
    qf_good = ca.if_else(books_on, with_energy(par, qf_euler, ca.fmax(books.booked, 0.0)), qf_euler)
    # where q is not finite the sample is bad and the books restart (Ef_next < 0): l_next is then never read
    l_next = _finite_or_zero(model.lengths)
    return (qf_hold, ca.if_else(good, qf_good, qf_hold), ca.if_else(good, books.booked, -1.0), l_next)


def _port_function(name: str, in_ports, out_ports, sym: dict[str, ca.SX], values: dict[str, ca.SX],
                   defaults: bool = False) -> ca.Function:
    """The CasADi Function of a port table. The table is read here, not at import: a port added to it
    reaches the Function, and every layer rendered from the Function and the table."""
    inputs, outputs = itf.names(in_ports), itf.names(out_ports)
    missing = [x for x in outputs if x not in values]
    if missing:
        raise KeyError(f"output port(s) {', '.join(missing)} of modeling.interface have no value in {name} "
                       f"(Controller.extra_step_values)")
    # cse: the model builds sin(q_i), M(q), ... in several places; sharing them shrinks the kernel ~17%
    opts: dict = {"cse": True}
    if defaults:
        opts["default_in"] = [port.default for port in in_ports]
    return ca.Function(name, [sym[x] for x in inputs], [values[x] for x in outputs], inputs, outputs, opts)


class Controller:
    def __init__(self, spec: RobotSpec, options: ControllerOptions = ControllerOptions()):
        self.spec = spec
        self.options = options
        self.model = robot_model(spec)

    def _symbols(self, ports: tuple[itf.Port, ...]) -> dict[str, ca.SX]:
        model = self.model
        given = {"q": model.q, "dq": model.dq}
        return {p.name: given.get(p.name, ca.SX.sym(p.name, p.dim(self.spec))) for p in ports}

    @cached_property
    def step(self) -> ca.Function:
        """The whole sample in one Function: the reference the kernels are checked against."""
        sym = self._symbols(itf.STEP_INPUTS)
        values = self._sample(sym)
        return _port_function(f"{self.spec.name}_pvfc_step_raw", itf.STEP_INPUTS, itf.STEP_OUTPUTS, sym, values,
                              defaults=True)

    def _sample(self, sym: dict[str, ca.SX], split: bool = False) -> dict[str, ca.SX]:
        """The values of the step's outputs. split: the law kernel's (modeling.interface.law_outputs()): the
        minimax gamma is the input gamma_mm, a bad sample's safe tension and the diagnostic intervals are
        left to their own kernels."""
        spec, opt, model = self.spec, self.options, self.model
        m = spec.nq
        q, dq, qf, T_hold, h, p = (sym[x] for x in ("q", "dq", "qf", "T_hold", "h", "p"))
        par = unpack_parameters(spec, p)
        # split: the checks are the params kernel's, cached in the state (parameter_checks' ok, energy_ok)
        chk = parameter_checks(spec, p) if not split else ParameterFlags(sym["p_ok"][0] > 0.5, sym["p_ok"][1] > 0.5)
        T_min, T_max = par["T_min"], par["T_max"]
        T0 = (T_min + T_max) / 2.0
        half = (T_max - T_min) / 2.0

        # --- input validation -----------------------------------------------------------------
        qf_ok = flywheel_plausible(par, qf, chk.energy_ok)
        h_ok = _all([h >= 0, h <= par["h_max"]])  # a valid step; the next sample's refill budget where it is
        valid_in = _all([all_finite(ca.vertcat(q, dq, model.kinetic_energy())), qf_ok,
                         h_ok, chk.ok, sym["ready"] > 0.5])

        # --- energy books and guard, then the law with the corrected flywheel ---------------------
        books = energy_books(model, par, qf, sym["Ef"], sym["l_prev"], T_hold, sym["U_prev"], sym["h_prev"])
        law = pvfc_terms(model, books.qf, par)
        A = model.A
        # under gravity the cables also carry the robot's weight: A T = tau_m + g (zero g: the expressions
        # of the zero-gravity law, unchanged)
        gravity = model.g if spec.has_gravity else None
        tt = tn.structure_terms(A, law.tau_G[:m] if gravity is None else law.tau_G[:m] + gravity, law.tau_R[:m], T0)
        singular = ca.logic_or(tt.rank_measure < opt.singular_tol, law.jac_measure < opt.jacobian_tol)
        # gamma's box interval: the paper's line (tension_distribution = 0), or exact over the whole null space.
        # Adaptive mode reads it only where gamma_nominal's line tension leaves the box, so the split law computes
        # neither: it has the line's from the minimax kernel, the null space's (a vertex search costing more than
        # the rest of the law) from the interval kernel.
        null_mode = null_space_mode(par)
        if split:
            box = tn.Interval(sym["gamma_box"][0], sym["gamma_box"][1])
        else:
            paper, ball, line = _gamma_intervals(tt.a, tt.b, T0, T_min, T_max)
            # the basis the structure kernel gives the interval, distribute and safe kernels
            basis = distribution_basis(A, tt, self.distribution_plan) if null_mode is not None else None
            box = mode_box(par, null_space_interval(A, basis, tt.a, tt.b, T_min, T_max, sym["dist_tol"])
                           if null_mode is not None else None, line)

        g = _choose_gamma(par, tt, box, T0, half, opt, sym["gamma_mm"] if split else None,
                          sym["box_given"] > 0.5 if split else None)
        gamma_nom, gamma, T_law, T_good = g.nominal, g.gamma, g.T_law, g.T_good

        # Explicit Euler on the flywheel with the gamma actually used (the books keep only its direction).
        tau_f = law.tau_G[m:] + gamma * law.tau_R[m:]
        qf_euler = books.qf + h * tau_f / par["m_f"]

        # A sample whose law gives an absurd tension, torque or flywheel is refused like a bad input.
        law_ok = ca.logic_and(ca.logic_not(singular), law.ebar_ok)
        # T_good is T_law, or T_law clipped into a box the parameter checks found valid: a number where T_law is
        outputs_ok = _all([all_finite(T_law), largest_within(T_good, TENSION_MAX), all_finite(A @ T_good),
                           flywheel_plausible(par, books.qf, chk.energy_ok),
                           flywheel_plausible(par, qf_euler, chk.energy_ok)])
        good = _all([valid_in, law_ok, outputs_ok])
        bad = ca.logic_not(good)

        # --- what the sample delivers: the law's tension, or a safe one ---------------------------
        refused = ca.logic_or(ca.logic_not(valid_in), ca.logic_and(law_ok, ca.logic_not(outputs_ok)))
        # the line's tension leaves the box: search the null space for a tension inside with the same wrench
        # (fixed mode: whether some tension in the box exists is the distribution's own finding; adaptive mode
        # distributes only a gamma inside the interval, not the minimax one)
        need_dist = (_all([good, null_mode, _leaves_box(T_law, T_min, T_max),
                           ca.logic_or(ca.logic_not(g.adaptive), g.feasible)])
                     if null_mode is not None else ca.SX(0.0))
        if split:
            # a good sample's A T is finite (outputs_ok): the safe kernel adds that check on bad ones; the
            # distribute kernel replaces T, tau and adds the bits of a failed distribution
            T_out, invalid = T_good, refused
            outside, clipped = ca.logic_and(g.outside, ca.logic_not(need_dist)), ca.SX(0.0)
        else:
            if null_mode is not None:
                d = _distribute(A, basis, T_law, T_min, T_max, g.adaptive, sym["dist_tol"], self.distribution_plan)
                T_sel = ca.if_else(need_dist, d.T, T_good)
                failed = ca.logic_and(need_dist, d.failed)
                outside = ca.logic_and(g.outside, ca.logic_or(ca.logic_not(need_dist), failed))
            else:
                T_sel, failed, outside = T_good, ca.SX(0.0), g.outside
            assert isinstance(chk, ParameterChecks), "the one-piece step checks the parameters itself"
            T_out = ca.if_else(bad, _safe_tension(A, tt, (chk.lo, chk.hi, chk.limits_ok), q, T0, T_hold, opt, gravity,
                                                  safe_basis(basis, A, tt, gravity)), T_sel)
            invalid = ca.logic_or(refused, ca.logic_not(all_finite(A @ T_out)))
            clipped = ca.logic_and(failed, g.adaptive)
        # split: a good sample's A T_good passed the finite check (saturate would return it as it is), a bad one's
        # tau is the safe kernel's
        tau_out = A @ T_out if split else saturate(A @ T_out)
        status = _status_bits(good=good, g=g, invalid=invalid, valid_in=valid_in, singular=singular,
                              ebar_ok=law.ebar_ok, energy_excess=books.excess, outside=outside, clipped=clipped)

        empty = tn.Interval.empty()
        box_out = box.select(good, empty)
        gamma_out = ca.if_else(good, gamma, ca.if_else(ca.fabs(gamma_nom) <= GAMMA_UNBOUNDED, gamma_nom, 0.0))

        qf_hold, qf_next, Ef_next, l_next = _next_state(model, par, good, qf_ok, qf, qf_euler, books)

        values = {
            "T": T_out, "tau": tau_out, "gamma": gamma_out, "gamma_min": box_out.lo, "gamma_max": box_out.hi,
            "E_aug": saturate(law.E_aug), "E_field": saturate(law.E_field),
            # a bad sample's held flywheel has an energy only where m_f is valid (an invalid m_f read -1e38)
            "E_flywheel": saturate(ca.if_else(good, books.E_flywheel,
                                              ca.if_else(chk.energy_ok, flywheel_energy(par, qf_hold), 0.0))),
            "E_removed": ca.if_else(good, saturate(books.removed), 0.0),
            "E_added": ca.if_else(good, saturate(books.added), 0.0),
            "status": status, "T_a": _finite_or_zero(tt.a), "T_b": _finite_or_zero(tt.b),
            "qf_next": qf_next, "Ef_next": Ef_next, "l_next": l_next, "U_next": self._potential_now(),
            "h_next": ca.if_else(h_ok, h, 0.0),  # 0 where h is not a valid step (the sample is refused)
        }
        if split:
            # a sample refused whatever gamma (bad input, singular, Ebar too small) needs no minimax
            rare = _all([g.adaptive, valid_in, law_ok])
            given = sym["box_given"] > 0.5
            asked = _all([rare, ca.logic_not(g.inside), ca.logic_not(given)])
            # the whole null space: the interval kernel gives the interval and says whether the minimax is needed;
            # the paper's line: the minimax kernel gives the line's interval and the minimax gamma
            values["need_interval"] = ca.logic_and(asked, null_mode) if null_mode is not None else ca.SX(0.0)
            values["need_minimax"] = ca.logic_and(asked, ca.logic_not(null_mode)) if null_mode is not None else asked
            values["need_distribution"] = need_dist
        else:
            paper_out, ball_out = paper.select(good, empty), ball.select(good, empty)
            values["gamma_paper"] = ca.vertcat(paper_out.lo, paper_out.hi)
            values["gamma_ball"] = ca.vertcat(ball_out.lo, ball_out.hi)
        if split:
            # a bad sample's safe kernel replaces T, tau and status after the law kernel: a port of the hook
            # must not be computed from them (its value would be the law's, not the delivered one)
            shown = {k: v for k, v in values.items() if k not in ("T", "tau", "status")}
            try:
                values.update(self.extra_step_values(law, books, shown))
            except KeyError as exc:
                raise ValueError(f"an extra step output uses {exc}, which the safe kernel replaces on a bad sample "
                                 f"after the law kernel; compute it from the law's own terms") from exc
        else:
            values.update(self.extra_step_values(law, books, values))
        return values

    @cached_property
    def kernels(self) -> dict[str, ca.Function]:
        """The step as the C API calls it (modeling.interface): "law" every sample; "interval" when the law asks
        for it (need_interval: gamma's interval over the whole null space); "minimax" when the law asks for it
        (need_minimax: the paper's line, whose interval it gives with the minimax gamma) or the interval kernel does
        (no gamma >= 0 in the interval), then "finish" with them (the law's gamma-dependent part from the law's tail
        and A: the structure kernel's, or where it did not run "matrix", A alone; modeling.tail);
        "distribute" when the law asks for it (need_distribution: the line's tension leaves the box); "safe" on a
        bad sample; "diagnostics" (the box, the paper's and the ball interval) on request; "params"
        (the parameter checks, p_ok) when the parameters differ from those the state's p_ok belongs to. Together
        they equal `step` bit for bit off the rare path, to round-off on it (gamma passes a kernel boundary as a
        number)."""
        spec = self.spec
        name = spec.name
        law_sym = self._symbols(tuple(port for port in itf.law_inputs() if port.name != "p_pre"))
        given = self._symbols((itf.GAMMA_MM, itf.GAMMA_BOX))
        box_given = ca.SX.sym("box_given")
        out_names = [x for x in itf.names(itf.law_outputs()) if x != "tail"]
        sample = self._sample({**law_sym, **given, "box_given": box_given}, split=True)
        sample = {x: sample[x] for x in out_names}
        # the law's first run (no box given: gamma_nominal) and its run with the box given (the C API's second run
        # on the rare path), sharing every node that does not depend on the box
        late = ca.vertcat(given["gamma_mm"], given["gamma_box"], box_given)
        law_values = specialise(sample, late, ca.DM.zeros(4))
        second = specialise(sample, box_given, ca.DM.ones(1))
        # the second run's gamma-dependent part from what it reads of the rest (the tail, which the first run gives
        # too): the finish kernel, which replaces the second run
        tail = split_tail(second, ca.vertcat(given["gamma_mm"], given["gamma_box"]), law_sym["p"], self.model.A)
        law_values["tail"] = tail.values
        inputs = [port for port in itf.law_inputs() if port.name != "p_pre"] + [itf.GAMMA_MM, itf.GAMMA_BOX]
        self._unspecialised = _port_function(f"{name}_pvfc_law_any_raw", (*inputs, itf.Port("box_given", "1", "", "")),
                                             itf.law_outputs()[:-1], {**law_sym, **given, "box_given": box_given},
                                             sample, defaults=True)
        finish_names = itf.names(itf.finish_outputs(tail.outputs))
        # what depends on the parameters alone is the params kernel's, cached in the state (p_pre): one table for
        # the law and the finish kernel
        out_names.append("tail")
        terms = hoist([law_values[x] for x in out_names] + [tail.outputs[x] for x in finish_names], law_sym["p"])
        law_sym["p_pre"] = terms.symbol
        _record_size(spec, "npre", terms.values.numel(), "parameter-only values", "p_pre")
        _record_size(spec, "ntail", tail.values.numel(), "values in its tail", "tail")
        law = _port_function(f"{name}_pvfc_law_raw", itf.law_inputs(), itf.law_outputs(), law_sym,
                             dict(zip(out_names, terms.outputs[:len(out_names)])), defaults=True)
        finish_sym = {**law_sym, **given, "tail": tail.symbol, "matrix": tail.matrix}
        finish_values = dict(zip(finish_names, terms.outputs[len(out_names):]))
        # the law's inputs the finish kernel reads, and no others: the C step's pointer array is sized by the kernel
        # with the most
        read = ca.vertcat(*finish_values.values())
        finish_in = tuple(port for port in itf.finish_inputs()
                          if port.name in ("gamma_mm", "gamma_box", "tail", "matrix")
                          or ca.depends_on(read, finish_sym[port.name]))
        finish = _port_function(f"{name}_pvfc_finish_raw", finish_in, itf.finish_outputs(finish_names), finish_sym,
                                finish_values, defaults=True)

        sym = self._symbols(itf.MINIMAX_INPUTS + itf.SAFE_INPUTS + itf.DIAGNOSTICS_INPUTS + itf.DISTRIBUTE_INPUTS
                            + itf.INTERVAL_INPUTS)
        par = unpack_parameters(spec, sym["p"])
        T_min, T_max = par["T_min"], par["T_max"]
        T0, half = (T_min + T_max) / 2.0, (T_max - T_min) / 2.0
        a, b = sym["T_a"], sym["T_b"]
        # the line's intervals from the law's T_a, T_b: the minimax kernel gives its box interval, the diagnostics all
        paper, ball, line = _gamma_intervals(a, b, T0, T_min, T_max)
        minimax = _port_function(f"{name}_pvfc_minimax_raw", itf.MINIMAX_INPUTS, itf.MINIMAX_OUTPUTS, sym,
                                 {"gamma_mm": tn.minimax_gamma(a, b, T0, half, par["gamma_nominal"]),
                                  "gamma_box": ca.vertcat(line.lo, line.hi)})
        # the same in three kernels, the C API running the first two over the cables: each cable's lines and row,
        # then its crossings (which also intersect the line's interval, cable by cable), then the end
        any_active = tn.minimax_lines(a, b, T0, half)[3]
        acc_mm = ca.SX.sym("acc", 3)
        loop = {"minimax_line": tn.minimax_line(f"{name}_pvfc_minimax_line_raw"),
                "minimax_row": tn.minimax_cable(spec.nt, f"{name}_pvfc_minimax_row_raw"),
                "minimax_end": _port_function(f"{name}_pvfc_minimax_end_raw", itf.MINIMAX_END_INPUTS,
                                              itf.MINIMAX_OUTPUTS, {**sym, "acc": acc_mm},
                                              {"gamma_mm": tn.minimax_end(acc_mm[0], any_active,
                                                                          par["gamma_nominal"]),
                                               "gamma_box": ca.vertcat(tn.clamp_big(acc_mm[1]),
                                                                       tn.clamp_big(acc_mm[2]))})}

        model, opt = self.model, self.options
        # A and the distribution's basis at q, once per sample for the interval, distribute and safe kernels
        A = model.A
        plan = self.distribution_plan
        gravity = model.g if spec.has_gravity else None
        search = spec.controller.null_space_search
        # without a basis (no search, or an arm's distribution by cables) the structure is A alone (under gravity
        # with g at q): the safe tension is then made from A
        has_basis = matrix_kernel(spec)
        matrix_fn = _port_function(f"{name}_pvfc_matrix_raw", itf.STRUCTURE_INPUTS, itf.MATRIX_OUTPUTS,
                                   {"q": model.q}, {"matrix": structure_vector(A, None)})
        if has_basis:
            # A platform's structure: A (the matrix kernel, which alone serves the finish kernel on the paper's
            # line), then from that A the basis kernel's W, P's diagonal and the safe tension's terms, and the basis a
            # column at a time (basis_column, the same code for each column, at the fixed pivots and where they
            # collapse at basis_pivot's): null_basis's arithmetic without its picks over the cables, A's code once in
            # the image. The structure is the same in one graph (distribution_basis), the values the C step makes.
            A_sym = ca.SX.sym("matrix", spec.nq * spec.nt)
            A_in = _unpack_structure(A_sym, A, False)[0]
            m = spec.nq
            # A A^T one cable at a time (gram), then its factor and the safe tension's terms (basis), then W and P's
            # diagonal one cable at a time (whiten): the code of one cable once in the image, not n times
            gram_fn = tn.gram_step(m, f"{name}_pvfc_basis_gram_raw")
            whiten_fn = tn.whiten_step(m, f"{name}_pvfc_basis_whiten_raw")
            tt_in = tn.structure_terms(A_in, S=tn.gram_by_cables(A_in, gram_fn))
            extra = structure_vector(A_in, safe_basis(distribution_basis(A_in, tt_in, plan), A_in, tt_in, gravity))
            nk = spec.nq * spec.nt
            S_sym = ca.SX.sym("gram", tn.gram_size(m))
            tt_S = tn.structure_terms(A_in, S=tn.gram_unpacked(S_sym, m))
            assert tt_S.factor is not None, "structure_terms makes the factor"
            basis_fn = _port_function(f"{name}_pvfc_basis_raw", itf.BASIS_INPUTS, itf.BASIS_OUTPUTS,
                                      {"q": model.q, "matrix": A_sym, "gram": S_sym},
                                      {"terms": safe_terms(A_in, tt_S, gravity),
                                       "factor": tn.factor_packed(tt_S.factor)})
            whole = ca.Function("basis_whole", [model.q, A_sym], [extra[nk:]], {"cse": True})
            A_q = matrix_fn(model.q)
            structure = ca.Function(f"{name}_pvfc_structure_raw", [model.q],
                                    [ca.vertcat(A_q, whole(model.q, A_q))], ["q"], ["structure"], {"cse": True})
            column_fn = dist.basis_column_step(spec.nq, spec.nt, f"{name}_pvfc_basis_column_raw")
            pivot_fn = dist.basis_pivot_step(spec.nt, spec.nt - spec.nq, f"{name}_pvfc_basis_pivot_raw")
        else:
            structure = _port_function(f"{name}_pvfc_structure_raw", itf.STRUCTURE_INPUTS, itf.STRUCTURE_OUTPUTS,
                                       {"q": model.q}, {"structure": structure_vector(A, None, gravity)})
        if structure.numel_out(0) != itf.structure_size(spec):  # the C state's scratch is sized from the table
            raise RuntimeError(f"{name}: the structure kernel gives {structure.numel_out(0)} values, "
                               f"modeling.interface.structure_size says {itf.structure_size(spec)}")
        A_s, N_s, extra_s = _unpack_structure(sym["structure"], A, has_basis)

        # a bad sample's tension from the structure kernel's A (the bits of model.A at q) and A^+ made from it, or
        # a platform's from its basis and extra terms
        tt_s = tn.structure_terms(A_s)
        # the box as the params kernel cached it (p_box), not checked again; without a basis, g at q from the
        # structure too (gravity: the structure kernel's, or None)
        gravity_s = gravity if N_s is not None else extra_s
        T_safe = _safe_tension(A_s, tt_s, cached_box(spec, sym["p_box"]), model.q, T0, sym["T_hold"], opt, gravity_s,
                               (N_s, extra_s) if N_s is not None and extra_s is not None else None)
        tau_raw = A_s @ T_safe
        newly = ca.logic_and(ca.logic_not(all_finite(tau_raw)),
                             ca.logic_not(_bit_set(sym["status_in"], STATUS_INVALID_INPUT)))
        safe = _port_function(f"{name}_pvfc_safe_raw", itf.SAFE_INPUTS, itf.SAFE_OUTPUTS, sym,
                              {"T": T_safe, "tau": saturate(tau_raw),
                               "status": sym["status_in"] + ca.if_else(newly, float(STATUS_INVALID_INPUT), 0.0)})

        good = _all([ca.logic_not(_bit_set(sym["status"], bit))
                     for bit in (STATUS_INVALID_INPUT, STATUS_SINGULAR, STATUS_EBAR_TOO_SMALL)])
        # the null space's interval is the interval kernel's, not a second copy
        box = mode_box(par, tn.Interval(sym["gamma_box"][0], sym["gamma_box"][1]), line)
        empty = tn.Interval.empty()
        box_out, paper_out, ball_out = box.select(good, empty), paper.select(good, empty), ball.select(good, empty)
        diagnostics = _port_function(f"{name}_pvfc_diagnostics_raw", itf.DIAGNOSTICS_INPUTS,
                                     itf.diagnostics_outputs(), sym,
                                     {"gamma_min": box_out.lo, "gamma_max": box_out.hi,
                                      "gamma_paper": ca.vertcat(paper_out.lo, paper_out.hi),
                                      "gamma_ball": ca.vertcat(ball_out.lo, ball_out.hi)})
        params = _port_function(f"{name}_pvfc_params_raw", itf.PARAMS_INPUTS, itf.PARAMS_OUTPUTS, sym,
                                {"p_ok": parameter_flags(spec, sym["p"]), "p_box": parameter_box(spec, sym["p"]),
                                 "p_pre": ca.substitute(terms.values, law_sym["p"], sym["p"])})
        common = {"law": law, "finish": finish, "minimax": minimax, "structure": structure, "safe": safe,
                  "diagnostics": diagnostics, "params": params, **loop}
        if not search:
            return common

        exact = null_space_interval(A_s, N_s, a, b, T_min, T_max, sym["dist_tol"])
        interval = _port_function(f"{name}_pvfc_interval_raw", itf.INTERVAL_INPUTS, itf.INTERVAL_OUTPUTS, sym,
                                  {"gamma_box": ca.vertcat(exact.lo, exact.hi),
                                   # the law's test: where the interval holds no gamma >= 0 it needs the minimax
                                   "need_minimax": ca.logic_not(holds_nonnegative(exact))},
                                  defaults=True)

        # where the C API loops (interval_loop): the same interval in three kernels, the middle one run over the
        # supports, their cocircuits from A's columns (an arm's, interval_from_A) or from a basis
        if interval_loop(spec):
            if interval_from_A(spec):
                R, Ab = dist.cable_rows(a, b, T_min, T_max, A_s)
                loop["interval_rows"] = _port_function(f"{name}_pvfc_interval_rows_raw", itf.INTERVAL_INPUTS,
                                                       itf.INTERVAL_CABLE_ROWS_OUTPUTS, sym,
                                                       {"rows": ca.vec(R), "Ab": Ab}, defaults=True)
                loop["interval_support"] = dist.two_supports(dist.cable_support_step(spec.nq, spec.nt), spec.nt,
                                                             f"{name}_pvfc_interval_support_raw")
            else:
                R, floor = dist.basis_rows(a, b, T_min, T_max, sym["dist_tol"])
                basis = interval_basis(A_s, N_s)
                assert basis is not None, "the interval's loop from a basis reads one"
                loop["interval_rows"] = _port_function(f"{name}_pvfc_interval_rows_raw", itf.INTERVAL_INPUTS,
                                                       itf.INTERVAL_ROWS_OUTPUTS, sym,
                                                       {"rows": ca.vec(R), "minors": dist.basis_minors(basis),
                                                        "floor": floor}, defaults=True)
                r = spec.nt - spec.nq
                loop["interval_support"] = dist.two_supports(dist.support_step(r), 2 * (r + 1),
                                                             f"{name}_pvfc_interval_support_raw")
            acc = ca.SX.sym("acc", 2)
            ends = tn.Interval(*dist.interval_end(acc))
            loop["interval_end"] = _port_function(f"{name}_pvfc_interval_end_raw", itf.INTERVAL_END_INPUTS,
                                                  itf.INTERVAL_OUTPUTS, {"acc": acc},
                                                  {"gamma_box": ca.vertcat(ends.lo, ends.hi),
                                                   "need_minimax": ca.logic_not(holds_nonnegative(ends))})

        adaptive = par["gamma_mode"] > 0.5
        T_law = a + sym["gamma"] * b
        d = _distribute(A_s, N_s, T_law, T_min, T_max, adaptive, sym["dist_tol"], plan)
        bits = ca.if_else(adaptive, float(STATUS_TENSION_CLIPPED),
                          ca.if_else(_outside(T_law, T_min, T_max, opt), float(STATUS_LIMITS_VIOLATED), 0.0))
        distribute = _port_function(f"{name}_pvfc_distribute_raw", itf.DISTRIBUTE_INPUTS, itf.DISTRIBUTE_OUTPUTS,
                                    sym, {"T": d.T, "tau": saturate(A_s @ d.T),
                                          "status": sym["status_in"] + ca.if_else(d.failed, bits, 0.0)},
                                    defaults=True)
        if distribute_from_A(spec):
            # the same distribution in four kernels, the C API running the support kernel over each free cable's
            # supports and the choose kernel after them
            m, n = spec.nq, spec.nt
            R = dist.by_cables_rows(T_law, A_s, T_min, T_max)
            loop["distribute_rows"] = _port_function(
                f"{name}_pvfc_distribute_rows_raw", itf.DISTRIBUTE_INPUTS, itf.DISTRIBUTE_CABLE_ROWS_OUTPUTS, sym,
                {"rows": ca.vec(R), "bounds": dist.by_cables_bounds(T_law, R, T_min, T_max, sym["dist_tol"])},
                defaults=True)
            loop["distribute_support"] = dist.two_supports(dist.by_cables_step(m, n), n,
                                                           f"{name}_pvfc_distribute_support_raw")
            loop["distribute_choose"] = dist.by_cables_choose(m, DIST_INSET, f"{name}_pvfc_distribute_choose_raw")
            w = dist.BY_CABLES_ROW + m
            rows, bounds, W = ca.SX.sym("rows", w * n), ca.SX.sym("bounds", 3), ca.SX.sym("W", m)
            d_end = _distribute(A_s, N_s, T_law, T_min, T_max, adaptive, sym["dist_tol"], plan,
                                done=(ca.reshape(rows, w, n), bounds, W))
            loop["distribute_end"] = _port_function(
                f"{name}_pvfc_distribute_end_raw", itf.DISTRIBUTE_CABLE_END_INPUTS, itf.DISTRIBUTE_OUTPUTS,
                {**sym, "rows": rows, "bounds": bounds, "W": W},
                {"T": d_end.T, "tau": saturate(A_s @ d_end.T),
                 "status": sym["status_in"] + ca.if_else(d_end.failed, bits, 0.0)}, defaults=True)
        elif distribute_loop(spec):
            # the same distribution in three kernels, the C API running the middle one over the first coordinate's
            # supports
            assert N_s is not None, "the distribution's loop reads a basis"
            r = spec.nt - spec.nq
            scale, reach, floor = dist.distribution_bounds(T_law, T_min, T_max, sym["dist_tol"])
            loop["distribute_rows"] = _port_function(
                f"{name}_pvfc_distribute_rows_raw", itf.DISTRIBUTE_INPUTS, itf.DISTRIBUTE_ROWS_OUTPUTS, sym,
                {"rows": ca.vec(dist.first_rows(T_law, N_s, T_min, T_max)), "minors": dist.first_minors(N_s),
                 "bounds": ca.vertcat(reach, floor, scale)}, defaults=True)
            loop["distribute_support"] = dist.two_supports(dist.first_support_step(r), 2 * r,
                                                           f"{name}_pvfc_distribute_support_raw")
            # then the coordinates before the last, the last one's interval cable by cable (the C API's loop over
            # the cables, one a call: a cable's code is small, its flash more than its call) and the end
            acc, bounds = ca.SX.sym("acc", 2), ca.SX.sym("bounds", 3)
            cur = dist.distribute_before_last(T_law, N_s, T_min, T_max, acc, bounds, DIST_INSET)
            loop["distribute_mid"] = _port_function(
                f"{name}_pvfc_distribute_mid_raw", itf.DISTRIBUTE_MID_INPUTS, itf.DISTRIBUTE_MID_OUTPUTS,
                {**sym, "acc": acc, "bounds": bounds},
                {"rows": ca.vec(dist.last_rows(cur, N_s, T_min, T_max)), "cur": cur}, defaults=True)
            loop["distribute_last"] = dist.last_support_step(f"{name}_pvfc_distribute_last_raw")
            last, cur_in = ca.SX.sym("last", 2), ca.SX.sym("cur", spec.nt)
            d_end = _distribute(A_s, N_s, T_law, T_min, T_max, adaptive, sym["dist_tol"], plan, first=(acc, bounds),
                                last=(last, cur_in))
            loop["distribute_end"] = _port_function(
                f"{name}_pvfc_distribute_end_raw", itf.DISTRIBUTE_END_INPUTS, itf.DISTRIBUTE_OUTPUTS,
                {**sym, "bounds": bounds, "last": last, "cur": cur_in},
                {"T": d_end.T, "tau": saturate(A_s @ d_end.T),
                 "status": sym["status_in"] + ca.if_else(d_end.failed, bits, 0.0)}, defaults=True)
        made = {**common, "interval": interval, "distribute": distribute, **loop}
        if has_basis:
            # A alone, for the finish kernel on the paper's line, and the rest of the structure from it (where the
            # distribution goes by cables the structure is A alone and serves the finish kernel too)
            made["matrix"], made["basis"] = matrix_fn, basis_fn
            made["basis_column"], made["basis_pivot"] = column_fn, pivot_fn
            made["basis_gram"], made["basis_whiten"] = gram_fn, whiten_fn
            # a platform's A in C: what a cable's column needs of q once (pose), then one cable's column over the
            # spec's table of body points and anchors (cable_column); a serial arm's (more cables than joints but
            # fewer than twice as many) stays the matrix kernel
            if isinstance(model, ParallelModel):
                made["pose"] = ca.Function(f"{name}_pvfc_pose_raw", [model.q], [model.pose_terms()], ["q"],
                                           ["pose"], {"cse": True})
                made["cable_column"] = model.cable_column_step(f"{name}_pvfc_cable_column_raw")
        return {k: made[k] for k in ("law", "finish", "minimax", "structure", "matrix", "pose", "cable_column",
                                     "basis_gram", "basis",
                                     "basis_whiten", "basis_column", "basis_pivot", "interval", "safe", "diagnostics",
                                     "params", "distribute", *loop)
                if k in made}

    @property
    def unspecialised_law(self) -> ca.Function:
        """The law before it is specialised to its two runs: gamma_mm, gamma_box and box_given are inputs (the law's
        inputs without p_pre: the parameter-only values computed from p). What the C API's law computed with
        box_given = 0 (first run) or 1 (second run) at run time; the law and the finish kernel are checked against
        it. For the tests."""
        self.kernels  # noqa: B018 (made with them)
        return self._unspecialised

    @cached_property
    def loop_runs(self) -> dict[str, dict[str, int]]:
        """How often one call of a kernel the C API runs in a loop calls each of its middle kernels (the rows of
        its tables: the support kernels take two supports a call)."""
        spec = self.spec
        m, n = spec.nq, spec.nt
        r = n - m
        supports = dist.cable_supports(n, m) if interval_from_A(spec) else dist.supports(n, r)
        out = {"minimax": {"row": n, "line": n}}
        if interval_loop(spec):
            out["interval"] = {"support": len(dist.in_pairs(supports))}
        if distribute_from_A(spec):
            groups = dist.by_cables_groups(self.distribution_plan.order, m)
            out["distribute"] = {"support": sum(len(dist.in_pairs(group)) for _, group in groups), "choose": r}
        elif distribute_loop(spec):
            out["distribute"] = {"support": len(dist.in_pairs(dist.supports(n, r - 1))), "mid": 1, "last": n}
        return out

    @cached_property
    def distribution_plan(self) -> DistributionPlan:
        """By cables where m <= r, else in a basis; the order from A at the spec's start."""
        A0 = np.array(ca.Function("A", [self.model.q], [self.model.A])(start_configuration(self.spec)), dtype=float)
        m, n = A0.shape
        if dist.by_cables(m, n):
            return DistributionPlan(True, dist.cable_order(A0)[0])
        return DistributionPlan(False, dist.pivot_order(A0)[0])

    def _potential_now(self) -> ca.SX:
        """The robot's potential energy for the books of the next sample (0 where not finite: a bad sample
        restarts the books anyway)."""
        U = self.model.U
        return ca.if_else(all_finite(U), U, 0.0) if self.spec.has_gravity else ca.SX(0.0)

    def extra_step_values(self, law, books, values: dict[str, ca.SX]) -> dict[str, ca.SX]:
        """Values of step output ports beyond the built-in ones (none): a subclass that adds a port to the
        interface table gives its expression here. For the law kernel `values` lacks T, tau and status, which
        a bad sample's safe kernel replaces afterwards (using them is refused there)."""
        return {}

    @cached_property
    def init(self) -> ca.Function:
        return self._init(cached_checks=False)

    @cached_property
    def init_kernel(self) -> ca.Function:
        """The C API's init: init with the parameter checks read from the state's p_ok (check_params has just made
        them) instead of made again; the same values wherever p_ok is the params kernel's for p."""
        return self._init(cached_checks=True)

    def _init(self, cached_checks: bool) -> ca.Function:
        spec, model = self.spec, self.model
        k, n = spec.nf, spec.nt
        sym = self._symbols(itf.INIT_KERNEL_INPUTS if cached_checks else itf.INIT_INPUTS)
        q, dq, p = sym["q"], sym["dq"], sym["p"]
        par = unpack_parameters(spec, p)
        chk = parameter_checks(spec, p)
        ke = model.kinetic_energy()
        slack = par["Ebar"] - ke
        enough = slack > 0
        speed = ca.sqrt(ca.fmax(slack, 0.0) * 2.0 / (par["m_f"] * k))
        # an overflowing speed or energy is an invalid input too, never a non-finite state
        params_ok = sym["p_ok"][0] > 0.5 if cached_checks else chk.ok
        lo, hi = cached_box(spec, sym["p_box"])[:2] if cached_checks else (chk.lo, chk.hi)
        valid = _all([all_finite(ca.vertcat(q, dq)), params_ok, all_finite(ca.vertcat(speed, ke))])
        qf = ca.if_else(ca.logic_and(valid, enough), speed * ca.DM.ones(k), ca.DM.zeros(k))
        E_fly = flywheel_energy(par, qf)
        status = (ca.if_else(valid, 0.0, float(STATUS_INVALID_INPUT))
                  + ca.if_else(ca.logic_and(valid, ca.logic_not(enough)), float(STATUS_EBAR_TOO_SMALL), 0.0))
        values = {
            "qf": qf, "Ef": ca.if_else(valid, E_fly, -1.0),
            "l_prev": ca.if_else(all_finite(model.lengths), model.lengths, ca.DM.zeros(n)),
            "U_prev": self._potential_now(), "h_prev": ca.SX(0.0),
            "T_hold": (lo + hi) / 2.0, "ready": ca.if_else(valid, 1.0, 0.0),
            "status": status, "E_aug": ca.if_else(valid, saturate(ke + E_fly), 0.0),
        }
        inputs = itf.INIT_KERNEL_INPUTS if cached_checks else itf.INIT_INPUTS
        return _port_function(f"{spec.name}_pvfc_init_raw", inputs, itf.INIT_OUTPUTS, sym, values)

    @cached_property
    def field_function(self) -> ca.Function:
        """Joint-space field V(q), task field V_xy(x) and V^T M V / 2, for checks and metrics."""
        spec, model = self.spec, self.model
        p = ca.SX.sym("p", parameter_size(spec))
        par = unpack_parameters(spec, p)
        law = pvfc_terms(model, ca.SX.zeros(spec.nf), par)
        V_xy = field_class(spec.field.kind).velocity(model.x, par) if not spec.parallel else law.V[:spec.space]
        return ca.Function(f"{spec.name}_field", [model.q, p], [law.V, V_xy, law.E_field],
                           ["q", "p"], ["V", "V_xy", "E_field"])

    @cached_property
    def distribution_function(self) -> ca.Function:
        """(q, c, p) -> the tension a good fixed-mode sample delivers for the line's tension c: c itself with the
        paper's distribution, or where c leaves the box c moved in null(A) into it (the distribute kernel's). For
        the design check's "law's own tension"."""
        spec, model = self.spec, self.model
        p = ca.SX.sym("p", parameter_size(spec))
        c = ca.SX.sym("c", spec.nt)
        par = unpack_parameters(spec, p)
        A = model.A
        T_min, T_max = par["T_min"], par["T_max"]
        plan = self.distribution_plan
        d = _distribute(A, distribution_basis(A, tn.structure_terms(A), plan), c, T_min, T_max, ca.SX(0.0),
                        ca.SX(itf.DIST_TOL.default), plan)
        null_mode = null_space_mode(par)
        T = c if null_mode is None else ca.if_else(ca.logic_and(null_mode, _leaves_box(c, T_min, T_max)), d.T, c)
        return ca.Function(f"{spec.name}_tension_distribution", [model.q, c, p], [T], ["q", "c", "p"], ["T"])

    @cached_property
    def load_function(self) -> ca.Function:
        """(q, p) -> the generalised force the cables must deliver to follow the field exactly (q' = V,
        q_f' = rho_f (1, ..., 1)): the law's G term plus gravity (R vanishes there). For the design check."""
        spec, model = self.spec, self.model
        m, k = spec.nq, spec.nf
        p = ca.SX.sym("p", parameter_size(spec))
        par = unpack_parameters(spec, p)
        qf = ca.SX.sym("qf", k)
        law = pvfc_terms(model, qf, par)
        load = law.tau_G[:m] + model.g
        on_field = ca.substitute([load], [model.dq, qf], [law.V, law.rho_f * ca.DM.ones(k)])[0]
        return ca.Function(f"{spec.name}_field_load", [model.q, p], [on_field], ["q", "p"], ["tau"])


__all__ = ["Controller", "ControllerOptions", "BAD_SAMPLE_MASK", "STEP_INPUTS", "STEP_OUTPUTS"]
