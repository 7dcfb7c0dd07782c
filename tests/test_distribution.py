"""modeling/distribution.py against scipy's HiGHS LP, on random states of every shipped robot.

The LP is the reference for both questions the step asks: is there a tension in the box that delivers
the wrench (max t with T_min + t <= T <= T_max - t, A T = A c: feasible iff t > 0), and what is gamma's
exact interval (min / max gamma with A T - gamma A b = A a, T in the box). States within 1e-9 (relative)
of the feasibility boundary are ties: counted and skipped, since there the answer is round-off.
distribute_by_cables (cocircuits from A, basic cables by Cramer's rule) is checked on the same states,
its order fixed by cable_order at the start pose as a build would.
Run with -s to see the figures.
"""
from __future__ import annotations

import zlib
from functools import cache

import casadi as ca
import numpy as np
import pytest
from conftest import ALL_ROBOTS
from scipy.optimize import linprog

from pvfc.modeling import distribution as ds
from pvfc.modeling import tension as tn
from pvfc.modeling.robot import robot_model
from pvfc.modeling.spec import load_spec
from pvfc.modeling.start import start_configuration

TIE = 1e-9  # relative margin below which feasibility is a tie
REL = 1e-9  # required agreement with the LP
LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
STATES = 150


@cache
def blocks(m: int, n: int) -> ca.Function:
    """The building blocks on a numeric A, as the controller will chain them."""
    A = ca.SX.sym("A", m, n)
    a, b, c, lo, hi, tgt = (ca.SX.sym(s, n) for s in ("a", "b", "c", "lo", "hi", "tgt"))
    A_pinv, _ = tn.pseudo_inverse(A)
    N = ds.null_basis(A, A_pinv)
    g_lo, g_hi = ds.gamma_interval(a, b, N, lo, hi, A=A)
    g_lo_N, g_hi_N = ds.gamma_interval(a, b, N, lo, hi)
    T, ok = ds.distribute(c, N, lo, hi)
    T_t, ok_t = ds.distribute(c, N, lo, hi, target=tgt)
    T_i, ok_i = ds.distribute(c, N, lo, hi, inset=0.5)
    return ca.Function("blocks", [A, a, b, c, lo, hi, tgt],
                       [N, g_lo, g_hi, g_lo_N, g_hi_N, T, ok, T_t, ok_t, T_i, ok_i])


@cache
def cable_blocks(m: int, n: int, order: tuple[int, ...]) -> ca.Function:
    """distribute_by_cables for one build-time order, without and with inset."""
    A = ca.SX.sym("A", m, n)
    c, lo, hi = (ca.SX.sym(s, n) for s in ("c", "lo", "hi"))
    T, ok = ds.distribute_by_cables(c, A, lo, hi, order)
    T_i, ok_i = ds.distribute_by_cables(c, A, lo, hi, order, inset=0.5)
    return ca.Function("cables", [A, c, lo, hi], [T, ok, T_i, ok_i])


def evaluate_cables(A, order, c, lo, hi):
    m, n = A.shape
    T, ok, T_i, ok_i = cable_blocks(m, n, tuple(order))(A, c, lo, hi)
    return np.array(T).ravel(), bool(ok), np.array(T_i).ravel(), bool(ok_i)


def evaluate(A, a, b, c, lo, hi, tgt=None):
    m, n = A.shape
    out = blocks(m, n)(A, a, b, c, lo, hi, (lo + hi) / 2 if tgt is None else tgt)
    N = np.array(out[0])
    g = [float(v) for v in out[1:5]]
    return dict(N=N, gamma=(g[0], g[1]), gamma_N=(g[2], g[3]), T=np.array(out[5]).ravel(), ok=bool(out[6]),
                T_t=np.array(out[7]).ravel(), ok_t=bool(out[8]), T_i=np.array(out[9]).ravel(), ok_i=bool(out[10]))


@cache
def robot(name: str):
    spec = load_spec(name)
    model = robot_model(spec)
    return spec, ca.Function("A", [model.q], [model.A]), start_configuration(spec)


