"""Tension distribution over the whole null space of A, as straight-line CasADi SX.

The law's tensions are T = c + N z with c on the paper's line (c = a + gamma b, tension.py) and N a basis
of null(A): every such T delivers the same wrench A c. Which z keep T inside [T_min, T_max] is a
polytope question that an LP answers with iterations; here it is answered in closed form, with a
cost fixed at build time, by cocircuits:

For B (n x s, full column rank) and a support set C of s + 1 cables, the vector y on C with
y_j = (-1)^pos(j) det(B_{C minus j}) (the generalized cross product of the rows B_C) is orthogonal to
range(B), so y^T T = y^T c for every T in c + range(B). Conversely these y are the facet normals of the
zonotope "box projected along range(B)", so

    exists u: T_min <= c + B u <= T_max   <=>   for every C: lo_C <= y_C^T c <= hi_C,
    lo_C = sum_{i in C} min(y_i T_min_i, y_i T_max_i),  hi_C likewise with max,

exactly, degenerate configurations included (a rank-deficient B_C gives y = 0, a void constraint). For
B = N (s = r) this is wrench feasibility, A c in A [T_min, T_max] (the hyperplane-shifting method of the
cable-robot literature), and y can be had from A instead: y = A^T n_S with n_S the generalized cross
product of the m - 1 columns A_S, S the cables outside C.

No loop count depends on data and nothing iterates; branches are ca.if_else / fmin / fmax selects.
"""
from __future__ import annotations

from functools import cache
from itertools import combinations

import casadi as ca
import numpy as np

from .tension import BIG, clamp_big

_TINY = 1e-30  # as tension.py: also representable in float
REL_TOL = 1e-10  # distribute's default feasibility tolerance, relative to the tensions' magnitude
INSET = 0.0  # distribute's default inset (fraction of each coordinate's interval), see distribute


# A support set C, the y on it, and for cocircuits taken from A the n_S with y = A^T n_S
Cocircuit = tuple[tuple[int, ...], list[ca.SX], "list[ca.SX] | None"]


class _Minors:
    """Memoised minors det(M[rows, cols]) by Laplace expansion along the first column.

    Expansion needs no division or pivoting (so no data-dependent branch), and the memo shares every
    sub-minor between the support sets: the minors of N[:, k:] are built from those of N[:, k+1:], which
    are exactly the ones the next coordinate of `distribute` needs."""

    def __init__(self, M: ca.SX) -> None:
        self.M = M
        self._memo: dict[tuple[tuple[int, ...], tuple[int, ...]], ca.SX] = {}

    def det(self, rows: tuple[int, ...], cols: tuple[int, ...]) -> ca.SX:
        if not rows:
            return ca.SX(1.0)
        key = (rows, cols)
        if key not in self._memo:
            acc = ca.SX(0.0)
            for t, row in enumerate(rows):
                term = self.M[row, cols[0]] * self.det(rows[:t] + rows[t + 1:], cols[1:])
                acc = acc - term if t % 2 else acc + term
            self._memo[key] = acc
        return self._memo[key]


def _cocircuits_from_basis(minors: _Minors, n: int, cols: tuple[int, ...]) -> list[tuple[tuple[int, ...], list[ca.SX]]]:
    """[(C, y_C)] for every (s+1)-subset C, y orthogonal to the columns `cols` (s of them) of the basis."""
    out = []
    for C in combinations(range(n), len(cols) + 1):
        y = []
        for t in range(len(C)):
            d = minors.det(C[:t] + C[t + 1:], cols)
            y.append(-d if t % 2 else d)
        out.append((C, y))
    return out


def _cross_of(minors: _Minors, S: tuple[int, ...], m: int) -> list[ca.SX]:
    """n_S, the generalized cross product of the m - 1 columns of A that the rows S of `minors` (of A^T, or of
    rows holding those columns) are: n_S[t] = (-1)^t det of those columns without coordinate t."""
    n_S = []
    for t in range(m):
        d = minors.det(S, tuple(range(t)) + tuple(range(t + 1, m)))
        n_S.append(-d if t % 2 else d)
    return n_S


def _cocircuits_from_rows(A: ca.SX) -> list[Cocircuit]:
    """The same y for the whole null space, from A: for each (m-1)-subset S, y = A^T n_S on C = not S."""
    m, n = A.shape
    minors = _Minors(A.T)  # rows of A.T are cables: det(A.T[S, rows]) expands along the cables of S
    out: list[Cocircuit] = []
    for S in combinations(range(n), m - 1):
        n_S = _cross_of(minors, S, m)
        C = tuple(j for j in range(n) if j not in S)
        y = [sum((n_S[t] * A[t, j] for t in range(m)), ca.SX(0.0)) for j in C]
        out.append((C, y, n_S))
    return out


def _offsets(C: tuple[int, ...], y: list, d_min: ca.SX, d_max: ca.SX) -> tuple[ca.SX, ca.SX]:
    """min and max of y^T (T - x) over the box, from d_min = T_min - x and d_max = T_max - x.

    Summed term by term, so no large sums cancel, and for x inside the box lo <= 0 <= hi holds in
    floating point too: each d_min_i <= 0 <= d_max_i exactly, so each min is <= 0 and each max >= 0."""
    lo, hi = ca.SX(0.0), ca.SX(0.0)
    for i, yi in zip(C, y):
        u, v = yi * d_min[i], yi * d_max[i]
        lo, hi = lo + ca.fmin(u, v), hi + ca.fmax(u, v)
    return lo, hi


def _dot(C: tuple[int, ...], y: list, x: ca.SX) -> ca.SX:
    acc = ca.SX(0.0)
    for i, yi in zip(C, y):
        acc = acc + yi * x[i]
    return acc


def _line_interval(beta: ca.SX, lo_C: ca.SX, hi_C: ca.SX, floor: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The t with lo_C <= t beta <= hi_C (lo_C <= hi_C): all or nothing when beta = 0: (-BIG, BIG), or where 0 is
    outside [lo_C, hi_C] (no t at all, "blocked") the upper end -BIG, which interval_end (and
    _intersect_blocked) reads as empty.

    No constraint when hi_C - lo_C = sum |y_i| (T_max_i - T_min_i) < floor: y is zero to round-off (a
    rank-deficient support, e.g. two parallel cables, whose minors from N come out as round-off rather
    than as exact zeros); its bounds would be ratios of round-off.

    "Nothing" is the upper end's fallback BIG - 2 BIG x blocked (exact in float too), not a (BIG, -BIG) pair:
    intersected, the two give the same interval, and it costs two operations per support instead of four selects."""
    void = hi_C - lo_C < floor
    nz = ca.fabs(beta) > _TINY
    use = ca.logic_and(nz, ca.logic_not(void))
    bs = ca.if_else(use, beta, 1.0)
    u, v = lo_C / bs, hi_C / bs
    # not use and 0 outside [lo_C, hi_C]: beta = 0, y not void; a product of 0/1 flags (&& || ! are branches in C)
    blocked = (1 - nz) * (1 - void) * (1 - (lo_C <= 0.0) * (0.0 <= hi_C))
    return ca.if_else(use, ca.fmin(u, v), -BIG), ca.if_else(use, ca.fmax(u, v), BIG - 2.0 * BIG * blocked)


def _intersect_blocked(pairs: list[tuple[ca.SX, ca.SX]]) -> tuple[ca.SX, ca.SX]:
    """_intersect of _line_interval's (lo, hi) pairs, empty (BIG, -BIG) where any support is blocked (hi = -BIG).

    The lower end takes each support's min(lo, hi) (its lo exactly: lo <= hi, or the blocked hi = -BIG, which
    leaves the lower end as it is) and is formed first, so that each support's upper end is made with it and is all
    that waits for the second pass: one value per support instead of the four its ends are made from (spatial8's
    56 cocircuits held 299 values at once, its generated code spilling them to the stack)."""
    lo, hi = ca.SX(-BIG), ca.SX(BIG)
    for lo_C, hi_C in pairs:
        lo, hi = _meet(lo, hi, lo_C, hi_C)
    return interval_end(ca.vertcat(lo, hi))


def _z_interval(beta: ca.SX, lo_C: ca.SX, hi_C: ca.SX, reach: ca.SX, floor: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The t with lo_C <= t beta <= hi_C, or no constraint when that strip is wider than `reach` or y
    is zero to round-off (hi_C - lo_C < floor, as in _line_interval).

    A strip that wide cannot decide a choice whose every feasible value is within +-reach/2: either it
    holds the feasible ones or none exist (the final violation test sees that). What it removes is the
    case that matters: beta at round-off level (the pivoted basis has exact zeros there) meeting a line
    point on a limit to round-off, which would otherwise give an arbitrary bound or an empty interval."""
    spread = hi_C - lo_C
    relevant = ca.logic_and(spread >= floor, ca.fabs(beta) * reach > spread)
    bs = ca.if_else(relevant, beta, 1.0)
    u, v = lo_C / bs, hi_C / bs
    return ca.if_else(relevant, ca.fmin(u, v), -BIG), ca.if_else(relevant, ca.fmax(u, v), BIG)


