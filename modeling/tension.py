"""Tension distribution and the gamma intervals (docs/method.md; paper eqs. 22-34).

T(gamma) = a + gamma b with a = T0 + A^+ (tau_Gm - A T0), b = A^+ tau_Rm: the K-free closed form of
(28)-(31), so A T = tau_m exactly and no division by entries of tau_nm that pass through zero.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .variables import GAMMA_UNBOUNDED

BIG = GAMMA_UNBOUNDED
_TINY = 1e-30  # also representable in float


def _clamp_big(x: ca.SX) -> ca.SX:
    return ca.fmin(ca.fmax(x, -BIG), BIG)


@dataclass(frozen=True)
class Interval:
    lo: ca.SX
    hi: ca.SX  # lo > hi means empty

    @staticmethod
    def everything() -> "Interval":
        return Interval(ca.SX(-BIG), ca.SX(BIG))

    @staticmethod
    def empty() -> "Interval":
        return Interval(ca.SX(BIG), ca.SX(-BIG))

    def select(self, cond: ca.SX, other: "Interval") -> "Interval":
        return Interval(ca.if_else(cond, self.lo, other.lo), ca.if_else(cond, self.hi, other.hi))


@dataclass(frozen=True)
class TensionTerms:
    a: ca.SX
    b: ca.SX
    A_pinv: ca.SX
    rank_measure: ca.SX  # det(A A^T) / (tr(A A^T)/m)^m in [0, 1]; 0 when A loses rank


def pseudo_inverse(A: ca.SX) -> tuple[ca.SX, ca.SX]:
    """A^+ = A^T (A A^T)^-1 for a full-row-rank m x n A, and a scale-free rank measure."""
    m = A.shape[0]
    S = A @ A.T
    tr = ca.trace(S) / m
    measure = ca.det(S) / ca.fmax(tr ** m, _TINY)
    return ca.solve(S, A).T, measure


def tension_terms(A: ca.SX, tau_Gm: ca.SX, tau_Rm: ca.SX, T0: ca.SX) -> TensionTerms:
    A_pinv, measure = pseudo_inverse(A)
    a = T0 + A_pinv @ (tau_Gm - A @ T0)
    b = A_pinv @ tau_Rm
    return TensionTerms(a=a, b=b, A_pinv=A_pinv, rank_measure=measure)


def inscribed_radius(T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """Radius of the largest ball centred at T0 inside the box (the paper's max/min is not)."""
    return ca.mmin(T_max - T_min) / 2.0


def paper_interval(a: ca.SX, b: ca.SX, T0: ca.SX, r: ca.SX) -> Interval:
    """Eq. (34): (|v| - r)/|w| <= gamma <= (|v| + r)/|w|, v = T0 - a, w = b.

    Only necessary (reverse triangle inequality), and only for gamma >= 0: it contains
    ball_interval intersected with [0, inf)."""
    nv = ca.norm_2(a - T0)
    nw = ca.norm_2(b)
    ok = nw > _TINY
    nws = ca.if_else(ok, nw, 1.0)
    bounded = Interval(_clamp_big((nv - r) / nws), _clamp_big((nv + r) / nws))
    degenerate = Interval.everything().select(nv <= r, Interval.empty())
    return bounded.select(ok, degenerate)


def ball_interval(a: ca.SX, b: ca.SX, T0: ca.SX, r: ca.SX) -> Interval:
    """Exact solution of the quadratic (27): |gamma b + (a - T0)|^2 <= r^2."""
    d = a - T0
    bb = ca.dot(b, b)
    bd = ca.dot(b, d)
    dd = ca.dot(d, d)
    disc = bd * bd - bb * (dd - r * r)
    ok = bb > _TINY
    bbs = ca.if_else(ok, bb, 1.0)
    root = ca.sqrt(ca.fmax(disc, 0.0))
    roots = Interval(_clamp_big((-bd - root) / bbs), _clamp_big((-bd + root) / bbs))
    quadratic = roots.select(disc >= 0, Interval.empty())
    degenerate = Interval.everything().select(dd <= r * r, Interval.empty())
    return quadratic.select(ok, degenerate)


def box_interval(a: ca.SX, b: ca.SX, T_min: ca.SX, T_max: ca.SX) -> Interval:
    """Intersection of the per-cable intervals of T_min,i <= a_i + gamma b_i <= T_max,i."""
    lo, hi = ca.SX(-BIG), ca.SX(BIG)
    for i in range(a.shape[0]):
        bi = b[i]
        nz = ca.fabs(bi) > _TINY
        bs = ca.if_else(nz, bi, 1.0)
        u, v = (T_min[i] - a[i]) / bs, (T_max[i] - a[i]) / bs
        inside = ca.logic_and(a[i] >= T_min[i], a[i] <= T_max[i])
        lo_i = ca.if_else(nz, ca.fmin(u, v), ca.if_else(inside, -BIG, BIG))
        hi_i = ca.if_else(nz, ca.fmax(u, v), ca.if_else(inside, BIG, -BIG))
        lo, hi = ca.fmax(lo, lo_i), ca.fmin(hi, hi_i)
    return Interval(_clamp_big(lo), _clamp_big(hi))


def minimax_gamma(a: ca.SX, b: ca.SX, T0: ca.SX, half: ca.SX, fallback: ca.SX) -> ca.SX:
    """The gamma >= 0 minimising the largest limit violation f(gamma) = max_i |a_i - T0_i + gamma b_i| - half_i.

    Cable i contributes one rising line u_i + |b_i| gamma and one falling line v_i - |b_i| gamma
    (u_i, v_i = +-sign(b_i) d_i - half_i). f is the upper envelope of the rising maximum U and the
    falling maximum D, so its minimiser is where U meets D: U >= D exactly from
    gamma_x = min_i max_j (v_j - u_i) / (|b_i| + |b_j|) on. Clamped at 0; cables with b_i = 0 only
    lift the floor and do not move the minimiser. O(n^2) and exact, no search."""
    n = a.shape[0]
    active = [ca.fabs(b[i]) > _TINY for i in range(n)]
    u, v, s = [], [], []
    for i in range(n):
        d = a[i] - T0[i]
        sgn = ca.if_else(b[i] >= 0, 1.0, -1.0)
        u.append(ca.if_else(active[i], sgn * d - half[i], -BIG))
        v.append(ca.if_else(active[i], -sgn * d - half[i], -BIG))
        s.append(ca.fabs(b[i]))
    # Inactive lines sit at -BIG: as j they give hugely negative crossings (never the max), as i
    # hugely positive ones (never the min), so no per-pair branch is needed.
    gamma_x = ca.SX(BIG)
    for i in range(n):
        worst_j = ca.SX(-BIG)
        for j in range(n):
            worst_j = ca.fmax(worst_j, (v[j] - u[i]) / ca.fmax(s[i] + s[j], _TINY))
        gamma_x = ca.fmin(gamma_x, ca.if_else(active[i], worst_j, BIG))
    any_active = active[0]
    for c in active[1:]:
        any_active = ca.logic_or(any_active, c)
    return ca.if_else(any_active, ca.fmin(ca.fmax(gamma_x, 0.0), BIG), ca.fmax(fallback, 0.0))
