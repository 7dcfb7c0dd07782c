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


def clamp_big(x: ca.SX) -> ca.SX:
    """An interval's end clamped to +-BIG, as every interval of this module and of modeling.distribution ends."""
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
    W: ca.SX | None = None  # D^-1/2 L^-1 A with L D L^T = A A^T: I - W^T W projects onto null(A)
    factor: "SPDFactor | None" = None  # the L D L^T factor of A A^T

    def pinv_times(self, A: ca.SX, x: ca.SX) -> ca.SX:
        """A^+ x: A^T (A A^T)^-1 x by two triangular solves where the factor is known (no A^+ formed)."""
        if self.factor is None:
            return self.A_pinv @ x
        return A.T @ self.factor.solve(x)


class SPDFactor:
    """L D L^T = S (L unit lower triangular, D diagonal) of a symmetric positive definite m x m S, in
    straight-line SX, and solves with it.

    No pivoting and no data-dependent branch (S = A A^T is SPD wherever A has full row rank; a general solve
    pivots symbolically and costs about three times as much), and no square root (Cholesky's m of them cost a
    soft-float target hundreds of instructions each). A pivot is floored at _TINY: where S loses rank the
    solves stay finite garbage (the rank measure, det S = prod D_jj, flags it) instead of NaN."""

    def __init__(self, S: ca.SX) -> None:
        m = S.shape[0]
        self.m = m
        # the unit diagonal held explicitly, so L is the factor as a matrix (the solves skip it)
        L = [[ca.SX(1.0 if i == j else 0.0) for j in range(m)] for i in range(m)]
        LD = [[ca.SX(0.0)] * m for _ in range(m)]  # L[i][j] D[j], formed once and shared
        inv = []
        diag = []
        for j in range(m):
            d = S[j, j]
            for k in range(j):
                d = d - L[j][k] * LD[j][k]
            d = ca.fmax(d, _TINY)
            diag.append(d)
            inv.append(1.0 / d)
            for i in range(j + 1, m):
                acc = S[i, j]
                for k in range(j):
                    acc = acc - L[i][k] * LD[j][k]
                LD[i][j] = acc
                L[i][j] = acc * inv[j]
        self.L, self.inv, self.diag = L, inv, diag

    def det(self) -> ca.SX:
        out = self.diag[0]
        for d in self.diag[1:]:
            out = out * d
        return out

    def forward(self, x: ca.SX) -> ca.SX:
        """L^-1 x."""
        L = self.L
        y: list[ca.SX] = []
        for i in range(self.m):
            acc = x[i]
            for k in range(i):
                acc = acc - L[i][k] * y[k]
            y.append(acc)
        return ca.vertcat(*y)

    def scale(self, y: ca.SX) -> ca.SX:
        """D^-1 y."""
        return ca.vertcat(*[y[i] * self.inv[i] for i in range(self.m)])

    def backward(self, y: ca.SX) -> ca.SX:
        """L^-T y."""
        L, m = self.L, self.m
        z: list[ca.SX] = [ca.SX(0.0)] * m
        for i in reversed(range(m)):
            acc = y[i]
            for k in range(i + 1, m):
                acc = acc - L[k][i] * z[k]
            z[i] = acc
        return ca.vertcat(*z)

    def solve(self, x: ca.SX) -> ca.SX:
        """S^-1 x, column by column."""
        return ca.horzcat(*[self.backward(self.scale(self.forward(x[:, j]))) for j in range(x.shape[1])])


def _gram(A: ca.SX) -> ca.SX:
    """A A^T, one triangle computed (exactly symmetric)."""
    m = A.shape[0]
    S = ca.SX.zeros(m, m)
    for i in range(m):
        for j in range(i, m):
            S[i, j] = ca.dot(A[i, :].T, A[j, :].T)
            S[j, i] = S[i, j]
    return S


def whitening_roots(factor: SPDFactor) -> list[ca.SX]:
    """D^-1/2, W's row scales."""
    return [ca.sqrt(factor.inv[i]) for i in range(factor.m)]


def gram_size(m: int) -> int:
    """Entries of A A^T's packed triangle (gram_pairs), as many as factor_packed's."""
    return m * (m + 1) // 2


def gram_pairs(m: int) -> list[tuple[int, int]]:
    """A A^T's upper triangle, row by row: the entries _gram forms, as gram_step packs them."""
    return [(i, j) for i in range(m) for j in range(i, m)]