def lp_margin(A, w, lo, hi) -> float:
    """max t with A T = w, lo + t <= T <= hi - t (t > 0: a tension strictly inside exists)."""
    m, n = A.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    eye = np.eye(n)
    A_ub = np.block([[-eye, np.ones((n, 1))], [eye, np.ones((n, 1))]])
    b_ub = np.concatenate([-lo, hi])
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=np.hstack([A, np.zeros((m, 1))]), b_eq=w,
                  bounds=[(None, None)] * (n + 1), method="highs", options=LP_OPTIONS)
    assert res.status == 0, res.message
    return float(res.x[-1])


def lp_line_margin(A, a, b, lo, hi) -> float:
    """The same margin over the whole line: max t with A T - gamma A b = A a."""
    m, n = A.shape
    cost = np.zeros(n + 2)
    cost[-1] = -1.0
    eye = np.eye(n)
    A_ub = np.block([[-eye, np.zeros((n, 1)), np.ones((n, 1))], [eye, np.zeros((n, 1)), np.ones((n, 1))]])
    b_ub = np.concatenate([-lo, hi])
    A_eq = np.hstack([A, -(A @ b)[:, None], np.zeros((m, 1))])
    # gamma is bounded so that the LP stays bounded when b = 0 (any gamma then does)
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=A @ a,
                  bounds=[(None, None)] * n + [(-1e6, 1e6), (None, None)], method="highs", options=LP_OPTIONS)
    assert res.status == 0, res.message
    return float(res.x[-1])


def lp_gamma(A, a, b, lo, hi) -> tuple[float, float]:
    """(min gamma, max gamma) over the whole null space; (BIG, -BIG) when empty, +-BIG when unbounded."""
    m, n = A.shape
    A_eq = np.hstack([A, -(A @ b)[:, None]])
    bounds = [(lo[i], hi[i]) for i in range(n)] + [(None, None)]
    ends = []
    for sign in (1.0, -1.0):
        cost = np.zeros(n + 1)
        cost[-1] = sign
        res = linprog(cost, A_eq=A_eq, b_eq=A @ a, bounds=bounds, method="highs", options=LP_OPTIONS)
        if res.status == 2:
            return ds.BIG, -ds.BIG
        if res.status == 3:
            ends.append(-sign * ds.BIG)
            continue
        assert res.status == 0, res.message
        ends.append(float(res.x[-1]))
    return ends[0], ends[1]


def scale_of(lo, hi, c) -> float:
    return float(max(np.abs(lo).max(), np.abs(hi).max(), np.abs(c).max()))


class Tally:
    def __init__(self) -> None:
        self.tried = self.ties = self.feasible_lp = self.feasible_step = 0
        self.gamma_tried = self.gamma_ties = self.gamma_empty = 0
        self.gamma_diff = self.gamma_diff_N = self.wrench_err = 0.0
        self.outside = self.outside_feasible = self.inside_exact = 0
        self.cables_tried = self.cables_feasible = self.cables_inside_exact = 0
        self.cables_wrench_err, self.cables_ratio = 0.0, 1.0

    def __str__(self) -> str:
        return (f"states {self.tried}, ties skipped {self.ties}, feasible by LP {self.feasible_lp}, by distribute "
                f"{self.feasible_step}; c outside the box {self.outside} (of which feasible {self.outside_feasible}); "
                f"c inside and returned bit for bit {self.inside_exact}; largest |A T - A c| / (|A| S) "
                f"{self.wrench_err:.2e}; gamma: {self.gamma_tried} lines, ties {self.gamma_ties}, empty "
                f"{self.gamma_empty}, largest relative difference to the LP {self.gamma_diff:.2e} (cocircuits "
                f"from N: {self.gamma_diff_N:.2e})"
                + (f"; by cables: {self.cables_tried} states, feasible {self.cables_feasible}, c inside bit for bit "
                   f"{self.cables_inside_exact}, largest |A T - A c| / (|A| S) {self.cables_wrench_err:.2e}, smallest "
                   f"|det A_B| / prod |A_b| {self.cables_ratio:.3f}" if self.cables_tried else ""))


