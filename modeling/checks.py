"""Design-time checks of a spec.

- Ebar: on the task path and at every start point, Ebar must exceed V^T M V / 2, else the flywheel
  field rho_f is imaginary there. Reports the margin and the band around the path in which it holds.
- Rank: along the task path, A(q) must have full row rank (every direction of generalised force).
- Wrench closure: a strictly positive null-space vector of A (the cables can hold any wrench with enough
  pretension). Required only where nothing but the cables holds the robot: where gravity does no work on any
  motion (g(q) = 0 all along the path; a zero `gravity`). Under gravity a suspended (crane-type) robot never
  has closure and needs none, gravity being the force its cables pull against: closure is then reported as
  information. Reports where it is lost, the smallest singular value of A, and the zero-wrench margin.
- Wrench feasibility: along the path, some tension inside [T_min, T_max] must deliver gravity plus the
  field's dynamic load (the generalised force that follows the field exactly, Controller.load_function).
  Reports the margin (how far inside the box the best such tension stays) and where it is smallest. Under
  gravity this is what decides whether the cables hold the robot.
- Cable interference (a warning): the straight cable segments, anchor to attachment, must stay apart
  along the path (planar robots: not cross).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import lp
from .controller import Controller
from .fields import field_class, path_size
from .spec import RobotSpec, SpecError
from .start import orientation_target, start_configuration
from .variables import parameter_index, parameter_vector_default


class DesignError(SpecError):
    """The spec is well-formed but the design does not work (Ebar too small, no wrench closure)."""


# Cable segments closer than this along the path are reported as interfering [m] (a warning: a physical
# clearance of the order of a cable's diameter, which does not grow with the path).
CABLE_CLEARANCE = 0.005

# Lengths that decide pass or fail scale with the path: LENGTH_TOL x path_size(field) (1e-6 m for the seed's
# 0.5 m circle, as before the rule). A point the IK reaches is met to 1e-12 m (ik_track's stopping test), one out
# of reach is missed by its distance to the workspace's edge; a cable is of zero length (its direction, hence A,
# undefined) below the same bound. 2e-6 of the path is a millionth-scale length that no design sits at.
LENGTH_TOL = 2e-6


def length_tolerance(spec: RobotSpec) -> float:
    """LENGTH_TOL x the path's size [m]: how far the IK may miss a path point, and the shortest cable."""
    return LENGTH_TOL * path_size(dict(spec.field.params))


def _fmt(point) -> str:
    return "(" + ", ".join(f"{float(v):.3f}" for v in point) + ")"


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Shortest distance between the segments p0-p1 and q0-q1 (2-D or 3-D)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    c, b = float(d1 @ r), float(d1 @ d2)
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-18 * a * e and a > 0 else 0.0
    t = (b * s + f) / e if e > 0 else 0.0
    if t < 0.0 or t > 1.0:
        t = float(np.clip(t, 0.0, 1.0))
        s = float(np.clip((b * t - c) / a, 0.0, 1.0)) if a > 0 else 0.0
    return float(np.linalg.norm(p0 + s * d1 - (q0 + t * d2)))


def wrench_lp(A: np.ndarray, tau: np.ndarray, T_min: np.ndarray, T_max: np.ndarray) -> float:
    """max s with A T = tau, T_min + s <= T <= T_max - s [N]; negative: the load is outside the box's image
    (then -s is how far the best tension must leave the box); -inf if A T = tau has no solution at all."""
    m, n = A.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_ub = np.vstack([np.hstack([-np.eye(n), np.ones((n, 1))]), np.hstack([np.eye(n), np.ones((n, 1))])])
    b_ub = np.concatenate([-T_min, T_max])
    free = np.full(n + 1, math.inf)
    return -lp.minimize(c, A_ub, b_ub, np.hstack([A, np.zeros((m, 1))]), tau, -free, free)


# Damped least squares of ik_track and of the band scan's lockstep rows (_serial_scans): the damping added to
# J J^T and the task error [m] at which a target counts as reached.
_IK_DAMPING = 1e-12
_IK_REACHED = 1e-12