def gram_step(m: int, name: str = "gram_step") -> ca.Function:
    """One cable's part of A A^T: (S, a) -> S + a a^T for a column a of A, S packed as gram_pairs. The C API runs it
    over the cables (the flash holds one cable's m (m + 1) / 2 products, not n times as many); gram_by_cables calls it
    the same way, so the graph and the C make the same sums."""
    pairs = gram_pairs(m)
    S, a = ca.SX.sym("S", len(pairs)), ca.SX.sym("a", m)
    return ca.Function(name, [S, a], [ca.vertcat(*[S[k] + a[i] * a[j] for k, (i, j) in enumerate(pairs)])],
                       ["S", "a"], ["S_next"], {"cse": True})


def gram_by_cables(A: ca.SX, step: ca.Function | None = None) -> ca.SX:
    """A A^T (m x m, exactly symmetric) as gram_step sums it, cable after cable from 0."""
    m, n = A.shape
    step = gram_step(m) if step is None else step
    packed = ca.SX.zeros(len(gram_pairs(m)))
    for j in range(n):
        packed = step(packed, A[:, j])
    return gram_unpacked(packed, m)


def gram_unpacked(packed: ca.SX, m: int) -> ca.SX:
    """The m x m symmetric matrix of gram_pairs' packing."""
    S = ca.SX.zeros(m, m)
    for k, (i, j) in enumerate(gram_pairs(m)):
        S[i, j] = packed[k]
        S[j, i] = packed[k]
    return S


def factor_packed(factor: SPDFactor) -> ca.SX:
    """What whiten_step needs of the factor: L's entries below the diagonal row by row, then D^-1/2 (m (m + 1) / 2
    values, as many as gram_step's S)."""
    m = factor.m
    return ca.vertcat(*[factor.L[i][k] for i in range(m) for k in range(i)], *whitening_roots(factor))


def whiten_step(m: int, name: str = "whiten_step") -> ca.Function:
    """One cable's column of W = D^-1/2 L^-1 A and P's diagonal entry 1 - |w|^2 (P = I - W^T W): (factor_packed's
    values, A's column a) -> (w, d). structure_terms' arithmetic (factor.forward, then the row scales) and
    distribution.basis_diagonal's: the C API runs it over the cables, the graph forms the same expressions."""
    F, a = ca.SX.sym("F", gram_size(m)), ca.SX.sym("a", m)
    below = m * (m - 1) // 2
    rows, at = [], 0
    for i in range(m):
        rows.append([F[at + k] for k in range(i)])
        at += i
    y: list[ca.SX] = []
    for i in range(m):
        acc = a[i]
        for k in range(i):
            acc = acc - rows[i][k] * y[k]
        y.append(acc)
    w = ca.vertcat(*[F[below + i] * y[i] for i in range(m)])
    return ca.Function(name, [F, a], [w, 1.0 - ca.dot(w, w)], ["F", "a"], ["w", "d"], {"cse": True})


def _rank_measure(S: ca.SX, factor: SPDFactor) -> ca.SX:
    m = S.shape[0]
    tr = ca.trace(S) / m
    return factor.det() / ca.fmax(tr ** m, _TINY)


def pseudo_inverse(A: ca.SX) -> tuple[ca.SX, ca.SX]:
    """A^+ = A^T (A A^T)^-1 for a full-row-rank m x n A, and a scale-free rank measure
    det(A A^T) / (tr(A A^T)/m)^m (by L D L^T: det = prod D_jj)."""
    tt = structure_terms(A)
    return tt.A_pinv, tt.rank_measure