def check_state(tally: Tally, A, a, b, c, lo, hi, order=None) -> None:
    """One state: distribute's verdict and tension, and gamma's interval, against the LP; with an order,
    distribute_by_cables's too."""
    out = evaluate(A, a, b, c, lo, hi)
    cab = None if order is None else evaluate_cables(A, order, c, lo, hi)
    S = scale_of(lo, hi, c)
    tally.tried += 1
    inside = bool(np.all(lo <= c) and np.all(c <= hi))
    if inside:
        assert np.array_equal(out["T"], c) and out["ok"], (out["T"] - c, out["ok"])
        assert np.array_equal(out["T_i"], c) and out["ok_i"]
        tally.inside_exact += 1
        if cab is not None:
            assert np.array_equal(cab[0], c) and cab[1] and np.array_equal(cab[2], c) and cab[3], cab
            tally.cables_inside_exact += 1
    margin = lp_margin(A, A @ c, lo, hi)
    if abs(margin) < TIE * S:
        tally.ties += 1
    else:
        feasible = margin > 0
        tally.feasible_lp += feasible
        tally.feasible_step += out["ok"]
        if not inside:
            tally.outside += 1
            tally.outside_feasible += feasible
        assert out["ok"] == feasible, (f"LP margin {margin:.3e} (scale {S:.3g}), distribute says {out['ok']}", tally)
        T = out["T"]
        assert np.all(lo <= T) and np.all(T <= hi)
        if feasible:
            err = np.abs(A @ T - A @ c).max() / (np.abs(A).sum(axis=1).max() * S)
            tally.wrench_err = max(tally.wrench_err, err)
            assert err <= REL, (err, tally)
            # a target or an inset moves the choice, not the verdict
            for key in ("T_t", "T_i"):
                assert np.abs(A @ out[key] - A @ c).max() <= REL * np.abs(A).sum(axis=1).max() * S, key
            assert out["ok_t"] and out["ok_i"]
        else:
            assert not out["ok_t"] and not out["ok_i"]
        if cab is not None:
            check_cables(tally, A, order, c, lo, hi, feasible, S, cab)
    # gamma's interval over the whole null space
    S_a = scale_of(lo, hi, a)
    tally.gamma_tried += 1
    if abs(lp_line_margin(A, a, b, lo, hi)) < TIE * S_a:
        tally.gamma_ties += 1
        return
    ref = lp_gamma(A, a, b, lo, hi)
    if ref[0] > ref[1]:
        tally.gamma_empty += 1
    for key, attr in (("gamma", "gamma_diff"), ("gamma_N", "gamma_diff_N")):
        got = out[key]
        if ref[0] > ref[1]:
            assert got[0] > got[1], (key, got, ref)
            continue
        unit = max(abs(ref[0]), abs(ref[1]), S_a / max(np.abs(b).max(), 1e-300))
        unit = min(unit, ds.BIG)
        diff = max(abs(got[0] - ref[0]), abs(got[1] - ref[1])) / unit
        setattr(tally, attr, max(getattr(tally, attr), diff))
        assert diff <= REL, (key, got, ref, diff, str(tally))


def check_cables(tally: Tally, A, order, c, lo, hi, feasible: bool, S: float, cab) -> None:
    """distribute_by_cables on a state the LP has decided (no tie): the same verdict, T in the box, A T = A c."""
    ratio = ds.basic_ratio(A, order)
    tally.cables_tried += 1
    tally.cables_feasible += cab[1]
    tally.cables_ratio = min(tally.cables_ratio, ratio)
    assert ratio >= ds.DET_TOL, ratio  # the states stay where B is well conditioned
    for T, ok in (cab[:2], cab[2:]):
        assert ok == feasible, (f"by cables says {ok}, the LP {feasible}", str(tally))
        assert np.all(lo <= T) and np.all(T <= hi)
        if feasible:
            err = np.abs(A @ T - A @ c).max() / (np.abs(A).sum(axis=1).max() * S)
            tally.cables_wrench_err = max(tally.cables_wrench_err, err)
            assert err <= REL, (err, str(tally))


def random_box(rng, n, spec_box):
    if rng.random() < 0.3:
        return spec_box
    scale = 10.0 ** rng.uniform(-1, 3)
    lo = rng.uniform(0.0, 2.0, n) * scale
    return lo, lo + rng.uniform(0.2, 5.0, n) * scale