def ik_track(fk, jac, q0: np.ndarray, targets: np.ndarray, iters: int = 30) -> np.ndarray:
    """Follow `targets` by damped least-squares continuation from q0 (keeps the start's IK branch)."""
    qs, q = [], np.array(q0, dtype=float)
    for target in targets:
        for _ in range(iters):
            err = target - np.array(fk(q)).ravel()
            if np.linalg.norm(err) < _IK_REACHED:
                break
            J = np.array(jac(q))
            q = q + J.T @ np.linalg.solve(J @ J.T + _IK_DAMPING * np.eye(len(err)), err)
        qs.append(q.copy())
    return np.array(qs)


def closure_lp(A: np.ndarray, T_min: np.ndarray, T_max: np.ndarray) -> tuple[float, float]:
    """(closure, margin): closure = max t with A T = 0, T >= t, sum T = n (> 0 iff a positive null
    vector exists); margin = max s with A T = 0, T_min + s <= T <= T_max - s (N)."""
    m, n = A.shape
    # variables [T (n), t]; minimise -t
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_eq = np.block([[A, np.zeros((m, 1))], [np.ones((1, n)), np.zeros((1, 1))]])
    b_eq = np.concatenate([np.zeros(m), [float(n)]])
    A_ub = np.hstack([-np.eye(n), np.ones((n, 1))])
    upper = np.concatenate([np.full(n, math.inf), [1.0]])
    closure = -lp.minimize(c, A_ub, np.zeros(n), A_eq, b_eq, np.full(n + 1, -math.inf), upper)
    margin = wrench_lp(A, np.zeros(m), T_min, T_max)
    return float(closure), float(margin)


@dataclass
class DesignReport:
    spec: RobotSpec
    Ebar: float
    path_energy_max: float
    path_energy_argmax: tuple[float, ...]
    band_inner: float   # Ebar holds from this far inside the path...
    band_outer: float   # ...to this far outside it, all around
    start_energies: list[tuple[str, tuple[float, ...], float, float]]  # label, position, field energy, Ebar
    sigma_min: float
    closure_min: float
    margin_min: float
    closure_fail: list[tuple[float, ...]] = field(default_factory=list)
    closure_required: bool = True          # False under gravity: closure is information, feasibility decides
    closure_samples: int = 90              # the points the closure and feasibility checks sample
    wrench_margin_min: float = math.nan    # gravity plus the field's load: smallest margin along the path [N]
    wrench_margin_at: tuple[float, ...] = ()
    law_margin_min: float = math.nan       # the law's own tension (T0 + A^+ (tau - A T0)) on the path [N]
    law_margin_at: tuple[float, ...] = ()
    sampling: float = 0.0                  # h x the fastest rate of the held-tension dynamics on the path
    interference: list[tuple[int, int, float, tuple[float, ...]]] = field(default_factory=list)  # i, j, distance, where
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def text(self) -> str:
        lines = [
            f"design check of {self.spec.name} ({self.spec.source}):",
            f"  Ebar = {self.Ebar:g} J; field energy V^T M V/2 on the path: max {self.path_energy_max:.4f} J "
            f"at {_fmt(self.path_energy_argmax)} m, "
            f"margin {self.Ebar - self.path_energy_max:.4f} J",
            f"  Ebar holds in the band from {self.band_inner:.3f} m inside to {self.band_outer:.3f} m "
            f"outside the path",
        ]
        for label, pos, e, ebar in self.start_energies:
            lines.append(f"  start {label} at {_fmt(pos)} m: field energy {e:.4f} J, "
                         f"margin {ebar - e:.4f} J" + (f" (Ebar {ebar:g} J)" if ebar != self.Ebar else ""))
        lines.append(f"  along the path: smallest singular value of A {self.sigma_min:.3f}, "
                     f"wrench-closure measure {self.closure_min + 0.0:.3f} N, "  # + 0.0: no '-0.000'
                     f"zero-wrench tension margin {self.margin_min + 0.0:.3f} N")
        if not self.closure_required:
            lost = (f"lost at {len(self.closure_fail)} of {self.closure_samples} sampled points" if self.closure_fail
                    else "holds at every sampled point")
            lines.append(f"  wrench closure {lost}: information only, not required under gravity (gravity is the "
                         f"force the cables pull against); wrench feasibility below decides")
        if self.wrench_margin_at:
            lines.append(f"  wrench feasibility (gravity + the field's load) along the path: tension margin "
                         f"{self.wrench_margin_min + 0.0:.3f} N, smallest at {_fmt(self.wrench_margin_at)} m; "
                         f"the law's own tension {self.law_margin_min + 0.0:.3f} N, smallest at "
                         f"{_fmt(self.law_margin_at)} m")
            lines.append(f"  sampling: h x the fastest rate of the held-tension dynamics on the path "
                         f"{self.sampling:.3g} (warning above {SAMPLING_WARN:g}, error above {SAMPLING_MAX:g})")
        lines += [f"  WARNING: {w}" for w in self.warnings]
        lines += [f"  ERROR: {e}" for e in self.errors]
        return "\n".join(lines)

    def raise_if_failed(self) -> None:
        if self.errors:
            raise DesignError(f"{self.spec.source}: design check failed:\n  " + "\n  ".join(self.errors))