def _widest(T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    w = T_max[0] - T_min[0]
    for i in range(1, T_min.shape[0]):
        w = ca.fmax(w, T_max[i] - T_min[i])
    return w


def _scale(c: ca.SX, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """The tensions' magnitude, max_i max(|T_min_i|, |T_max_i|, |c_i|): what round-off is relative to."""
    scale = ca.SX(_TINY)
    for i in range(c.shape[0]):
        scale = ca.fmax(scale, ca.fmax(ca.fmax(ca.fabs(T_min[i]), ca.fabs(T_max[i])), ca.fabs(c[i])))
    return scale


def _inset_past(z: ca.SX, lo: ca.SX, hi: ca.SX, goal: ca.SX, inset: float) -> ca.SX:
    """z (the goal clamped into [lo, hi]) moved past the nearer end by min(inset x width, the goal's distance
    from it): 0 where the goal is inside (bit for bit), continuous, and off the boundary, whose fibre would make
    the next coordinates jump as the polytope turns (a face switching vertex)."""
    if inset <= 0.0:
        return z
    room = inset * ca.fmax(hi - lo, 0.0)
    return z + ca.fmin(room, ca.fmax(lo - goal, 0.0)) - ca.fmin(room, ca.fmax(goal - hi, 0.0))


def _into_box(cur: ca.SX, T_min: ca.SX, T_max: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(cur clipped into the box, the largest amount by which cur left it)."""
    violation = ca.SX(0.0)
    for i in range(cur.shape[0]):
        violation = ca.fmax(violation, ca.fmax(T_min[i] - cur[i], cur[i] - T_max[i]))
    return ca.fmin(ca.fmax(cur, T_min), T_max), violation


def _meet(lo: ca.SX, hi: ca.SX, lo_C: ca.SX, hi_C: ca.SX) -> tuple[ca.SX, ca.SX]:
    """[lo, hi] intersected with a support's [lo_C, hi_C] (lo_C <= hi_C, or a blocked support's hi_C = -BIG): the
    lower end takes min(lo_C, hi_C) (lo_C exactly, or where blocked -BIG, which leaves it as it is), so that each
    support's ends are made together and only the interval so far waits between supports."""
    return ca.fmax(lo, ca.fmin(lo_C, hi_C)), ca.fmin(hi, hi_C)


def _intersect(pairs: list[tuple[ca.SX, ca.SX]]) -> tuple[ca.SX, ca.SX]:
    lo, hi = ca.SX(-BIG), ca.SX(BIG)
    for lo_C, hi_C in pairs:
        lo, hi = _meet(lo, hi, lo_C, hi_C)
    return clamp_big(lo), clamp_big(hi)


def _pivot(diag: list[ca.SX]) -> tuple[ca.SX, list[ca.SX]]:
    """null_basis's pivot: the largest residual diagonal and, per cable, 1 for the lowest index holding it (0
    elsewhere); where no diagonal is >= it (NaN) the last cable."""
    n = len(diag)
    dmax = diag[0]
    for d in diag[1:]:
        dmax = ca.fmax(dmax, d)
    first, seen = [], ca.SX(0.0)
    for i in range(n):
        take = diag[i] >= dmax
        # 0/1 products, not && || ! (branches in C)
        first.append(take if i == 0 else take * (1 - seen))
        seen = take if i == 0 else seen + take * (1 - seen)
    # no diagonal >= dmax (NaN): the last cable, as the scan from the bottom took
    first[n - 1] = first[n - 1] + (1 - seen)
    return dmax, first


def null_basis(A: ca.SX, A_pinv: ca.SX | None, order: tuple[int, ...] | None = None,
               whitened: ca.SX | None = None) -> ca.SX:
    """An n x r basis of null(A) with orthonormal columns, by pivoted Cholesky of P = I - A^+ A.

    whitened: W with A^+ A = W^T W (tension.TensionTerms.W: D^-1/2 L^-1 A with L D L^T = A A^T) instead of
    A^+: P = I - W^T W, the same projector from half the triangular solves.

    r = n - m fixed steps; each takes the cable with the largest residual diagonal (the lowest index
    among ties, by an if_else scan), so every pivot is >= (r - k)/n >= 1/n and no division is by a small
    number. L L^T = P with P a rank-r projector makes the columns of L orthonormal, so z = 0 is the
    tension nearest the line point in 2-norm and |z| is in newtons.

    The pivot switches where two residual diagonals cross, and the basis turns there (distribute's
    choice depends on the basis where c is outside the box). `order` fixes the r pivots at build time
    instead (pivot_order at a representative pose): no selects and a basis continuous in A, valid while
    its pivots stay away from 0 (null_basis_pivots reports them)."""
    m, n = A.shape
    r = n - m
    if whitened is not None:
        left, right = whitened.T, whitened  # A^+ A = W^T W
    elif A_pinv is not None:
        left, right = A_pinv, A
    else:
        raise ValueError("null_basis needs A_pinv or whitened")
    P = ca.SX.zeros(n, n)
    for i in range(n):  # one triangle: P is symmetric, and exactly so this way
        for j in range(i, n):
            P[i, j] = (1.0 if i == j else 0.0) - ca.dot(left[i, :].T, right[:, j])
            P[j, i] = P[i, j]
    diag = [P[i, i] for i in range(n)]
    cols: list[ca.SX] = []
    for step in range(r):
        if order is not None:
            p = order[step]
            res = P[:, p]
            for L in cols:
                res = res - L * L[p]
            L_new = res / ca.sqrt(ca.fmax(diag[p], _TINY))
            cols.append(L_new)
            diag = [diag[i] - L_new[i] * L_new[i] for i in range(n)]
            continue
        dmax, first = _pivot(diag)

        # Column of P and entries of the earlier columns at the pivot, by the one-hot flags (c ? x : 0, summed:
        # exactly the entry, NaN-free elsewhere), half the selects of a chain of if_else.
        def pick(values: list[ca.SX]) -> ca.SX:
            acc = ca.if_else(first[0], values[0], 0.0)
            for i in range(1, n):
                acc = acc + ca.if_else(first[i], values[i], 0.0)
            return acc

        chosen = [ca.vertcat(*[pick([P[j, i] for i in range(n)]) for j in range(n)])]
        chosen += [pick([L[i] for i in range(n)]) for L in cols]
        res = chosen[0]
        for L, L_p in zip(cols, chosen[1:]):
            res = res - L * L_p
        L_new = res / ca.sqrt(ca.fmax(dmax, _TINY))
        cols.append(L_new)
        diag = [diag[i] - L_new[i] * L_new[i] for i in range(n)]
    return ca.horzcat(*cols) if cols else ca.SX.zeros(n, 0)


BASIS_OK_TOL = 1e-3  # the fixed pivots' basis is used while max |N^T N - I| stays below this


def basis_ok(N: ca.SX) -> ca.SX:
    """1 where the fixed pivots' basis N is orthonormal to BASIS_OK_TOL (NaN: 0), else the pivoted one is used."""
    r = N.shape[1]
    return ca.mmax(ca.fabs(N.T @ N - ca.DM.eye(r))) <= BASIS_OK_TOL


def basis_diagonal(W: ca.SX) -> list[ca.SX]:
    """The diagonal of P = I - W^T W, as null_basis forms it."""
    return [1.0 - ca.dot(W[:, i], W[:, i]) for i in range(W.shape[1])]


def basis_column_step(m: int, n: int, name: str = "basis_column") -> ca.Function:
    """One column of null_basis's factor from W (m x n, A^+ A = W^T W) at a pivot p the C API chooses, the same code
    for every column and both pivot rules: the r columns at the build-time pivots, then where they collapsed
    (basis_pivot_step's ok = 0) r more at the largest residual diagonal's. Inputs: W; its column p (w_p: a pointer
    into W); p; the residual diagonal the column is divided by (d_p: diag[p] at a fixed pivot, basis_pivot_step's
    dmax at a chosen one); the residual diagonal; the basis so far (n x r, its columns from this one on zero: a zero
    column subtracts an exact zero) and its row p (Lp). Outputs: the column and the residual diagonal after it.

    null_basis's arithmetic: P's column p is e_p - W^T w_p, the dot products null_basis forms (to the sign of an
    exact zero), and no pick over the cables (the pointer is the pick)."""
    r = n - m
    W, w_p = ca.SX.sym("W", m * n), ca.SX.sym("w_p", m)
    p, d_p = ca.SX.sym("p"), ca.SX.sym("d_p")
    diag, L, Lp = ca.SX.sym("diag", n), ca.SX.sym("L", n * r), ca.SX.sym("Lp", r)
    Wm, Lm = ca.reshape(W, m, n), ca.reshape(L, n, r)
    res = ca.vertcat(*[(p == i) - ca.dot(Wm[:, i], w_p) for i in range(n)])
    for j in range(r):
        res = res - Lm[:, j] * Lp[j]
    col = res / ca.sqrt(ca.fmax(d_p, _TINY))
    after = ca.vertcat(*[diag[i] - col[i] * col[i] for i in range(n)])
    return ca.Function(name, [W, w_p, p, d_p, diag, L, Lp], [col, after],
                       ["W", "w_p", "p", "d_p", "diag", "L", "Lp"], ["column", "diag_next"], {"cse": True})


def basis_pivot_step(n: int, r: int, name: str = "basis_pivot") -> ca.Function:
    """null_basis's pivot rule on a residual diagonal (n): the pivot p (the lowest index of the largest diagonal;
    NaN everywhere: the last cable), that diagonal dmax; and basis_ok of the basis N (n x r) given with it (the fixed
    pivots' basis, once it is made; in the second pass whatever N then holds, whose ok the C API does not read)."""
    diag, N = ca.SX.sym("diag", n), ca.SX.sym("N", n * r)
    dmax, first = _pivot([diag[i] for i in range(n)])
    p = first[1] if n > 1 else ca.SX(0.0)
    for i in range(2, n):
        p = p + first[i] * float(i)
    return ca.Function(name, [diag, N], [p, dmax, basis_ok(ca.reshape(N, n, r))], ["diag", "N"],
                       ["p", "dmax", "ok"], {"cse": True})


# A cable's row of the interval from a basis: T_min - a, T_max - a and b
ROW_EXTRA = 3


def support_step(r: int, name: str = "support_step") -> ca.Function:
    """One support's part of gamma's interval from an r-column basis N: (the rows of its r + 1 cables C, as
    basis_rows has them; det N[C minus C_t, :] for t = 0..r, from basis_minors; the floor; the interval so far
    [lo, hi]) -> that interval intersected with the support's (_line_interval, _meet).

    The one-piece step calls it support after support (CasADi inlines it); the C API runs the same code in a loop
    over a table of the supports, so the flash holds one support's code instead of C(n, r + 1) of them, and the
    values are the same bits either way."""
    rows = [ca.SX.sym(f"row{t}", ROW_EXTRA) for t in range(r + 1)]
    minors = [ca.SX.sym(f"minor{t}") for t in range(r + 1)]
    floor, acc = ca.SX.sym("floor"), ca.SX.sym("acc", 2)
    C = tuple(range(r + 1))
    y = [-d if t % 2 else d for t, d in enumerate(minors)]  # the generalized cross product of the rows N_C
    d_min, d_max, bb = (ca.vertcat(*[row[k] for row in rows]) for k in range(ROW_EXTRA))
    lo_C, hi_C = _offsets(C, y, d_min, d_max)
    lo_C, hi_C = _line_interval(_dot(C, y, bb), lo_C, hi_C, floor)
    out = ca.vertcat(*_meet(acc[0], acc[1], lo_C, hi_C))
    names = [f"row{t}" for t in range(r + 1)] + [f"minor{t}" for t in range(r + 1)] + ["floor", "acc"]
    return ca.Function(name, [*rows, *minors, floor, acc], [out], names, ["acc_next"])


def two_supports(step: ca.Function, own: int, name: str) -> ca.Function:
    """`step` (a support's: its `own` first inputs, inputs shared by every support, the interval so far last) run
    twice, for a first and a second support: (the first's own inputs, the second's, the shared ones, acc) ->
    step(second, step(first, acc)). The C API's loops call it once per pair of supports, half the calls (and their
    pointer setting) of one per support; an odd count repeats the last support, which changes nothing (each step
    intersects: fmax and fmin are idempotent), so the bits are the single step's run over the supports."""
    n_in = step.n_in()
    names = [step.name_in(i) for i in range(n_in)]
    first = [ca.SX.sym(f"{names[i]}_1", *step.size_in(i)) for i in range(own)]
    second = [ca.SX.sym(f"{names[i]}_2", *step.size_in(i)) for i in range(own)]
    shared = [ca.SX.sym(names[i], *step.size_in(i)) for i in range(own, n_in - 1)]
    acc = ca.SX.sym(names[-1], *step.size_in(n_in - 1))
    out = step(*second, *shared, step(*first, *shared, acc))
    return ca.Function(name, [*first, *second, *shared, acc], [out],
                       [f"{x}_1" for x in names[:own]] + [f"{x}_2" for x in names[:own]] + names[own:],
                       [step.name_out(0)])


def loops_from_A(m: int) -> bool:
    """Whether the cocircuits from A (m x n: the interval of gamma_interval, distribute_by_cables) are built support
    by support, as the C API's loops run them: n_S of m - 1 columns is a sign change (m = 2) or a cross product
    (m = 3) per support; for more coordinates its minors are worth sharing between the supports, which only the
    straight-line code does (spatial12's distribution: 5.5 times the operations support by support)."""
    return m <= 3


def cable_support_step(m: int, n: int, name: str = "cable_support_step") -> ca.Function:
    """One support's part of gamma's interval with its cocircuit from A (m x n, interval_from_rows): (the rows of
    the m - 1 cables S, then of the n - m + 1 cables C outside S, as cable_rows has them; A b; the interval so far
    [lo, hi]) -> that interval intersected with the support's.

    n_S is the generalized cross product of the columns A_S (the minors _Minors makes of A^T) and y_j = n_S . A_j
    on C, so the values are the bits of the straight-line cocircuits; a degenerate support's y is an exact zero
    (n_S of parallel columns is 0 - 0), so no floor. The C API runs it in a loop over a table of the supports, as
    support_step's."""
    rows = [ca.SX.sym(f"row{t}", 2 + m) for t in range(n)]
    Ab, acc = ca.SX.sym("Ab", m), ca.SX.sym("acc", 2)
    n_S = _cross(rows[:m - 1], m, 2)
    own = rows[m - 1:]
    y = [sum((n_S[t] * row[2 + t] for t in range(m)), ca.SX(0.0)) for row in own]
    d_min, d_max = ca.vertcat(*[row[0] for row in own]), ca.vertcat(*[row[1] for row in own])
    lo_C, hi_C = _offsets(tuple(range(len(own))), y, d_min, d_max)
    # n_S^T A b = y^T b
    lo_C, hi_C = _line_interval(ca.dot(ca.vertcat(*n_S), Ab), lo_C, hi_C, ca.SX(0.0))
    out = ca.vertcat(*_meet(acc[0], acc[1], lo_C, hi_C))
    names = [f"row{t}" for t in range(n)] + ["Ab", "acc"]
    return ca.Function(name, [*rows, Ab, acc], [out], names, ["acc_next"])


def cable_rows(a: ca.SX, b: ca.SX, T_min: ca.SX, T_max: ca.SX, A: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(R, A b): R's column i is cable i's row [T_min_i - a_i, T_max_i - a_i, A[:, i]] (contiguous in C, which is
    column-major), what cable_support_step reads."""
    return ca.vertcat((T_min - a).T, (T_max - a).T, A), A @ b


def cable_supports(n: int, m: int) -> list[tuple[int, ...]]:
    """The supports of the interval from A, in the order of the intersection: for each (m-1)-subset S of the
    cables, S and then the cables outside it."""
    return [S + tuple(j for j in range(n) if j not in S) for S in combinations(range(n), m - 1)]


def in_pairs(table: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
    """A loop's table of supports as pairs (two_supports): consecutive rows joined, the last repeated where their
    count is odd."""
    rows = list(table) + ([table[-1]] if len(table) % 2 else [])
    return [rows[i] + rows[i + 1] for i in range(0, len(rows), 2)]


def basis_rows(a: ca.SX, b: ca.SX, T_min: ca.SX, T_max: ca.SX, rel_tol: float | ca.SX) -> tuple[ca.SX, ca.SX]:
    """(R, floor): R's column i is cable i's row [T_min_i - a_i, T_max_i - a_i, b_i] (contiguous in C, which is
    column-major), floor the round-off level below which a support's y counts as zero (_line_interval: from the
    orthonormal N a void support's y comes out as round-off, not as exact zeros)."""
    return ca.horzcat(T_min - a, T_max - a, b).T, rel_tol * _widest(T_min, T_max)


def basis_minors(N: ca.SX) -> ca.SX:
    """det N[S, :] for every r-subset S of the cables (N: n x r), in combinations' order: each is shared by the r + 1
    supports around it, so they are made once (memoised Laplace expansion, as _Minors)."""
    n, r = N.shape
    minors = _Minors(N)
    return ca.vertcat(*[minors.det(S, tuple(range(r))) for S in combinations(range(n), r)])


def supports(n: int, r: int) -> list[tuple[int, ...]]:
    """The supports of the interval from an r-column basis, in the order of the intersection: the (r+1)-subsets."""
    return list(combinations(range(n), r + 1))


def support_minors(n: int, r: int) -> list[tuple[int, ...]]:
    """For each support C (supports' order), the index in basis_minors of C minus C_t, t = 0..r."""
    index = {S: i for i, S in enumerate(combinations(range(n), r))}
    return [tuple(index[C[:t] + C[t + 1:]] for t in range(r + 1)) for C in supports(n, r)]


def interval_end(acc: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The intersected interval clamped to +-BIG, empty (BIG, -BIG) where a support was blocked (hi = -BIG)."""
    lo, hi = clamp_big(acc[0]), clamp_big(acc[1])
    return ca.fmax(lo, ca.if_else(hi <= -BIG, BIG, -BIG)), hi


def _gamma_from(a: ca.SX, b: ca.SX, N: ca.SX | None, T_min: ca.SX, T_max: ca.SX,
                A: ca.SX | None, rel_tol: float | ca.SX) -> tuple[ca.SX, ca.SX]:
    """gamma_interval with the cocircuits from A when A is given, else from N.

    From A, degenerate supports give exact zeros (n_S of parallel columns is 0 - 0), so no floor; from
    the orthonormal N, y = 0 comes out as round-off, and a floor of rel_tol x the widest box keeps it out.
    From N support by support through support_step (its minors are the support's own, not shared between
    supports: the loop the C API runs); from A likewise through cable_support_step where loops_from_A, else in
    straight-line code that shares the minors of A between the supports."""
    if A is None:
        if N is None:
            raise ValueError("the cocircuits need A or a null-space basis N")
        n, r = N.shape
        R, floor = basis_rows(a, b, T_min, T_max, rel_tol)
        M = basis_minors(N)
        step = support_step(r)
        acc: ca.SX = ca.vertcat(ca.SX(-BIG), ca.SX(BIG))
        for C, idx in zip(supports(n, r), support_minors(n, r)):
            acc = step(*[R[:, i] for i in C], *[M[j] for j in idx], floor, acc)
        return interval_end(acc)
    m, n = A.shape
    if loops_from_A(m):
        R, Ab = cable_rows(a, b, T_min, T_max, A)
        cable_step = cable_support_step(m, n)
        acc = ca.vertcat(ca.SX(-BIG), ca.SX(BIG))
        for cables in cable_supports(n, m):
            acc = cable_step(*[R[:, i] for i in cables], Ab, acc)
        return interval_end(acc)
    # straight-line, the minors shared between the supports
    d_min, d_max = T_min - a, T_max - a
    Ab = A @ b
    pairs = []
    for C, y, n_S in _cocircuits_from_rows(A):
        assert n_S is not None  # cocircuits from A carry their n_S
        lo_C, hi_C = _offsets(C, y, d_min, d_max)
        pairs.append(_line_interval(ca.dot(ca.vertcat(*n_S), Ab), lo_C, hi_C, ca.SX(0.0)))  # n_S^T A b = y^T b
    return _intersect_blocked(pairs)


def pivot_order(A: np.ndarray) -> tuple[tuple[int, ...], list[float]]:
    """The pivots null_basis would take on this numeric A, and their residual diagonals (>= 1/n)."""
    A = np.asarray(A, dtype=float)
    m, n = A.shape
    R = np.eye(n) - np.linalg.pinv(A) @ A
    order, pivots = [], []
    for _ in range(n - m):
        p = int(np.argmax(np.diag(R)))  # the first maximum, as the if_else scan
        order.append(p)
        pivots.append(float(R[p, p]))
        L = R[:, p] / np.sqrt(R[p, p])
        R = R - np.outer(L, L)
    return tuple(order), pivots


def by_cables(m: int, n: int) -> bool:
    """The distribution goes by cables (cocircuits of A, m x n) where m <= r = n - m, else in a null-space basis."""
    return m <= n - m


@cache
def interval_from_rows(m: int, n: int) -> bool:
    """Whether gamma_interval takes its cocircuits from A (m x n) rather than from a null-space basis: whichever
    costs fewer instructions for these sizes, decided on stand-in symbols (the real N and A are expressions of q
    whose own cost would be counted too). The minors are r x r from N, (m-1) x (m-1) from A, by Laplace
    expansion: far from r = m the larger one is not even built (from N, 17 cables on 3 coordinates took 50 s and
    was not chosen)."""
    r = n - m
    if m > r + 1:
        return False
    if r > m + 1:
        return True
    sym = [ca.SX.sym(name, n) for name in ("a", "b", "l", "h")]
    Ns, As = ca.SX.sym("N", n, r), ca.SX.sym("A", m, n)
    costs = [ca.Function("cost", [*sym, Ns, As], [ca.vertcat(*_gamma_from(
                 sym[0], sym[1], Ns, sym[2], sym[3], X, REL_TOL))]).n_instructions() for X in (None, As)]
    return costs[1] < costs[0]


def gamma_interval(a: ca.SX, b: ca.SX, N: ca.SX | None, T_min: ca.SX, T_max: ca.SX,
                   A: ca.SX | None = None, rel_tol: float | ca.SX = REL_TOL) -> tuple[ca.SX, ca.SX]:
    """(lo, hi): the exact set of gamma for which some T in the box has A T = A (a + gamma b).

    One interval per cocircuit of the whole null space (C(n, m - 1) of them), intersected; clamped to
    +-BIG, empty when lo > hi (tension.py's conventions). With A given, the cocircuits come from A or
    from N (any basis of null(A): the interval does not depend on which), as interval_from_rows decides; N may
    then be None where it decides for A."""
    if A is not None and not interval_from_rows(A.shape[0], A.shape[1]):
        A = None
    if A is None and N is None:
        raise ValueError("gamma_interval needs a null-space basis N where the cocircuits come from it")
    return _gamma_from(a, b, N, T_min, T_max, A, rel_tol)


def first_support_step(r: int, name: str = "first_support_step") -> ca.Function:
    """One support's part of the first coordinate's interval in `distribute` (an r-column basis N, r >= 2): (the
    rows of its r cables C, as first_rows has them: T_min - c, T_max - c, N[:, 0]; det N[C minus C_t, 1:] for
    t = 0..r-1, from first_minors; reach and floor; the interval so far [lo, hi]) -> that interval intersected
    with the support's (_z_interval, _meet).

    beta = det N[C, :] is the Laplace expansion along column 0 that _Minors makes, and y the cocircuit of
    N[:, 1:] on C, so the values are the bits of the straight-line expansion. distribute calls it support after
    support (CasADi inlines it); the C API runs the same code in a loop over a table of the supports (the flash
    holds one support's code instead of C(n, r) of them)."""
    rows = [ca.SX.sym(f"row{t}", ROW_EXTRA) for t in range(r)]
    minors = [ca.SX.sym(f"minor{t}") for t in range(r)]
    reach, floor, acc = ca.SX.sym("reach"), ca.SX.sym("floor"), ca.SX.sym("acc", 2)
    C = tuple(range(r))
    y = [-d if t % 2 else d for t, d in enumerate(minors)]
    beta = ca.SX(0.0)
    for t in range(r):
        term = rows[t][2] * minors[t]
        beta = beta - term if t % 2 else beta + term
    d_min, d_max = (ca.vertcat(*[row[k] for row in rows]) for k in range(2))
    lo_C, hi_C = _offsets(C, y, d_min, d_max)
    out = ca.vertcat(*_meet(acc[0], acc[1], *_z_interval(beta, lo_C, hi_C, reach, floor)))
    names = [f"row{t}" for t in range(r)] + [f"minor{t}" for t in range(r)] + ["reach", "floor", "acc"]
    return ca.Function(name, [*rows, *minors, reach, floor, acc], [out], names, ["acc_next"])


def first_rows(c: ca.SX, N: ca.SX, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """first_support_step's rows: column i is cable i's [T_min_i - c_i, T_max_i - c_i, N_i0] (contiguous in C)."""
    return ca.horzcat(T_min - c, T_max - c, N[:, 0]).T


def _first_minors(minors: _Minors, n: int, r: int) -> ca.SX:
    """det N[S, 1:] for every (r-1)-subset S of the cables, in combinations' order (support_minors(n, r - 1) indexes
    them): the y of the first coordinate's supports."""
    return ca.vertcat(*[minors.det(S, tuple(range(1, r))) for S in combinations(range(n), r - 1)])


def first_minors(N: ca.SX) -> ca.SX:
    n, r = N.shape
    return _first_minors(_Minors(N), n, r)


def distribution_bounds(c: ca.SX, T_min: ca.SX, T_max: ca.SX, rel_tol: float | ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(scale, reach, floor) of distribute: the tensions' magnitude, the width beyond which a strip cannot decide
    (|z| <= |T - c| <= 2 sqrt(n) scale for any T in the box) and the round-off level of a support's y."""
    scale = _scale(c, T_min, T_max)
    return scale, scale / rel_tol, rel_tol * _widest(T_min, T_max)


def first_loop(n: int, r: int) -> bool:
    """distribute's first coordinate runs over C(n, r) supports in a loop in the C API (r >= 2: for r = 1 it is
    the plain per-cable box, n short supports)."""
    return r >= 2


def last_support_step(name: str = "last_support_step") -> ca.Function:
    """One cable's part of the last coordinate's interval in `distribute` (an r-column basis, r >= 2: with the
    coordinates before it fixed, the plain per-cable box): (the cable's row as last_rows has it: T_min_i - cur_i,
    T_max_i - cur_i, N_i,r-1; reach and floor; the interval so far [lo, hi]) -> that interval intersected with the
    cable's (_z_interval, _meet). The cocircuit of no columns on one cable is y = [1] and beta its N entry: the
    straight-line expansion's expressions, so distribute (which calls it cable after cable) and the C API's loop over
    the cables make the same bits, and the flash holds one cable's code instead of n."""
    row, reach, floor, acc = ca.SX.sym("row", ROW_EXTRA), ca.SX.sym("reach"), ca.SX.sym("floor"), ca.SX.sym("acc", 2)
    lo_C, hi_C = _offsets((0,), [ca.SX(1.0)], row[0:1], row[1:2])
    out = ca.vertcat(*_meet(acc[0], acc[1], *_z_interval(row[2], lo_C, hi_C, reach, floor)))
    return ca.Function(name, [row, reach, floor, acc], [out], ["row", "reach", "floor", "acc"], ["acc_next"])


def last_rows(cur: ca.SX, N: ca.SX, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """last_support_step's rows: column i is cable i's [T_min_i - cur_i, T_max_i - cur_i, N_i,r-1] (contiguous in
    C), cur the tension after every coordinate but the last."""
    return ca.horzcat(T_min - cur, T_max - cur, N[:, N.shape[1] - 1]).T


def distribute(c: ca.SX, N: ca.SX, T_min: ca.SX, T_max: ca.SX, target: ca.SX | None = None,
               rel_tol: float | ca.SX = REL_TOL, inset: float = INSET,
               ok_tol: float | ca.SX | None = None, first: ca.SX | None = None,
               bounds: ca.SX | None = None, last: tuple[ca.SX, ca.SX] | None = None) -> tuple[ca.SX, ca.SX]:
    """(T, ok): T = c + N z inside the box whenever such a T exists, else the best this greedy gets.

    z is chosen one coordinate at a time: with z_1..z_{k-1} fixed, the exact interval of z_k for which
    z_{k+1..r} can still complete a tension in the box is the cocircuit condition for B = N[:, k+1:]
    (the plain per-cable box for k = r); z_k is the point of it nearest the target's coordinate (0
    without a target, so a c inside the box is returned bit for bit: rounding is monotone, so every
    interval computed for it contains 0 exactly). The target is a tension; its coordinate is
    z* = N^T (target - c), the projection onto c + null(A) for orthonormal N (null_basis's).

    T is clipped to the box, which only removes round-off where ok holds. ok: the unclipped T violates
    the box by at most rel_tol x max(|T_min|, |T_max|, |c|) (in exact arithmetic the same as "every
    interval is nonempty"; it bounds what the clip changes, so A T = A c to round-off where ok).

    With r >= 2 (first_loop) the first coordinate's interval goes support by support through first_support_step
    and the last one's cable by cable through last_support_step, as the C API's loops run them. The first may be
    given as `first`, the intersection [lo, hi] of every support's (the C API's loop), before its clamp to +-BIG,
    with `bounds`, distribution_bounds' [reach, floor, scale] as the loop had them; `last` = (the last coordinate's
    interval from the loop over the cables, before its clamp; the tension after every coordinate but the last, as
    distribute_before_last made it) takes the step from there, with `bounds`."""
    n, r = N.shape
    z_star = None if target is None else N.T @ (target - c)
    if bounds is None:
        scale, reach, floor = distribution_bounds(c, T_min, T_max, rel_tol)
    else:
        reach, floor, scale = bounds[0], bounds[1], bounds[2]
    walk = _Walk(c, N, T_min, T_max, z_star, reach, floor, inset, first)
    if last is None:
        cur = walk.run(range(r))
    else:
        cur = walk.coordinate(r - 1, last[1], last[0])
    T, violation = _into_box(cur, T_min, T_max)
    # ok_tol (default rel_tol): a caller that compares two evaluations of ok wants it far from round-off
    return T, violation <= (rel_tol if ok_tol is None else ok_tol) * scale


def distribute_before_last(c: ca.SX, N: ca.SX, T_min: ca.SX, T_max: ca.SX, first: ca.SX, bounds: ca.SX,
                           inset: float = INSET) -> ca.SX:
    """distribute's tension after every coordinate but the last (r >= 2), from the first's interval `first` and
    `bounds` as distribute takes them: the C API's kernel between its loop over the first coordinate's supports and
    its loop over the cables for the last (last_rows of it)."""
    r = N.shape[1]
    walk = _Walk(c, N, T_min, T_max, None, bounds[0], bounds[1], inset, first)
    return walk.run(range(r - 1))


class _Walk:
    """distribute's coordinates, one after the other."""

    def __init__(self, c: ca.SX, N: ca.SX, T_min: ca.SX, T_max: ca.SX, z_star: ca.SX | None, reach: ca.SX,
                 floor: ca.SX, inset: float, first: ca.SX | None) -> None:
        self.c, self.N, self.T_min, self.T_max, self.z_star = c, N, T_min, T_max, z_star
        self.reach, self.floor, self.inset, self.first = reach, floor, inset, first
        self.minors = _Minors(N)

    def run(self, ks: range) -> ca.SX:
        cur = self.c
        for k in ks:
            cur = self.coordinate(k, cur)
        return cur

    def coordinate(self, k: int, cur: ca.SX, last: ca.SX | None = None) -> ca.SX:
        """cur with coordinate k chosen (`last`: the last coordinate's interval as the C API's loop made it)."""
        N, T_min, T_max, reach, floor = self.N, self.T_min, self.T_max, self.reach, self.floor
        n, r = N.shape
        if k == 0 and first_loop(n, r):
            if self.first is None:
                R, M = first_rows(self.c, N, T_min, T_max), _first_minors(self.minors, n, r)
                step = first_support_step(r)
                first = ca.vertcat(ca.SX(-BIG), ca.SX(BIG))
                for C, idx in zip(supports(n, r - 1), support_minors(n, r - 1)):
                    first = step(*[R[:, i] for i in C], *[M[j] for j in idx], reach, floor, first)
                self.first = first
            lo, hi = clamp_big(self.first[0]), clamp_big(self.first[1])
        elif k == r - 1 and first_loop(n, r):
            if last is None:
                rows, step = last_rows(cur, N, T_min, T_max), last_support_step()
                last = ca.vertcat(ca.SX(-BIG), ca.SX(BIG))
                for i in range(n):
                    last = step(rows[:, i], reach, floor, last)
            lo, hi = clamp_big(last[0]), clamp_big(last[1])
        else:
            d_min, d_max = T_min - cur, T_max - cur
            pairs = []
            for C, y in _cocircuits_from_basis(self.minors, n, tuple(range(k + 1, r))):
                lo_C, hi_C = _offsets(C, y, d_min, d_max)
                # y^T N_k by Laplace along column k is det(N[C, k:]): the same memoised node
                beta = self.minors.det(C, tuple(range(k, r)))
                pairs.append(_z_interval(beta, lo_C, hi_C, reach, floor))
            lo, hi = _intersect(pairs)
        goal = ca.SX(0.0) if self.z_star is None else self.z_star[k]
        z_k = _inset_past(ca.fmin(ca.fmax(goal, lo), hi), lo, hi, goal, self.inset)
        return cur + N[:, k] * z_k


DET_TOL = 1e-6  # distribute_by_cables' default floor on |det A_B| / prod |A_b| (see there)


def cable_order(A: np.ndarray) -> tuple[tuple[int, ...], float]:
    """A build-time `order` for distribute_by_cables from a representative numeric A (the start pose).

    The basic cables (the last m) are the m columns with the largest |det A_B| / prod_b |A_b|_2 (a
    product of sines in [0, 1], the quantity distribute_by_cables checks against det_tol; the first
    such set in lexicographic order among ties); the free cables come first, in index order. Returns
    the order and that ratio at this A."""
    A = np.asarray(A, dtype=float)
    m, n = A.shape
    norms = np.linalg.norm(A, axis=0)
    best, best_B = -1.0, tuple(range(n - m, n))
    for B in combinations(range(n), m):
        size = float(np.prod(norms[list(B)]))
        ratio = abs(float(np.linalg.det(A[:, list(B)]))) / size if size > 0.0 else 0.0
        if ratio > best:
            best, best_B = ratio, B
    return tuple(i for i in range(n) if i not in best_B) + best_B, max(best, 0.0)


def basic_ratio(A: np.ndarray, order: tuple[int, ...]) -> float:
    """|det A_B| / prod_b |A_b|_2 for the basic cables of `order` at a numeric A (distribute_by_cables
    returns ok = 0 where this is below det_tol, c inside the box apart)."""
    A = np.asarray(A, dtype=float)
    B = list(order[A.shape[1] - A.shape[0]:])
    size = float(np.prod(np.linalg.norm(A[:, B], axis=0)))
    return abs(float(np.linalg.det(A[:, B]))) / size if size > 0.0 else 0.0


def distribute_by_cables(c: ca.SX, A: ca.SX, T_min: ca.SX, T_max: ca.SX, order: tuple[int, ...],
                         rel_tol: float | ca.SX = REL_TOL, inset: float = INSET,
                         det_tol: float = DET_TOL, ok_tol: float | ca.SX | None = None,
                         done: tuple[ca.SX, ca.SX, ca.SX] | None = None) -> tuple[ca.SX, ca.SX]:
    """(T, ok) as distribute, working on the cable tensions with cocircuits taken from A (no null basis).

    The free cables order[:r] are fixed one at a time; the last m, B = order[r:], are basic. With
    d = T - c, the free cables before k fixed at d_j, and R = order after k, a completion d_R in its box
    with A_R d_R = -sum_j A_j d_j - A_k d_k exists iff that wrench is in the zonotope A_R [box_R]. When
    A_R has rank m (it holds B) the zonotope's facet normals are among the n_S, S an (m-1)-subset of R
    (the generalized cross product of the columns A_S), so with y_i = n_S . A_i (0 on S) the test is,
    for every such S,

        y_k d_k in [-F_S - hi_S, -F_S - lo_S],   F_S = sum_{fixed j} y_j d_j,
        lo_S = sum_{i in R} min(y_i d_min_i, y_i d_max_i),  hi_S likewise with max,

    exactly. Cable k's interval is its own box intersected with these; d_k is the point of it nearest 0
    (so a c inside the box gives d = 0 and T = c bit for bit, as in distribute: every term of lo_S is
    <= 0 and of hi_S >= 0 in floating point too, and F_S = 0), or, where round-off has emptied an
    interval pinned to a point, the end set by the narrower strip (the better conditioned one).
    After the r free cables, A_B d_B = -sum_F A_j d_j is solved by Cramer's rule with the same
    cocircuits: for S = B minus b, n_S is orthogonal to the other basic columns, so d_b = -F_S / y_{S,b}
    (y_{S,b} = +-det A_B). In exact arithmetic the last step's conditions (S inside B) are exactly
    "d_B inside its box".

    For m <= 3 (loops_from_A) each (cable, S) is one by_cables_step on the cables' rows (by_cables_groups
    lists them), each free cable then fixed by by_cables_choose, the basic ones by by_cables_end: the loop
    the C API runs over a table of the supports, so the flash holds one support's code (the values are the
    same bits either way); F_S is n_S . W, W the wrench sum_j A_j d_j of the cables fixed so far. For more
    coordinates the straight-line code shares the minors and the sums between supports
    (_by_cables_shared). A constraint is void where its y is zero to round-off (hi_S - lo_S below rel_tol x
    prod_{s in S} |A_s|_1 x max_i |A_i|_1 x the widest box) or where y_k is so small that the strip is
    wider than scale / rel_tol in d_k (distribute's reach): it can then only decide in a tie, and a
    void constraint never makes ok wrong, only the final violation test decides it.

    The risk is B: where det A_B -> 0 along the motion the zonotope of the last cables flattens (its
    test becomes incomplete) and Cramer's rule divides by ~0. ok is therefore also 0 where
    |det A_B| < det_tol x prod_b |A_b|_2 (checked on the m Cramer denominators), unless every free
    d_j is exactly 0 (then d_B = 0 and T = c exactly): choose `order` with cable_order at a
    representative pose, and fall back to distribute where ok is 0.

    `done`: the rows with every free cable fixed, the bounds and W (the C API's loop), for the basic cables only."""
    m, n = A.shape
    order = tuple(int(i) for i in order)
    if sorted(order) != list(range(n)):
        raise ValueError(f"order must be a permutation of range({n}), got {order}")
    if done is None and not loops_from_A(m):
        return _by_cables_shared(c, A, T_min, T_max, order, rel_tol, inset, det_tol, ok_tol)
    if done is None:
        R = by_cables_rows(c, A, T_min, T_max)
        bounds = by_cables_bounds(c, R, T_min, T_max, rel_tol)
        step, choose = by_cables_step(m, n), by_cables_choose(m, inset)
        W = ca.SX.zeros(m)
        for cable, group in by_cables_groups(order, m):
            acc = ca.vertcat(R[0, cable], R[1, cable], ca.SX(0.0), ca.SX(0.0))
            for cables in group:
                acc = step(*[R[:, i] for i in cables], bounds, W, acc)
            fixed, W = choose(R[:, cable], acc, W)
            R[:BY_CABLES_OWN, cable] = fixed
    else:
        R, bounds, W = done
    return by_cables_end(c, A, T_min, T_max, R, bounds, W, order, det_tol,
                         rel_tol if ok_tol is None else ok_tol)


# A cable's row in the loop of distribute_by_cables (column-major, contiguous in C): d_min, d_max (both 0 once the
# cable is fixed), d (its move once fixed, 0 before), |A_i|_1, then A's column A_i; the first BY_CABLES_OWN are the
# ones fixing the cable writes
BY_CABLES_OWN = 3
BY_CABLES_ROW = 4


def _col1(A: ca.SX) -> list[ca.SX]:
    """|A_i|_1 of each column."""
    m, n = A.shape
    return [sum((ca.fabs(A[t, i]) for t in range(1, m)), ca.fabs(A[0, i])) for i in range(n)]


def by_cables_rows(c: ca.SX, A: ca.SX, T_min: ca.SX, T_max: ca.SX) -> ca.SX:
    """The cables' rows before any is fixed: [T_min_i - c_i, T_max_i - c_i, 0, |A_i|_1, A_i] in column i."""
    n = A.shape[1]
    col1 = _col1(A)
    return ca.vertcat((T_min - c).T, (T_max - c).T, ca.SX.zeros(1, n), ca.horzcat(*col1), A)


def by_cables_bounds(c: ca.SX, R: ca.SX, T_min: ca.SX, T_max: ca.SX, rel_tol: float | ca.SX) -> ca.SX:
    """[scale, floor, rel_tol]: the tensions' magnitude (_scale), the round-off level of a y's strip before the
    support's size (rel_tol x max_i |A_i|_1 x the widest box, the |A_i|_1 from the rows R) and the tolerance."""
    amax = R[BY_CABLES_OWN, 0]
    for i in range(1, R.shape[1]):
        amax = ca.fmax(amax, R[BY_CABLES_OWN, i])
    return ca.vertcat(_scale(c, T_min, T_max), rel_tol * amax * _widest(T_min, T_max), rel_tol)


def by_cables_groups(order: tuple[int, ...], m: int) -> list[tuple[int, list[tuple[int, ...]]]]:
    """For each free cable order[k] (k < r, in order): the cable and its supports, each the cables whose rows
    by_cables_step reads: the cable, an (m-1)-subset S of the cables after it in the order, then the other n - m
    cables from the end of the order (the remaining ones' terms are summed from the end; a fixed one adds zeros)."""
    n = len(order)
    out = []
    for k in range(n - m):
        cable = order[k]
        group = []
        for S in combinations(sorted(order[k + 1:]), m - 1):
            group.append((cable, *S, *[j for j in reversed(order) if j != cable and j not in S]))
        out.append((cable, group))
    return out


def _cross(rows: list[ca.SX], m: int, at: int) -> list[ca.SX]:
    """n_S, the generalized cross product of the m - 1 columns A_S held in the rows from entry `at` on (the minors
    _Minors makes of A^T, as the cocircuits from A have them)."""
    return _cross_of(_Minors(ca.horzcat(*[row[at:] for row in rows]).T), tuple(range(m - 1)), m)


def _n_dot(n_S: list[ca.SX], x) -> ca.SX:
    m = len(n_S)
    return sum((n_S[t] * x[t] for t in range(1, m)), n_S[0] * x[0])


def by_cables_step(m: int, n: int, name: str = "by_cables_step") -> ca.Function:
    """One support of distribute_by_cables' free cable: (the rows of the cable, of S (m - 1 cables) and of the
    n - m others, as by_cables_groups orders them; [scale, floor, rel_tol]; W, the wrench sum_j A_j d_j of the
    cables fixed so far; [lo, hi, w_lo, w_hi] so far) -> the cable's interval intersected with the support's strip,
    and for each end the width of the strip that set it.

    With n_S the generalized cross product of A_S and y_i = n_S . A_i, the strip is y_k d_k in
    [-F_S - hi_S, -F_S - lo_S], F_S = sum y_j d_j over the fixed cables = n_S . W, lo_S, hi_S the sums of
    min/max(y_i d_min_i, y_i d_max_i) over the remaining ones (a fixed cable's row holds d_min = d_max = 0: its
    terms are exact zeros). Void where y is zero to round-off (the spread below floor x prod_{s in S} |A_s|_1) or
    the strip is wider than scale / rel_tol in d_k."""
    rows = [ca.SX.sym(f"row{t}", BY_CABLES_ROW + m) for t in range(n)]
    bounds, W, acc = ca.SX.sym("bounds", 3), ca.SX.sym("W", m), ca.SX.sym("acc", 4)
    scale, floor_base, rel_tol = bounds[0], bounds[1], bounds[2]
    own, S_rows, others = rows[0], rows[1:m], rows[m:]
    n_S = _cross(S_rows, m, BY_CABLES_ROW)
    lo_S, hi_S = ca.SX(0.0), ca.SX(0.0)
    for row in others:
        y = _n_dot(n_S, row[BY_CABLES_ROW:])
        u, v = y * row[0], y * row[1]
        lo_S, hi_S = lo_S + ca.fmin(u, v), hi_S + ca.fmax(u, v)
    size = ca.SX(1.0)
    for row in S_rows:
        size = size * row[BY_CABLES_OWN]
    out = ca.vertcat(*_strip((acc[0], acc[1], acc[2], acc[3]), _n_dot(n_S, own[BY_CABLES_ROW:]), lo_S, hi_S,
                             _n_dot(n_S, W), size, scale, floor_base, rel_tol))
    names = [f"row{t}" for t in range(n)] + ["bounds", "W", "acc"]
    return ca.Function(name, [*rows, bounds, W, acc], [out], names, ["acc_next"])


def _strip(acc: tuple[ca.SX, ca.SX, ca.SX, ca.SX], beta: ca.SX, lo_S: ca.SX, hi_S: ca.SX, F_S: ca.SX, size: ca.SX,
           scale: ca.SX, floor_base: ca.SX, rel_tol: float | ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """The free cable's [lo, hi] and the widths of the strips that set its ends (acc), cut by one support's strip
    beta d_k in [-F_S - hi_S, -F_S - lo_S]; void where y is zero to round-off (the spread below floor_base x size)
    or the strip is wider than scale / rel_tol in d_k."""
    spread = hi_S - lo_S
    relevant = ca.logic_and(spread >= floor_base * size, ca.fabs(beta) * scale > rel_tol * spread)
    bs = ca.if_else(relevant, beta, 1.0)
    u, v = (-F_S - hi_S) / bs, (-F_S - lo_S) / bs
    lo_C = ca.if_else(relevant, ca.fmin(u, v), -BIG)
    hi_C = ca.if_else(relevant, ca.fmax(u, v), BIG)
    w = v - u  # the strip's width in d_k (either sign of bs)
    lo, hi, w_lo, w_hi = acc
    return ca.fmax(lo, lo_C), ca.fmin(hi, hi_C), ca.if_else(lo_C > lo, w, w_lo), ca.if_else(hi_C < hi, w, w_hi)


def _fix(lo: ca.SX, hi: ca.SX, w_lo: ca.SX, w_hi: ca.SX, inset: float) -> ca.SX:
    """A free cable's d_k from its interval (by_cables_choose says why this point)."""
    lo, hi = clamp_big(lo), clamp_big(hi)
    d_k = ca.if_else(lo <= hi, ca.fmin(ca.fmax(0.0, lo), hi), ca.if_else(ca.fabs(w_lo) <= ca.fabs(w_hi), lo, hi))
    return _inset_past(d_k, lo, hi, ca.SX(0.0), inset)  # as in distribute, the goal 0


def by_cables_choose(m: int, inset: float, name: str = "by_cables_choose") -> ca.Function:
    """A free cable fixed from its interval (by_cables_step over its supports; the own box where none cut it):
    (its row, [lo, hi, w_lo, w_hi], W) -> (the first BY_CABLES_OWN entries of its row, [0, 0, d_k]; W + A_k d_k).

    d_k is the point of the interval nearest 0 (a line tension inside the box is delivered as it is), or where
    round-off has emptied an interval pinned to a point, the end set by the narrower strip: a strip's ends carry
    round-off over |y_k|, its width is spread / |y_k|, and a wide strip's end, taken instead, would pass an error
    amplified by y_j / y_k (a cable nearly in the span of A_S) to the next cables. Then moved past the nearer end
    by `inset` (_inset_past, the goal 0)."""
    row, acc, W = ca.SX.sym("row", BY_CABLES_ROW + m), ca.SX.sym("acc", 4), ca.SX.sym("W", m)
    d_k = _fix(acc[0], acc[1], acc[2], acc[3], inset)
    return ca.Function(name, [row, acc, W], [ca.vertcat(ca.SX(0.0), ca.SX(0.0), d_k), W + row[BY_CABLES_ROW:] * d_k],
                       ["row", "acc", "W"], ["fixed", "W_next"])


def by_cables_end(c: ca.SX, A: ca.SX, T_min: ca.SX, T_max: ca.SX, R: ca.SX, bounds: ca.SX, W: ca.SX,
                  order: tuple[int, ...], det_tol: float, ok_tol: float | ca.SX) -> tuple[ca.SX, ca.SX]:
    """(T, ok) of distribute_by_cables from the free cables' d (row 2 of R) and W = sum_free A_j d_j, the basic
    cables by Cramer's rule: for S = B minus b, n_S is orthogonal to the other basic columns, so
    d_b = -n_S . W / y_{S,b}."""
    m, n = A.shape
    free = order[:n - m]
    minors = _Minors(A.T)  # rows of A.T are cables
    d = [ca.SX(0.0)] * n
    all_zero = ca.SX(1.0)
    for j in free:
        d[j] = R[2, j]
        all_zero = ca.logic_and(all_zero, d[j] == 0.0)
    return _basic_cables(c, A, T_min, T_max, d, order, lambda S, i: _n_dot(_cross_of(minors, S, m), A[:, i]),
                         lambda S: _n_dot(_cross_of(minors, S, m), W), all_zero, det_tol, ok_tol, bounds[0])


def _basic_cables(c: ca.SX, A: ca.SX, T_min: ca.SX, T_max: ca.SX, d: list[ca.SX], order: tuple[int, ...],
                  y_of, F_of, all_zero: ca.SX, det_tol: float, ok_tol: float | ca.SX,
                  scale: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(T, ok) of distribute_by_cables from the free cables' d: each basic cable b by Cramer's rule with S = B
    minus b (n_S is orthogonal to the other basic columns), d_b = -F_S / y_{S,b}; y_of(S, i) and F_of(S) as the
    caller has them. ok: T's clip moved it by at most ok_tol x scale, and |det A_B| is not below
    det_tol x prod_b |A_b|_2 (checked on the m Cramer denominators) unless every free d is exactly 0."""
    m, n = A.shape
    basic = order[n - m:]
    conditioned = ca.SX(1.0)
    size2 = ca.SX(1.0)
    for b in basic:
        size2 = size2 * sum((A[t, b] * A[t, b] for t in range(1, m)), A[0, b] * A[0, b])
    d = list(d)
    for b in basic:
        S = tuple(sorted(j for j in basic if j != b))
        den = y_of(S, b)
        conditioned = ca.logic_and(conditioned, den * den >= det_tol * det_tol * size2)
        d[b] = -F_of(S) / ca.if_else(den != 0.0, den, 1.0)
    T, violation = _into_box(ca.vertcat(*[c[i] + d[i] for i in range(n)]), T_min, T_max)
    return T, ca.logic_and(violation <= ok_tol * scale, ca.logic_or(conditioned, all_zero))


def _by_cables_shared(c: ca.SX, A: ca.SX, T_min: ca.SX, T_max: ca.SX, order: tuple[int, ...],
                      rel_tol: float | ca.SX, inset: float, det_tol: float,
                      ok_tol: float | ca.SX | None) -> tuple[ca.SX, ca.SX]:
    """distribute_by_cables in straight-line code for m > 3 (loops_from_A): each y_{S,i} and min / max term built
    once and the sums over the remaining cables as suffix sums shared between the free cables' steps, the minors
    of n_S memoised; the same strips, F_S summed as y_j d_j."""
    m, n = A.shape
    r = n - m
    free = order[:r]
    minors = _Minors(A.T)  # rows of A.T are cables
    d_min, d_max = T_min - c, T_max - c
    scale = _scale(c, T_min, T_max)
    col1 = _col1(A)
    amax = col1[0]
    for v in col1[1:]:
        amax = ca.fmax(amax, v)
    floor_base = rel_tol * amax * _widest(T_min, T_max)

    n_memo: dict[tuple[int, ...], list[ca.SX]] = {}
    y_memo: dict[tuple[tuple[int, ...], int], ca.SX] = {}
    term_memo: dict[tuple[tuple[int, ...], int], tuple[ca.SX, ca.SX]] = {}
    suffix_memo: dict[tuple[tuple[int, ...], int], tuple[ca.SX, ca.SX]] = {}

    def n_of(S: tuple[int, ...]) -> list[ca.SX]:
        if S not in n_memo:
            n_memo[S] = _cross_of(minors, S, m)
        return n_memo[S]

    def y_of(S: tuple[int, ...], i: int) -> ca.SX:
        if (S, i) not in y_memo:
            n_S = n_of(S)
            y_memo[(S, i)] = sum((n_S[t] * A[t, i] for t in range(1, m)), n_S[0] * A[0, i])
        return y_memo[(S, i)]

    def suffix(S: tuple[int, ...], p: int) -> tuple[ca.SX, ca.SX]:
        """(lo_S, hi_S) over the cables order[p:] outside S, summed from the end of the order."""
        if p >= n:
            return ca.SX(0.0), ca.SX(0.0)
        if (S, p) not in suffix_memo:
            lo, hi = suffix(S, p + 1)
            i = order[p]
            if i not in S:
                if (S, i) not in term_memo:
                    y = y_of(S, i)
                    u, v = y * d_min[i], y * d_max[i]
                    term_memo[(S, i)] = (ca.fmin(u, v), ca.fmax(u, v))
                t_lo, t_hi = term_memo[(S, i)]
                lo, hi = lo + t_lo, hi + t_hi  # SX drops the leading 0 +
            suffix_memo[(S, p)] = (lo, hi)
        return suffix_memo[(S, p)]

    def size_of(S: tuple[int, ...]) -> ca.SX:
        acc = ca.SX(1.0)
        for s in S:
            acc = acc * col1[s]
        return acc

    F: dict[tuple[int, ...], ca.SX] = {}
    d = [ca.SX(0.0)] * n
    all_zero = ca.SX(1.0)
    for k in range(r):
        cable = free[k]
        # The interval, and for each end the width of the strip that set it (0 for the own box, whose
        # ends are exact). Where the greedy has pinned this cable (an earlier choice at the end of its
        # interval puts the rest on a vertex) several strips meet at one point, and round-off can empty
        # the interval; a narrow strip's end is then the accurate one (a strip's ends carry round-off
        # over |y_k|, its width is spread / |y_k|), and a wide strip's end, taken instead, would pass an
        # error amplified by y_j / y_k (a cable nearly in the span of A_S) to the next cables.
        acc = (d_min[cable], d_max[cable], ca.SX(0.0), ca.SX(0.0))
        for S in combinations(sorted(order[k + 1:]), m - 1):
            lo_S, hi_S = suffix(S, k + 1)
            acc = _strip(acc, y_of(S, cable), lo_S, hi_S, F.get(S, ca.SX(0.0)), size_of(S), scale, floor_base,
                         rel_tol)
        d_k = _fix(*acc, inset)
        d[cable] = d_k
        all_zero = ca.logic_and(all_zero, d_k == 0.0)
        for S in combinations(sorted(order[min(k + 2, r):]), m - 1):
            F[S] = F.get(S, ca.SX(0.0)) + y_of(S, cable) * d_k
    return _basic_cables(c, A, T_min, T_max, d, order, y_of, lambda S: F.get(S, ca.SX(0.0)), all_zero, det_tol,
                         rel_tol if ok_tol is None else ok_tol, scale)
