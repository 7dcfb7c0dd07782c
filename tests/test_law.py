"""Properties of the PVFC law and of the tension distribution, on seeded random states."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import ALL_ROBOTS, random_states

from pvfc.modeling import tension as tn
from pvfc.modeling.controller import unpack_parameters
from pvfc.modeling.pvfc_law import pvfc_terms, skew_matrices
from pvfc.modeling.variables import (
    STATUS_GAMMA_SATURATED,
    STATUS_LIMITS_VIOLATED,
    STATUS_TENSION_CLIPPED,
    parameter_size,
    parameter_slices,
)

GOOD_MASK = 4 | 8 | 16


def law_function(controller):
    spec, model = controller.spec, controller.model
    qf = ca.SX.sym("qf", spec.nf)
    p = ca.SX.sym("p", parameter_size(spec))
    par = unpack_parameters(spec, p)
    t = pvfc_terms(model, qf, par)
    G, R = skew_matrices(model, qf, par)
    Mbar = ca.diagcat(model.M, par["m_f"] * ca.DM.eye(spec.nf))
    return ca.Function("law", [model.q, model.dq, qf, p],
                       [t.tau_G, t.tau_R, t.Vbar, Mbar, G, R, model.A, t.ebar_ok])


def step(controller, q, dq, qf, p, T_hold=None):
    """One sample of the paper's law on exactly this flywheel: no energy guard, no energy books."""
    spec = controller.spec
    p = np.array(p, dtype=float)
    slices = parameter_slices(spec)
    p[slices["energy_guard"]] = 0.0
    p[slices["flywheel_update"]] = 0.0
    T_hold = np.zeros(spec.nt) if T_hold is None else T_hold
    out = controller.step(q=q, dq=dq, qf=qf, Ef=-1.0, l_prev=np.zeros(spec.nt), T_hold=T_hold, h=1e-3, p=p)
    return {k: np.array(v).ravel() for k, v in out.items()}