@dataclass
class _Context:
    """What every step of the design check shares: the model's functions and the path it walks."""
    spec: RobotSpec
    fns: dict
    field: ca.Function     # Controller.field_function
    p: np.ndarray          # the spec's parameter vector
    path: np.ndarray       # (k, 2) path points, starting nearest the start
    qs: np.ndarray         # (k, nq) configurations on the path, on the start's IK branch


def _walk_path(spec: RobotSpec, controller: Controller, path_samples: int) -> _Context:
    fns = controller.model.functions()
    fk, jac = fns["fk"], fns["jacobian"]
    q_start = start_configuration(spec)
    path = field_class(spec.field.kind).path_points(dict(spec.field.params), path_samples)
    x0 = np.array(fk(q_start)).ravel()
    path = np.roll(path, -int(np.argmin(np.linalg.norm(path - x0, axis=1))), axis=0)
    if spec.parallel:  # the path is in the coordinates themselves, at the orientation target
        rest = orientation_target(spec)
        qs = np.array([np.concatenate([x, rest]) for x in path])
    else:
        # walk from the start to the nearest path point, then along the path, so the IK stays on its branch
        approach = x0 + np.linspace(0, 1, 20)[:, None] * (path[0] - x0)
        qs = ik_track(fk, jac, q_start, np.vstack([approach, path]))[len(approach):]
    return _Context(spec, fns, controller.field_function, np.array(parameter_vector_default(spec)), path, qs)


def _path_energy(ctx: _Context, errors: list[str]) -> tuple[np.ndarray, int]:
    """The path must stay in reach, and Ebar above V^T M V / 2 all along it."""
    fk, path, Ebar = ctx.fns["fk"], ctx.path, ctx.spec.controller.Ebar
    reached = np.array([np.linalg.norm(np.array(fk(q)).ravel() - x) for q, x in zip(ctx.qs, path)])
    if reached.max() > length_tolerance(ctx.spec):
        bad = path[int(np.argmax(reached))]
        errors.append(f"the task path leaves the workspace near {_fmt(bad)} m")
    energies = np.array([float(ctx.field(q, ctx.p)[2]) for q in ctx.qs])
    if not np.all(np.isfinite(energies)):
        bad = path[int(np.argmax(~np.isfinite(energies)))]
        errors.append(f"the field energy V^T M V/2 is not finite on the path near {_fmt(bad)} m "
                      f"(singular J or M there)")
        energies = np.where(np.isfinite(energies), energies, np.inf)
    imax = int(np.argmax(energies))
    if np.isfinite(energies[imax]) and energies[imax] >= Ebar:
        errors.append(f"controller.Ebar = {Ebar:g} J is not above the field energy V^T M V/2 = "
                      f"{energies[imax]:.4f} J on the path at {_fmt(path[imax])} m; "
                      f"raise Ebar or lower field.speed")
    return energies, imax