def random_wrench_state(rng, A, lo, hi):
    """a, b from a wrench that some tension near the box delivers: inside, on the edge or beyond."""
    m, n = A.shape
    T0, half = (lo + hi) / 2, (hi - lo) / 2
    reach = rng.choice([0.5, 0.9, 1.0, 1.2, 1.6, 3.0])
    T_star = T0 + half * rng.uniform(-reach, reach, n)
    if rng.random() < 0.3:  # a corner-ish tension: several cables at a limit
        T_star = T0 + half * np.sign(rng.normal(size=n)) * reach
    A_pinv = np.linalg.pinv(A)
    a = T0 + A_pinv @ (A @ T_star - A @ T0)
    tau_R = np.zeros(m) if rng.random() < 0.05 else A @ (half * rng.normal(size=n))
    b = A_pinv @ tau_R
    return a, b


def run_states(rng, A_of, tally: Tally, count: int, spec_box, order_of=None) -> None:
    """`order_of(A)`: distribute_by_cables's build-time order for this state (None: not checked)."""
    for _ in range(count):
        A = A_of()
        m, n = A.shape
        lo, hi = random_box(rng, n, spec_box)
        a, b = random_wrench_state(rng, A, lo, hi)
        g = rng.choice([0.0, rng.uniform(-2.0, 2.0)])
        c = a + g * b
        if rng.random() < 0.15:  # a tension inside the box, some entries exactly at a limit
            c = rng.uniform(lo, hi)
            at = rng.random(n) < 0.2
            c[at] = np.where(rng.random(at.sum()) < 0.5, lo[at], hi[at])
        check_state(tally, A, a, b, c, lo, hi, None if order_of is None else order_of(A))