def structure_terms(A: ca.SX, tau_Gm: ca.SX | None = None, tau_Rm: ca.SX | None = None,
                    T0: ca.SX | None = None, S: ca.SX | None = None) -> TensionTerms:
    """What the tensions need of A: the L D L^T factor of A A^T, the projector's factor W, the rank measure,
    and A^+ as an expression (in a kernel only where an output depends on it); with tau_Gm, tau_Rm, T0 also a
    and b. S: A A^T as the caller made it (gram_by_cables), else _gram's."""
    S = _gram(A) if S is None else S
    factor = SPDFactor(S)
    # W = D^-1/2 L^-1 A: A^+ A = W^T W from one matrix (D^-1 V and V both live in the product cost the x86 step
    # more spills than its m square roots); a kernel without the null basis computes none of it
    root = whitening_roots(factor)
    W = ca.horzcat(*[ca.vertcat(*[root[i] * v[i] for i in range(factor.m)])
                     for v in (factor.forward(A[:, j]) for j in range(A.shape[1]))])
    a: ca.SX = ca.SX(0)
    b: ca.SX = ca.SX(0)
    if tau_Gm is not None and tau_Rm is not None and T0 is not None:
        # a and b by two solves each (A^T (A A^T)^-1 x)
        a = T0 + A.T @ factor.solve(tau_Gm - A @ T0)
        b = A.T @ factor.solve(tau_Rm)
    return TensionTerms(a=a, b=b, A_pinv=factor.solve(A).T, rank_measure=_rank_measure(S, factor), W=W,
                        factor=factor)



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
    bounded = Interval(clamp_big((nv - r) / nws), clamp_big((nv + r) / nws))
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
    roots = Interval(clamp_big((-bd - root) / bbs), clamp_big((-bd + root) / bbs))
    quadratic = roots.select(disc >= 0, Interval.empty())
    degenerate = Interval.everything().select(dd <= r * r, Interval.empty())
    return quadratic.select(ok, degenerate)