def _ebar_band(ctx: _Context, path_samples: int) -> tuple[float, float]:
    """Along the normal from each path point, how far inside and outside Ebar > V^T M V / 2 extends."""
    fk = ctx.fns["fk"]
    fcls, values, Ebar = field_class(ctx.spec.field.kind), dict(ctx.spec.field.params), ctx.spec.controller.Ebar
    step, reach = 0.005, 0.5
    offsets = np.arange(step, reach + step / 2, step)
    tol = length_tolerance(ctx.spec)
    inner, outer = reach, reach
    starts = [(idx, sign) for idx in range(0, path_samples, max(1, path_samples // 72)) for sign in (-1.0, 1.0)]
    if ctx.spec.parallel:
        # no IK: every configuration is known up front, so all of them go through one mapped call (the same
        # numbers as one call each, and the scan's first failure is found afterwards)
        targets = np.concatenate([fcls.path_offset(values, ctx.path[idx], sign * offsets) for idx, sign in starts])
        qs = np.hstack([targets, np.tile(orientation_target(ctx.spec), (len(targets), 1))])
        ok = _reached_below_ebar(fk.map(len(qs)), ctx.field.map(len(qs)), ctx.p, qs, targets, tol, Ebar)
        scans = ok.reshape(len(starts), len(offsets))
    else:
        scans = _serial_scans(ctx, [fcls.path_offset(values, ctx.path[idx], sign * offsets) for idx, sign in starts],
                              np.array([ctx.qs[idx] for idx, _ in starts]), tol, Ebar)
    for (_, sign), scan in zip(starts, scans):
        # the extent is the last offset before the first that fails
        first_fail = len(offsets) if scan.all() else int(np.argmin(scan))
        extent = float(offsets[first_fail - 1]) if first_fail > 0 else 0.0
        if sign < 0:
            inner = min(inner, extent)
        else:
            outer = min(outer, extent)
    return inner, outer


def _norms(rows: np.ndarray) -> np.ndarray:
    """The 2-norm of each row, bit for bit np.linalg.norm of that row alone (sqrt of its dot product; the axis
    form of np.linalg.norm sums the squares without fused multiply-adds and can differ in the last bit)."""
    return np.sqrt(np.vecdot(rows, rows))


def _reached_below_ebar(fk: ca.Function, field: ca.Function, p: np.ndarray, qs: np.ndarray, targets: np.ndarray,
                        tol: float, Ebar: float) -> np.ndarray:
    """Per row of qs (fk and field mapped over as many): its task point within tol of the target's, and the
    field energy there below Ebar (NaN: False)."""
    reached = _norms(np.array(fk(qs.T)).T - targets) < tol
    return reached & (np.array(field(qs.T, p)[2]).ravel() < Ebar)


def _serial_scans(ctx: _Context, targets: list[np.ndarray], q0: np.ndarray, tol: float, Ebar: float,
                  iters: int = 20) -> np.ndarray:
    """(rows, offsets) booleans: along row r, offset k reached by IK continued from offset k - 1 (ik_track's
    damped least squares, `iters` at most per offset) with Ebar above the field energy there; False from a
    row's first failure on. All rows advance in lockstep, so each CasADi function is called once per
    iteration for all of them (mapped: the same numbers as row by row)."""
    rows, cols = len(targets), len(targets[0])
    fk, jac = ctx.fns["fk"].map(rows), ctx.fns["jacobian"].map(rows)
    field = ctx.field.map(rows)
    q = np.array(q0, dtype=float)
    dim = targets[0].shape[1]
    scans = np.zeros((rows, cols), dtype=bool)
    alive = np.ones(rows, dtype=bool)
    for k in range(cols):
        target = np.array([t[k] for t in targets])
        active = alive.copy()
        for _ in range(iters):
            err = target - np.array(fk(q.T)).T
            active &= ~(_norms(err) < _IK_REACHED)
            if not active.any():
                break
            # only the rows still iterating: a finished or failed row's configuration is never solved for
            J = np.array(jac(q.T)).reshape(dim, rows, -1).transpose(1, 0, 2)[active]
            JJt = J @ J.transpose(0, 2, 1) + _IK_DAMPING * np.eye(dim)
            q[active] = q[active] + (J.transpose(0, 2, 1) @ np.linalg.solve(JJt, err[active][:, :, None]))[:, :, 0]
        alive &= _reached_below_ebar(fk, field, ctx.p, q, target, tol, Ebar)
        scans[:, k] = alive
        if not alive.any():
            break
    return scans


StartEnergy = tuple[str, tuple[float, ...], float, float]  # label, position, field energy, Ebar


def _starts(ctx: _Context, starts: list[tuple], errors: list[str], warnings: list[str]) -> list[StartEnergy]:
    """Each start: every cable of positive length, its own Ebar above the field energy there, and (a warning)
    a field that is not practically zero there."""
    i_speed = parameter_index(ctx.spec, "speed")
    spec, fk, lengths = ctx.spec, ctx.fns["fk"], ctx.fns["lengths"]
    i_ebar = parameter_index(spec, "Ebar")
    out = []
    for label, q, *rest in starts:
        l_start = np.array(lengths(q)).ravel()
        for i in np.nonzero(~(l_start > length_tolerance(spec)))[0]:  # also NaN
            errors.append(f"start {label}: cable {i + 1} ([[cable]] {i + 1}, anchor {list(spec.cables[i].anchor)}) "
                          f"has length {l_start[i]:.3g} m there: its direction, hence the structure matrix, is "
                          f"undefined; move the anchor or the start")
        p_start = np.asarray(rest[0], dtype=float) if rest else ctx.p
        ebar_start = float(p_start[i_ebar])
        e = float(ctx.field(q, p_start)[2])
        pos = tuple(float(v) for v in np.array(fk(q)).ravel())
        out.append((str(label), pos, e, ebar_start))
        if not np.isfinite(e):
            errors.append(f"start {label} at {_fmt(pos)} m: the field energy V^T M V/2 is not "
                          f"defined there (a singular task Jacobian, or the field's centre out of range)")
        elif not e < ebar_start:
            errors.append(f"start {label} at {_fmt(pos)} m: Ebar = {ebar_start:g} J is not "
                          f"above the field energy {e:.4g} J there")
        V = np.array(ctx.field(q, p_start)[0]).ravel()
        if np.all(np.isfinite(V)) and np.linalg.norm(V) < 1e-3 * float(p_start[i_speed]):
            # the field fades with the distance to the path: far out of its reach the robot never moves
            warnings.append(f"start {label} at {_fmt(pos)} m: the field is practically zero there (|V| = "
                            f"{np.linalg.norm(V):.2g}, speed {float(p_start[i_speed]):g}): the start is out of "
                            f"the field's reach (field.sigma, field.orientation_sigma), the robot will not move")
    return out


@dataclass
class _Closure:
    sigma_min: float
    closure_min: float
    margin_min: float
    margin_at: tuple[float, ...]
    fails: list[tuple[float, ...]]        # closure lost: rank lost, a non-finite A, or no positive null vector
    rank_fails: list[tuple[float, ...]] = field(default_factory=list)  # rank lost or a non-finite A only


# A has lost a direction of generalised force where sigma_min(A) <= RANK_TOL x sigma_max(A), i.e. where its
# condition number reaches 1e6. Relative, because A's entries have no common unit (direction cosines in
# force rows, lever arms in m in moment rows and in a serial arm's): an absolute bound would depend on the
# robot's size. At cond(A) = 1e6 the law's A^+ already turns double round-off (1e-16) into 1e-10 of the
# tension, and float round-off (6e-8) into 6e-2: no design should sit there. (The seed: cond(A) <= 3.)
RANK_TOL = 1e-6
# The measure of wrench closure is normalised (mean tension 1, see closure_lp): dimensionless; 1e-9 is the
# LP's round-off, not a unit.
CLOSURE_TOL = 1e-9


def _closure(ctx: _Context, path_samples: int, closure_samples: int) -> _Closure:
    """Along the path: A of full rank with a strictly positive null-space vector, and the zero-wrench margin."""
    structure = ctx.fns["structure"]
    T_min, T_max = np.array(ctx.spec.T_min), np.array(ctx.spec.T_max)
    sig, clo, mar = np.inf, np.inf, np.inf
    fails: list[tuple[float, ...]] = []
    rank_fails: list[tuple[float, ...]] = []
    mar_at: tuple[float, ...] = (math.nan, math.nan)
    for idx in np.linspace(0, path_samples - 1, closure_samples).astype(int):
        A = np.array(structure(ctx.qs[idx]))
        where = tuple(float(v) for v in ctx.path[idx])
        if not np.all(np.isfinite(A)):  # a cable of zero length: its direction is undefined
            fails.append(where)
            rank_fails.append(where)
            continue
        sv = np.linalg.svd(A, compute_uv=False)
        s_min = float(sv[-1])
        closure, margin = closure_lp(A, T_min, T_max)
        if margin < mar:
            mar_at = where
        sig, clo, mar = min(sig, s_min), min(clo, closure), min(mar, margin)
        rank_lost = not s_min > RANK_TOL * float(sv[0])
        if rank_lost:
            rank_fails.append(where)
        if rank_lost or closure <= CLOSURE_TOL:
            fails.append(where)
    return _Closure(sig, clo, mar, mar_at, fails, rank_fails)


# Gravity does no work on any motion of the robot when its generalised force g(q) vanishes on the whole path
# (exactly so for a zero `gravity`, whose g is the constant 0): then nothing but the cables holds the robot
# and wrench closure is required. Otherwise g(q) is of the order of the weight times a lever arm; what is
# left of it below GRAVITY_ROUNDOFF x weight x max(1 m, the path's distance from the origin) is round-off.
GRAVITY_ROUNDOFF = 1e-12


def robot_weight(spec: RobotSpec) -> float:
    """|gravity| times the robot's mass [N] (the body's, or the links' sum)."""
    mass = spec.body.mass if spec.body is not None else sum(link.mass for link in spec.links)
    return float(mass * np.linalg.norm(spec.gravity))


def _gravity_acts(ctx: _Context) -> bool:
    """Whether gravity's generalised force g(q) is nonzero somewhere on the path (beyond round-off)."""
    if not ctx.spec.has_gravity:
        return False
    g = ctx.fns["gravity"]
    largest = max(float(np.linalg.norm(np.array(g(q)).ravel())) for q in ctx.qs)
    reach = max(1.0, float(np.max(np.linalg.norm(ctx.path, axis=1))))
    return largest > GRAVITY_ROUNDOFF * robot_weight(ctx.spec) * reach


# h times the fastest rate of the held-tension dynamics (sqrt of the largest |eigenvalue| of
# M^-1 d(A T - g)/dq): above SAMPLING_WARN the robot moves noticeably within a period (a planar platform of
# 1e-4 kg m^2 on crossed cables diverged at 0.19, a spatial one of 1e-2 per axis still ran at 0.22); above
# SAMPLING_MAX no spec tried ran (a spatial platform of 1e-3 per axis: 0.69). The shipped robots: <= 0.022.
SAMPLING_WARN = 0.05
SAMPLING_MAX = 0.5


@dataclass
class _Wrench:
    margin: float               # best tension in the box that delivers the load: its smallest distance to a limit
    at: tuple[float, ...]
    law_margin: float           # the law's own tension there (its distribution of T0 + A^+ (tau - A T0)): the same
    law_at: tuple[float, ...]
    sampling: float = 0.0       # the largest h x rate of the held-tension dynamics on the path
    sampling_at: tuple[float, ...] = ()


def _wrench(ctx: _Context, controller: Controller, samples: int) -> _Wrench:
    """Along the path: is there a tension in the box that delivers gravity plus the field's load, and does the
    law's closed-form distribution find one? (On the path the law's R term vanishes, so gamma cannot move it.)"""
    structure, load, distribution = ctx.fns["structure"], controller.load_function, controller.distribution_function
    T_min, T_max = np.array(ctx.spec.T_min), np.array(ctx.spec.T_max)
    T0 = (T_min + T_max) / 2.0
    out = _Wrench(math.inf, (), math.inf, ())
    for idx in np.linspace(0, len(ctx.qs) - 1, samples).astype(int):
        A = np.array(structure(ctx.qs[idx]))
        tau = np.array(load(ctx.qs[idx], ctx.p)).ravel()
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(tau))):
            continue  # reported by the closure and energy checks
        where = tuple(float(v) for v in ctx.path[idx])
        margin = wrench_lp(A, tau, T_min, T_max)
        if margin < out.margin:
            out.margin, out.at = margin, where
        # the line's tension, then the law's distribution of it (the whole null space, or the paper's line)
        T_law = np.array(distribution(ctx.qs[idx], T0 + np.linalg.pinv(A) @ (tau - A @ T0), ctx.p)).ravel()
        law_margin = float(min(np.min(T_law - T_min), np.min(T_max - T_law)))
        if law_margin < out.law_margin:
            out.law_margin, out.law_at = law_margin, where
        K = np.array(ctx.fns["held_stiffness"](ctx.qs[idx], T_law))
        M = np.array(ctx.fns["mass"](ctx.qs[idx]))
        with np.errstate(all="ignore"):
            rate = float(np.sqrt(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(M, K))))))
        sampling = ctx.spec.controller.period * rate
        if np.isfinite(sampling) and sampling > out.sampling:
            out.sampling, out.sampling_at = sampling, where
    return out