@pytest.mark.parametrize("name", ALL_ROBOTS)
def test_against_lp(name):
    spec, A_fun, q0 = robot(name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    spec_box = (np.array(spec.T_min, dtype=float), np.array(spec.T_max, dtype=float))
    tally = Tally()
    order = ds.cable_order(np.array(A_fun(q0)))[0]
    run_states(rng, lambda: np.array(A_fun(q0 + 0.05 * rng.normal(size=q0.size))), tally, STATES, spec_box,
               lambda A: order)
    print(f"\n{name} (cable order {order}): {tally}")
    assert tally.feasible_lp == tally.feasible_step == tally.cables_feasible
    assert tally.outside_feasible > 10 and tally.feasible_lp < tally.tried - tally.ties, str(tally)


def degenerate_A(rng, kind: str, m: int, n: int) -> np.ndarray:
    A = rng.normal(size=(m, n))
    if kind == "fixed cable":  # the last cable alone acts on the last row: no null-space component
        A[-1, :] = 0.0
        A[:, -1] = 0.0
        A[-1, -1] = rng.uniform(0.5, 2.0)
    elif kind == "duplicated":
        A[:, 1] = A[:, 0]
    elif kind == "opposed":  # an antagonistic pair
        A[:, 1] = -A[:, 0]
    elif kind == "slack":  # a cable with no moment arm: e_i is in the null space
        A[:, 2] = 0.0
    return A


@pytest.mark.parametrize("kind", ["fixed cable", "duplicated", "opposed", "slack"])
# the larger A (CasADi's cost grows with m and n) in the full suite; every kind keeps a fast case
@pytest.mark.parametrize("m,n", [(2, 6), pytest.param(3, 8, marks=pytest.mark.slow), (2, 4),
                                 pytest.param(6, 8, marks=pytest.mark.slow)])
def test_degenerate_against_lp(kind, m, n):
    rng = np.random.default_rng(zlib.crc32(f"{kind} {m} {n}".encode()))
    tally = Tally()
    # distribute_by_cables with the order cable_order picks at each state's own A
    run_states(rng, lambda: degenerate_A(rng, kind, m, n), tally, 60, (np.zeros(n), np.full(n, 5.0)),
               lambda A: ds.cable_order(A)[0])
    print(f"\n{kind} {m}x{n}: {tally}")
    assert tally.feasible_lp == tally.feasible_step == tally.cables_feasible
    A = degenerate_A(rng, kind, m, n)
    N = evaluate(A, *(np.zeros(n),) * 3, np.zeros(n), np.ones(n))["N"]
    # A^+ = A^T (A A^T)^-1 (tension.py) carries cond(A)^2
    tol = 1e-14 * np.linalg.cond(A) ** 2
    assert np.abs(A @ N).max() < tol and np.abs(N.T @ N - np.eye(n - m)).max() < tol
    if kind == "fixed cable":
        assert np.abs(N[-1]).max() < tol


def test_null_basis_ties():
    """Exactly tied pivots (a symmetric A) still give an orthonormal basis of null(A)."""
    A = np.array([[1.0, -1.0, 1.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0, -1.0, -1.0]])
    N = evaluate(A, *(np.zeros(6),) * 3, np.zeros(6), np.ones(6))["N"]
    assert np.abs(A @ N).max() < 1e-14 and np.abs(N.T @ N - np.eye(4)).max() < 1e-14


@cache
def path_blocks(m: int, n: int, order: tuple[int, ...] | None, inset: float) -> ca.Function:
    A, c, lo, hi = ca.SX.sym("A", m, n), ca.SX.sym("c", n), ca.SX.sym("lo", n), ca.SX.sym("hi", n)
    N = ds.null_basis(A, tn.pseudo_inverse(A)[0], order=order)
    T, ok = ds.distribute(c, N, lo, hi, inset=inset)
    return ca.Function("path", [A, c, lo, hi], [T, ok, N])


@pytest.mark.parametrize("name", [pytest.param(r, marks=pytest.mark.slow) if r in ("arm3c8", "spatial8") else r
                                  for r in ALL_ROBOTS])  # both methods keep a fast robot: seed, planar4
def test_continuity_along_a_path(name):
    """Along a smooth path of q, c = T* + (I - A^+ A) v with T* fixed inside the box and v fixed: c moves
    smoothly, leaves the box, and a tension (T*) always exists. Every sample must deliver A c from
    inside the box; the largest step of T is reported against that of c, for the default (pivoted basis,
    no inset), for a basis with the pivots fixed at the start pose plus inset 0.5, and for
    distribute_by_cables with cable_order's order at the start pose, without and with inset 0.5 (with
    the smallest |det A_B| / prod |A_b| met on the path)."""
    spec, A_fun, q0 = robot(name)
    rng = np.random.default_rng(7)
    lo, hi = np.array(spec.T_min, dtype=float), np.array(spec.T_max, dtype=float)
    n = lo.size
    m = A_fun.size1_out(0)
    T0, half = (lo + hi) / 2, (hi - lo) / 2
    T_star = T0 + half * np.sign(rng.normal(size=n)) * 0.9
    freq, phase = rng.uniform(0.5, 2.0, (3, q0.size)), rng.uniform(0, 2 * np.pi, (3, q0.size))
    order = ds.pivot_order(np.array(A_fun(q0)))[0]
    corder = ds.cable_order(np.array(A_fun(q0)))[0]
    cables = {key: (lambda A, c, lo, hi, i=i: evaluate_cables(A, corder, c, lo, hi)[2 * i:2 * i + 2] + (None,))
              for i, key in enumerate(("by cables", "by cables + inset 0.5"))}
    ratio = 1.0
    lines = []
    for v_scale in (0.5, 2.0):
        v = rng.normal(size=n) * half.max() * v_scale
        variants = {"default": path_blocks(m, n, None, 0.0), "fixed pivots + inset 0.5": path_blocks(m, n, order, 0.5),
                    **cables}
        worst = {key: 0.0 for key in variants}
        worst_c, outside, prev = 0.0, 0, None
        for s in np.linspace(0.0, 1.0, 2000):
            q = q0 + 0.05 * np.sin(2 * np.pi * freq * s + phase).sum(axis=0)
            A = np.array(A_fun(q))
            ratio = min(ratio, ds.basic_ratio(A, corder))
            c = T_star + (np.eye(n) - np.linalg.pinv(A) @ A) @ v
            outside += not (np.all(lo <= c) and np.all(c <= hi))
            Ts = {}
            for key, f in variants.items():
                T, ok, _ = f(A, c, lo, hi)
                T = np.array(T).ravel()
                assert bool(ok) and np.abs(A @ T - A @ c).max() <= REL * np.abs(A).sum(axis=1).max() * hi.max()
                Ts[key] = T
            if prev is not None:
                worst_c = max(worst_c, np.abs(c - prev[0]).max())
                for key in variants:
                    worst[key] = max(worst[key], np.abs(Ts[key] - prev[1][key]).max())
            prev = (c, Ts)
        lines.append(f"|v| {v_scale} x half width, c outside at {outside} of 2000: largest step of c {worst_c:.3g} N, "
                     + ", ".join(f"of T ({key}) {w:.3g} N" for key, w in worst.items()))
    print(f"\n{name} (box width {float((hi - lo).max()):.3g} N, pivots fixed at {order}, cable order {corder}, "
          f"smallest |det A_B| / prod |A_b| {ratio:.3f}):\n  " + "\n  ".join(lines))


def test_operation_counts():
    """CasADi instructions of each block for the shipped robots' sizes (inputs as free symbols)."""
    rows = []
    for name in ALL_ROBOTS:
        spec, A_fun, q0 = robot(name)
        m, n = A_fun.size1_out(0), A_fun.size2_out(0)
        A, A_pinv = ca.SX.sym("A", m, n), ca.SX.sym("Ap", n, m)
        N = ca.SX.sym("N", n, n - m)
        a, b, c, lo, hi = (ca.SX.sym(s, n) for s in ("a", "b", "c", "lo", "hi"))
        counts = (
            ca.Function("nb", [A, A_pinv], [ds.null_basis(A, A_pinv)]).n_instructions(),
            ca.Function("gi", [a, b, N, lo, hi, A], [ca.vertcat(*ds.gamma_interval(a, b, N, lo, hi, A=A))],
                        {"allow_free": True}).n_instructions(),
            ca.Function("di", [c, N, lo, hi], [ca.vertcat(*ds.distribute(c, N, lo, hi))]).n_instructions(),
            ca.Function("dc", [c, A, lo, hi], [ca.vertcat(*ds.distribute_by_cables(
                c, A, lo, hi, ds.cable_order(np.array(A_fun(q0)))[0]))]).n_instructions(),
        )
        rows.append((name, n, m, *counts))
        assert max(counts) < 20000
    print("\nrobot n m null_basis gamma_interval distribute distribute_by_cables")
    for row in rows:
        print(" ".join(str(v) for v in row))


@pytest.mark.parametrize("m,n", [(2, 6), (3, 8), (2, 4)])
def test_cables_singular_basis(m, n):
    """Where det A_B -> 0 distribute_by_cables returns ok = 0 (a caller falls back to distribute), though the
    LP finds a tension; a c inside the box is still returned bit for bit with ok = 1."""
    rng = np.random.default_rng(zlib.crc32(f"singular {m} {n}".encode()))
    lo, hi = np.zeros(n), np.full(n, 5.0)
    order = tuple(range(n))
    B = list(order[n - m:])
    refused = feasible = 0
    for shrink in (0.0, 1e-12, 1e-9):
        for _ in range(20):
            A = rng.normal(size=(m, n))
            # the last basic column in the span of the other basic ones, up to `shrink`
            A[:, B[-1]] = A[:, B[:-1]] @ rng.normal(size=m - 1) + shrink * rng.normal(size=m)
            assert ds.basic_ratio(A, order) < ds.DET_TOL
            a, _ = random_wrench_state(rng, A, lo, hi)
            margin = lp_margin(A, A @ a, lo, hi)
            T, ok, T_i, ok_i = evaluate_cables(A, order, a, lo, hi)
            inside = bool(np.all(lo <= a) and np.all(a <= hi))
            if inside:
                assert ok and ok_i and np.array_equal(T, a) and np.array_equal(T_i, a)
                continue
            assert not ok and not ok_i, (shrink, margin)
            refused += 1
            feasible += margin > TIE * scale_of(lo, hi, a)
    c = rng.uniform(lo, hi)
    assert evaluate_cables(A, order, c, lo, hi)[1]
    print(f"\n{m}x{n}: singular basis refused {refused} (LP feasible {feasible})")
    assert feasible > 0


def test_cable_order():
    """cable_order puts the best conditioned m columns last; a bad order is refused."""
    A = np.array([[1.0, 1.0, 0.0, 0.0, 2.0], [0.0, 1e-3, 1.0, 0.0, 0.0]])
    order, ratio = ds.cable_order(A)
    assert order[-2:] in ((0, 2), (2, 4)) and ratio == pytest.approx(1.0)
    assert ds.basic_ratio(A, order) == pytest.approx(ratio)
    with pytest.raises(ValueError):
        ds.distribute_by_cables(ca.SX.sym("c", 5), ca.SX.sym("A", 2, 5), ca.SX.sym("l", 5), ca.SX.sym("h", 5),
                                (0, 1, 2, 3, 3))