def _cable_interval(a_i: ca.SX, b_i: ca.SX, T_min_i: ca.SX, T_max_i: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The gammas with T_min,i <= a_i + gamma b_i <= T_max,i: all or nothing where b_i = 0."""
    nz = ca.fabs(b_i) > _TINY
    bs = ca.if_else(nz, b_i, 1.0)
    u, v = (T_min_i - a_i) / bs, (T_max_i - a_i) / bs
    inside = ca.logic_and(a_i >= T_min_i, a_i <= T_max_i)
    lo_i = ca.if_else(nz, ca.fmin(u, v), ca.if_else(inside, -BIG, BIG))
    hi_i = ca.if_else(nz, ca.fmax(u, v), ca.if_else(inside, BIG, -BIG))
    return lo_i, hi_i


def box_interval(a: ca.SX, b: ca.SX, T_min: ca.SX, T_max: ca.SX) -> Interval:
    """Intersection of the per-cable intervals of T_min,i <= a_i + gamma b_i <= T_max,i."""
    lo, hi = ca.SX(-BIG), ca.SX(BIG)
    for i in range(a.shape[0]):
        lo_i, hi_i = _cable_interval(a[i], b[i], T_min[i], T_max[i])
        lo, hi = ca.fmax(lo, lo_i), ca.fmin(hi, hi_i)
    return Interval(clamp_big(lo), clamp_big(hi))


# A cable's entries of minimax_lines' `own` (minimax_row's): u_i, s_i = |b_i|, active_i; minimax_line adds a_i, b_i,
# T_min_i, T_max_i below them (the line's interval: minimax_cable's rows)
MINIMAX_OWN = 3
CABLE_OWN = 7


def _cable_lines(a_i: ca.SX, b_i: ca.SX, T0_i: ca.SX, half_i: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Cable i's minimax lines: (u_i, v_i, s_i, active_i); an inactive cable's lines sit at -BIG."""
    active = ca.fabs(b_i) > _TINY
    d = a_i - T0_i
    sgn = ca.if_else(b_i >= 0, 1.0, -1.0)
    return (ca.if_else(active, sgn * d - half_i, -BIG), ca.if_else(active, -sgn * d - half_i, -BIG), ca.fabs(b_i),
            active)


def minimax_line(name: str = "minimax_line") -> ca.Function:
    """One cable's column of the minimax kernels' rows (minimax_lines' own with the cable's a_i, b_i, T_min_i,
    T_max_i below it, CABLE_OWN values) and its v_i, s_i, from (a_i, b_i, T_min_i, T_max_i): the C API runs it over the
    cables (the flash holds one cable's code, not n), with minimax_lines' arithmetic (T0 and half as the minimax
    kernel forms them), so the values are the same bits."""
    a, b, lo, hi = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("T_min"), ca.SX.sym("T_max")
    u, v, s, active = _cable_lines(a, b, (lo + hi) / 2.0, (hi - lo) / 2.0)
    return ca.Function(name, [a, b, lo, hi], [ca.vertcat(u, s, active, a, b, lo, hi), v, s],
                       ["a", "b", "T_min", "T_max"], ["own", "v", "s"])


def minimax_lines(a: ca.SX, b: ca.SX, T0: ca.SX, half: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """minimax_gamma's lines: (own, v, s, any_active), own's column i cable i's [u_i, s_i, active_i] (contiguous
    in C, which is column-major). An inactive cable's lines sit at -BIG."""
    n = a.shape[0]
    u: list[ca.SX] = []
    v: list[ca.SX] = []
    s: list[ca.SX] = []
    active: list[ca.SX] = []
    for i in range(n):
        for out, x in zip((u, v, s, active), _cable_lines(a[i], b[i], T0[i], half[i])):
            out.append(x)
    any_active = active[0]
    for c in active[1:]:
        any_active = ca.logic_or(any_active, c)
    own = ca.horzcat(ca.vertcat(*u), ca.vertcat(*s), ca.vertcat(*active)).T
    return own, ca.vertcat(*v), ca.vertcat(*s), any_active


def minimax_row(n: int, name: str = "minimax_row") -> ca.Function:
    """One cable i's part of minimax_gamma's crossing: (cable i's [u_i, s_i, active_i], every v_j and s_j, the
    crossing so far) -> min(so far, max_j (v_j - u_i) / max(s_i + s_j, TINY)), where cable i is active.

    minimax_gamma calls it cable after cable (CasADi inlines it); the C API runs the same code in a loop over the
    cables, so the flash holds one cable's n pairs instead of all n^2, and the values are the same bits."""
    own, v, s, acc = ca.SX.sym("own", MINIMAX_OWN), ca.SX.sym("v", n), ca.SX.sym("s", n), ca.SX.sym("acc")
    worst_j = ca.SX(-BIG)
    for j in range(n):
        worst_j = ca.fmax(worst_j, (v[j] - own[0]) / ca.fmax(own[1] + s[j], _TINY))
    return ca.Function(name, [own, v, s, acc], [ca.fmin(acc, ca.if_else(own[2], worst_j, BIG))],
                       ["own", "v", "s", "acc"], ["acc_next"])


def minimax_cable(n: int, name: str = "minimax_cable") -> ca.Function:
    """One cable's part of the minimax kernel: (cable i's [u_i, s_i, active_i, a_i, b_i, T_min_i, T_max_i], every
    v_j and s_j, [crossing, lo, hi] so far) -> minimax_row's crossing and the line's box interval [lo, hi] (as
    box_interval intersects it, before its clamp) with cable i's. The C API runs it over the cables, so the flash
    holds one cable's code of both."""
    own, v, s, acc = ca.SX.sym("own", CABLE_OWN), ca.SX.sym("v", n), ca.SX.sym("s", n), ca.SX.sym("acc", 3)
    crossing = minimax_row(n)(own[:MINIMAX_OWN], v, s, acc[0])
    lo_i, hi_i = _cable_interval(own[3], own[4], own[5], own[6])
    return ca.Function(name, [own, v, s, acc], [ca.vertcat(crossing, ca.fmax(acc[1], lo_i), ca.fmin(acc[2], hi_i))],
                       ["own", "v", "s", "acc"], ["acc_next"])


def minimax_end(gamma_x: ca.SX, any_active: ca.SX, fallback: ca.SX) -> ca.SX:
    """The minimax gamma from the crossing over every cable: clamped at 0 (fallback where no cable has b_i != 0)."""
    return ca.if_else(any_active, ca.fmin(ca.fmax(gamma_x, 0.0), BIG), ca.fmax(fallback, 0.0))


def minimax_gamma(a: ca.SX, b: ca.SX, T0: ca.SX, half: ca.SX, fallback: ca.SX) -> ca.SX:
    """The gamma >= 0 minimising the largest limit violation f(gamma) = max_i |a_i - T0_i + gamma b_i| - half_i.

    Cable i contributes one rising line u_i + |b_i| gamma and one falling line v_i - |b_i| gamma
    (u_i, v_i = +-sign(b_i) d_i - half_i). f is the upper envelope of the rising maximum U and the
    falling maximum D, so its minimiser is where U meets D: U >= D exactly from
    gamma_x = min_i max_j (v_j - u_i) / (|b_i| + |b_j|) on. Clamped at 0; cables with b_i = 0 only
    lift the floor and do not move the minimiser. O(n^2) and exact, no search; cable by cable through
    minimax_row (the C API's loop)."""
    n = a.shape[0]
    own, v, s, any_active = minimax_lines(a, b, T0, half)
    # Inactive lines sit at -BIG: as j they give hugely negative crossings (never the max), as i
    # hugely positive ones (never the min), so no per-pair branch is needed.
    row = minimax_row(n)
    gamma_x = ca.SX(BIG)
    for i in range(n):
        gamma_x = row(own[:, i], v, s, gamma_x)
    return minimax_end(gamma_x, any_active, fallback)