@pytest.fixture(scope="module")
def laws(controllers):
    return {name: law_function(c) for name, c in controllers.items()}


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_law_injects_no_energy_for_any_gamma(robot, specs, laws):
    spec, law = specs[robot], laws[robot]
    rng = np.random.default_rng(1)
    checked = 0
    for q, dq, qf, p in random_states(spec, rng, 400, speed=2.0):
        tau_G, tau_R, Vbar, Mbar, G, R, _, ok = (np.array(v) for v in law(q, dq, qf, p))
        if not ok.item():
            continue  # Ebar below the field energy: rho_f has no derivative there (status 16)
        checked += 1
        qbar = np.concatenate([dq, qf])
        np.testing.assert_allclose(G, -G.T, atol=1e-12 * max(1, np.abs(G).max()))
        np.testing.assert_allclose(R, -R.T, atol=1e-12 * max(1, np.abs(R).max()))
        np.testing.assert_allclose(G @ qbar, tau_G.ravel(), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(R @ qbar, tau_R.ravel(), rtol=1e-10, atol=1e-10)
        for gamma in (0.0, 1.0, 5.0, rng.uniform(-10, 10)):
            taubar = (tau_G + gamma * tau_R).ravel()
            scale = np.linalg.norm(qbar) * np.linalg.norm(taubar) + 1e-300
            assert abs(qbar @ taubar) <= 1e-12 * scale
    assert checked > 50


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_flywheel_field_carries_the_rest_of_ebar(robot, specs, laws):
    spec, law = specs[robot], laws[robot]
    rng = np.random.default_rng(2)
    checked = 0
    for q, dq, qf, p in random_states(spec, rng, 300):
        _, _, Vbar, Mbar, _, _, _, ok = (np.array(v) for v in law(q, dq, qf, p))
        if ok.item():
            Vbar = Vbar.ravel()
            assert 0.5 * Vbar @ Mbar @ Vbar == pytest.approx(p[2], rel=1e-12)
            checked += 1
    assert checked > 50


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_tensions_realise_the_law_torque(robot, specs, controllers, laws):
    spec, ctl, law = specs[robot], controllers[robot], laws[robot]
    gravity = ctl.model.functions()["gravity"]
    rng = np.random.default_rng(3)
    checked = 0
    for q, dq, qf, p in random_states(spec, rng, 300):
        p = p.copy()
        p[1] = 0.0  # fixed mode: T = a + gamma b, unclipped
        out = step(ctl, q, dq, qf, p)
        if int(out["status"][0]) & GOOD_MASK:
            continue
        tau_G, tau_R, _, _, _, _, A, _ = (np.array(v) for v in law(q, dq, qf, p))
        # under gravity the cables also hold the robot's weight: A T = tau_m + g(q) (g from the model, which
        # test_dynamics_parallel_sympy checks against an independent derivation)
        tau_m = (tau_G + p[0] * tau_R).ravel()[: spec.nq] + np.array(gravity(q)).ravel()
        np.testing.assert_allclose(np.array(A) @ out["T"], tau_m, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out["tau"], tau_m, rtol=1e-9, atol=1e-9)
        checked += 1
    assert checked > 50


def _T_at(ctl, q, dq, qf, p, gamma):
    """Fixed-mode T(gamma) = a + gamma b, the paper's distribution. gamma_nominal < 0 is outside its range (the
    step refuses it), so negative gammas are reached along the line through T(0) and T(1)."""
    def at(g):
        pg = p.copy()
        pg[0], pg[1] = g, 0.0
        pg[parameter_slices(ctl.spec)["tension_distribution"]] = 0.0
        return step(ctl, q, dq, qf, pg)["T"]

    if gamma >= 0.0:
        return at(gamma)
    T0 = at(0.0)
    return T0 + gamma * (at(1.0) - T0)


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_gamma_intervals(robot, specs, controllers):
    spec, ctl = specs[robot], controllers[robot]
    T_min, T_max = np.array(spec.T_min), np.array(spec.T_max)
    T0, r = (T_min + T_max) / 2, np.min(T_max - T_min) / 2
    rng = np.random.default_rng(4)
    nonempty = 0
    for q, dq, qf, p in random_states(spec, rng, 250, speed=0.5):
        p[parameter_slices(spec)["tension_distribution"]] = 0.0  # the line's intervals (the exact one: below)
        out = step(ctl, q, dq, qf, p)
        if int(out["status"][0]) & GOOD_MASK:
            continue
        lo, hi = out["gamma_min"][0], out["gamma_max"][0]
        (plo, phi), (blo, bhi) = out["gamma_paper"], out["gamma_ball"]
        if lo <= hi:
            nonempty += 1
            lo_c = lo if lo > -1e29 else min(hi, 0.0) - 50.0  # finite stand-ins for unbounded ends
            hi_c = hi if hi < 1e29 else max(lo_c, 0.0) + 50.0
            for g in np.linspace(lo_c, hi_c, 7):
                T = _T_at(ctl, q, dq, qf, p, g)
                assert np.all(T >= T_min - 1e-9) and np.all(T <= T_max + 1e-9), (g, T)
            # the box interval is exact: just outside it some cable leaves the box
            for g, side in ((lo, -1), (hi, 1)):
                if abs(g) < 1e29:
                    T = _T_at(ctl, q, dq, qf, p, g + side * 1e-6 * max(1, abs(g)))
                    assert np.any(T < T_min - 1e-12) or np.any(T > T_max + 1e-12)
        if blo <= bhi:
            # exact ball: inside it |T - T0| <= r, and the ball lies inside the box interval
            for g in np.linspace(blo, bhi, 5):
                assert np.linalg.norm(_T_at(ctl, q, dq, qf, p, g) - T0) <= r * (1 + 1e-9)
            assert lo <= blo + 1e-9 and bhi <= hi + 1e-9
            # the paper's (34) is only necessary: it contains the ball's non-negative part
            if bhi >= 0:
                assert plo <= max(blo, 0) + 1e-9 and bhi <= phi + 1e-9
    assert nonempty > 30


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_adaptive_mode_never_leaves_the_box_silently(robot, specs, controllers):
    spec, ctl = specs[robot], controllers[robot]
    T_min, T_max = np.array(spec.T_min), np.array(spec.T_max)
    rng = np.random.default_rng(5)
    seen = set()
    for q, dq, qf, p in random_states(spec, rng, 300, speed=3.0):
        p = p.copy()
        p[1] = 1.0
        out = step(ctl, q, dq, qf, p)
        status = int(out["status"][0])
        T = out["T"]
        assert np.all(T >= T_min) and np.all(T <= T_max)  # clipped or exact: always in the box
        if status & GOOD_MASK:
            continue
        seen.add(status)
        g, lo, hi = out["gamma"][0], out["gamma_min"][0], out["gamma_max"][0]
        if not status & STATUS_TENSION_CLIPPED:
            # not flagged: the law's wrench, with a gamma inside the box interval (the line's own tension, or
            # with the whole null space one that delivers the same wrench)
            assert lo - 1e-9 <= g <= hi + 1e-9
            A = np.array(ctl.model.functions()["structure"](q))
            line = _T_at(ctl, q, dq, qf, p, g)
            if p[parameter_slices(spec)["tension_distribution"]][0] == 0.0:
                np.testing.assert_allclose(T, line, atol=1e-9)
            np.testing.assert_allclose(A @ T, A @ line, atol=1e-9 * max(1.0, float(np.max(np.abs(A @ line)))))
        if g != p[0]:
            assert status & STATUS_GAMMA_SATURATED
        assert not status & STATUS_LIMITS_VIOLATED
    assert any(s & STATUS_TENSION_CLIPPED for s in seen) and 0 in seen, seen


def test_minimax_gamma_when_the_box_interval_is_empty(seed_controller):
    """Where no gamma keeps the box, adaptive gamma minimises the worst violation (brute force check)."""
    ctl = seed_controller
    spec = ctl.spec
    T_min, T_max = np.array(spec.T_min), np.array(spec.T_max)
    rng = np.random.default_rng(6)
    found = 0
    for q, dq, qf, p in random_states(spec, rng, 400, speed=3.0):
        p = p.copy()
        p[1] = 1.0
        out = step(ctl, q, dq, qf, p)
        if int(out["status"][0]) & GOOD_MASK or out["gamma_min"][0] <= out["gamma_max"][0]:
            continue
        found += 1

        def worst(g):
            T = _T_at(ctl, q, dq, qf, p, g)
            return np.max(np.maximum(T_min - T, T - T_max))

        g_star = out["gamma"][0]
        assert g_star >= 0
        assert int(out["status"][0]) == STATUS_GAMMA_SATURATED | STATUS_TENSION_CLIPPED
        p0 = p.copy()
        p0[0] = 0.0  # even when gamma* happens to equal gamma_nominal, the saturation is flagged
        assert int(step(ctl, q, dq, qf, p0)["status"][0]) & STATUS_GAMMA_SATURATED
        grid = np.concatenate([np.linspace(0, 3 * max(1.0, g_star), 301)])
        assert worst(g_star) <= min(worst(g) for g in grid) + 1e-9
        if found >= 8:
            break
    assert found >= 3


def test_interval_functions_on_a_hand_made_case():
    """Two cables, limits [0, 2] (T0 = 1, r = 1): a = (1, 1), b = (1, -2)."""
    a, b = ca.DM([1.0, 1.0]), ca.DM([1.0, -2.0])
    T_min, T_max = ca.DM([0.0, 0.0]), ca.DM([2.0, 2.0])
    T0 = (T_min + T_max) / 2
    box = tn.box_interval(a, b, T_min, T_max)
    # cable 1: -1 <= g <= 1; cable 2: -0.5 <= g <= 0.5
    assert float(box.lo) == -0.5 and float(box.hi) == 0.5
    ball = tn.ball_interval(a, b, T0, ca.DM(1.0))
    # |g b| <= 1  ->  |g| <= 1/sqrt(5)
    assert float(ball.lo) == pytest.approx(-1 / np.sqrt(5)) and float(ball.hi) == pytest.approx(1 / np.sqrt(5))
    paper = tn.paper_interval(a, b, T0, ca.DM(1.0))
    assert float(paper.lo) == pytest.approx(-1 / np.sqrt(5)) and float(paper.hi) == pytest.approx(1 / np.sqrt(5))
    empty = tn.box_interval(ca.DM([3.0, 1.0]), ca.DM([0.0, 1.0]), T_min, T_max)
    assert float(empty.lo) > float(empty.hi)


def _lp_gamma_interval(A, a, b, T_min, T_max):
    """min and max gamma (>= -1e6, <= 1e6) with some T in the box and A T = A (a + gamma b), by HiGHS."""
    from scipy.optimize import linprog

    n = len(a)
    A_eq = np.hstack([A, -(A @ b)[:, None]])
    bounds = [(lo, hi) for lo, hi in zip(T_min, T_max)] + [(-1e6, 1e6)]
    ends = []
    for sign in (1.0, -1.0):
        c = np.zeros(n + 1)
        c[-1] = sign
        res = linprog(c, A_eq=A_eq, b_eq=A @ a, bounds=bounds, method="highs",
                      options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
        if res.status == 2:
            return None
        ends.append(res.x[-1])
    return ends[0], ends[1]


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_exact_gamma_interval_is_the_lps_and_the_step_delivers_inside_it(robot, specs, controllers):
    """With the whole null space (the default), gamma_min/max is the LP's interval of the gammas whose wrench
    some tension in the box delivers (1e-9 relative); a fixed gamma inside it gets a tension in the box with that
    wrench, just outside it a flag (LIMITS_VIOLATED): the step finds a tension exactly when the LP does."""
    spec, ctl = specs[robot], controllers[robot]
    sl = parameter_slices(spec)
    A_of = ctl.model.functions()["structure"]
    rng = np.random.default_rng(41)
    checked = inside = ties = 0
    for q, dq, qf, p in random_states(spec, rng, 150, speed=0.5):
        p[sl["tension_distribution"]] = 1.0
        out = step(ctl, q, dq, qf, p)
        if int(out["status"][0]) & GOOD_MASK:
            continue
        A = np.array(A_of(q))
        T_min, T_max = p[sl["T_min"]], p[sl["T_max"]]
        lp = _lp_gamma_interval(A, out["T_a"], out["T_b"], T_min, T_max)
        lo, hi = out["gamma_min"][0], out["gamma_max"][0]
        if lp is None:
            assert lo > hi, (lo, hi)
            continue
        # relative to gamma's own scale: the gamma that moves a tension across the box
        T_scale = float(np.max(np.abs(np.concatenate([T_min, T_max, out["T_a"]]))))
        scale = max(abs(lp[0]), abs(lp[1]), T_scale / max(float(np.max(np.abs(out["T_b"]))), 1e-30))
        if lp[1] - lp[0] <= 1e-9 * scale:
            ties += 1  # an interval of one gamma, to round-off: the LP and the step may each see it empty
            continue
        for mine, theirs in ((lo, lp[0]), (hi, lp[1])):
            if abs(theirs) < 1e6 - 1:  # the LP's own bound on gamma is not an end of the interval
                assert abs(mine - theirs) <= 1e-9 * scale, (lo, hi, lp)
        checked += 1
        for g in np.linspace(max(lo, 0.0), min(hi, 50.0), 4):
            if g > hi:
                continue
            pg = p.copy()
            pg[0], pg[1] = g, 0.0
            o = step(ctl, q, dq, qf, pg)
            if int(o["status"][0]) & GOOD_MASK:
                continue  # refused whatever the tension (an absurd flywheel at this gamma, say)
            T = o["T"]
            assert not int(o["status"][0]) & STATUS_LIMITS_VIOLATED, (g, lo, hi, o["status"])
            assert np.all(T >= T_min) and np.all(T <= T_max), (g, T)
            w = A @ (o["T_a"] + g * o["T_b"])
            np.testing.assert_allclose(A @ T, w, atol=1e-9 * max(1.0, float(np.max(np.abs(w)))))
            inside += 1
        if hi < 1e6 - 1 and hi + 1e-6 * scale <= 1e6:
            pg = p.copy()
            pg[0], pg[1] = hi + 1e-6 * scale, 0.0
            status = int(step(ctl, q, dq, qf, pg)["status"][0])
            if pg[0] >= 0 and not status & GOOD_MASK:
                assert status & STATUS_LIMITS_VIOLATED
    assert checked > 20 and inside > 40, (checked, inside, ties)