def _interference(ctx: _Context, samples: int) -> list[tuple[int, int, float, tuple[float, ...]]]:
    """Pairs of cables whose segments come closer than CABLE_CLEARANCE on the path (shared end points,
    where cables meet by design, do not count)."""
    points, spec = ctx.fns["attachments"], ctx.spec
    anchors = [np.array(c.anchor, dtype=float) for c in spec.cables]
    n = spec.nt
    closest: dict[tuple[int, int], tuple[float, tuple[float, ...]]] = {}
    for idx in np.linspace(0, len(ctx.qs) - 1, samples).astype(int):
        P = np.array(points(ctx.qs[idx]))
        for i in range(n):
            for j in range(i + 1, n):
                ends = (anchors[i], P[:, i], anchors[j], P[:, j])
                if any(np.linalg.norm(a - b) < 1e-9 for a in ends[:2] for b in ends[2:]):
                    continue
                d = segment_distance(*ends)
                if d < closest.get((i, j), (math.inf,))[0]:
                    closest[(i, j)] = (d, tuple(float(v) for v in ctx.path[idx]))
    return [(i, j, d, at) for (i, j), (d, at) in sorted(closest.items()) if d < CABLE_CLEARANCE]


def design_report(spec: RobotSpec, controller: Controller | None = None, *,
                  starts: list[tuple] | None = None,
                  path_samples: int = 360, closure_samples: int = 90) -> DesignReport:
    """Check the spec's Ebar, wrench closure, wrench feasibility and cable interference. `starts` are
    (label, q) or (label, q, p) with p a parameter vector whose Ebar and field apply at that start (a
    scenario's); default: the spec's start."""
    controller = controller or Controller(spec)
    ctx = _walk_path(spec, controller, path_samples)
    errors: list[str] = []
    energies, imax = _path_energy(ctx, errors)
    inner, outer = _ebar_band(ctx, path_samples)
    warnings: list[str] = []
    start_energies = _starts(ctx, starts if starts is not None else [("spec", start_configuration(spec))], errors,
                             warnings)
    cl = _closure(ctx, path_samples, closure_samples)
    closure_required = not _gravity_acts(ctx)
    if closure_required and cl.fails:
        where = ", ".join(_fmt(x) for x in cl.fails[:5])
        errors.append(f"wrench closure is lost on the task path at {len(cl.fails)} of {closure_samples} sampled "
                      f"points, e.g. {where} m: move the cable anchors ([[cable]] anchor) or the path ([field])")
    elif cl.rank_fails:
        where = ", ".join(_fmt(x) for x in cl.rank_fails[:5])
        errors.append(f"the structure matrix A loses full row rank (or a cable has zero length) on the task path at "
                      f"{len(cl.rank_fails)} of {closure_samples} sampled points, e.g. {where} m: the cables cannot "
                      f"produce every direction of generalised force there; move the cable anchors ([[cable]] "
                      f"anchor) or the path ([field])")
    blocked = bool(cl.rank_fails) or (closure_required and bool(cl.fails))
    wr = _wrench(ctx, controller, closure_samples)
    if not blocked and wr.margin < 0.0:
        weight = ("" if closure_required else
                  f"; the cables must hold the robot's weight, {robot_weight(spec):.4g} N, against gravity")
        errors.append(f"no tension inside [T_min, T_max] delivers gravity plus the field's load near "
                      f"{_fmt(wr.at)} m (the best one leaves the box by {-wr.margin:.3g} N{weight}): raise "
                      f"limits.T_max, lower field.speed, or move the path ([field] center) or the anchors")
    elif not blocked and wr.law_margin < 0.0:
        how = (f"T0 + A^+ (tau - A T0) (controller.tension_distribution = \"{spec.controller.tension_distribution}\")"
               if spec.controller.paper_distribution else "over the null space")
        errors.append(f"the law's tension distribution {how} leaves [T_min, T_max] by "
                      f"{-wr.law_margin:.3g} N near {_fmt(wr.law_at)} m although tensions inside exist (margin "
                      f"{wr.margin:.3g} N): on the path gamma cannot move it, so the controller would clip and "
                      f"lose the law's torque; move the path towards the middle of the workspace, lighten the "
                      f"payload, or move the anchors")
    h = spec.controller.period
    if wr.sampling > SAMPLING_MAX:
        errors.append(f"controller.period = {h:g} s is too long for the held-tension dynamics near "
                      f"{_fmt(wr.sampling_at)} m: h x their fastest rate is {wr.sampling:.3g} (at most "
                      f"{SAMPLING_MAX:g}); shorten the period, or check the inertia ([body] inertia) and the "
                      f"cable layout")
    if SAMPLING_WARN < wr.sampling <= SAMPLING_MAX:
        warnings.append(f"h x the fastest rate of the held-tension dynamics is {wr.sampling:.3g} near "
                        f"{_fmt(wr.sampling_at)} m (above {SAMPLING_WARN:g}): the robot moves noticeably within a "
                        f"period, and runs above about 0.15 have diverged; shorten the period or check the "
                        f"inertia ([body] inertia)")
    if closure_required and not cl.fails and cl.margin_min < 0.0:
        warnings.append(f"the zero-wrench tension margin is negative ({cl.margin_min:.3g} N) near "
                        f"{_fmt(cl.margin_at)} m: no tension inside [T_min, T_max] holds "
                        f"the robot at rest there without gravity, so expect tensions outside the limits; "
                        f"`pvfc workspace` maps where the margin is positive")
    interference = _interference(ctx, closure_samples)
    crossing = [f"{i + 1}-{j + 1}" for i, j, d, _ in interference if d < 1e-9]
    if crossing and spec.space == 2:
        # in a plane, crossing cables must run in separate layers: one line, not one per pair
        warnings.append(f"cable pairs {', '.join(crossing)} cross on the path (numbers as in [[cable]]): in a "
                        f"plane they must run in separate layers, or they rub")
    for i, j, d, at in interference:
        if not (d < 1e-9 and spec.space == 2):
            warnings.append(f"cables {i + 1} and {j + 1} ([[cable]] {i + 1} and {j + 1}) come {d:.3g} m close on "
                            f"the path near {_fmt(at)} m: they may rub or wrap; move an anchor or an attachment")
    path = ctx.path
    return DesignReport(spec=spec, Ebar=spec.controller.Ebar, path_energy_max=float(energies[imax]),
                        path_energy_argmax=tuple(float(v) for v in path[imax]),
                        band_inner=inner, band_outer=outer, start_energies=start_energies,
                        sigma_min=cl.sigma_min, closure_min=cl.closure_min, margin_min=cl.margin_min,
                        closure_fail=cl.fails, closure_required=closure_required,
                        closure_samples=closure_samples, errors=errors, warnings=warnings,
                        wrench_margin_min=wr.margin, wrench_margin_at=wr.at, law_margin_min=wr.law_margin,
                        law_margin_at=wr.law_at, interference=interference, sampling=wr.sampling)
