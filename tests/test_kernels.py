"""The step in kernels (Controller.kernels), composed as the generated C API composes them, against the
one-piece step: bit for bit on everything but what passes through a kernel boundary as a number (the minimax
gamma and the diagnostic intervals start from T_a, T_b instead of their symbolic expressions), which stays
within 1e-12 relative. The C side of the same composition is checked in test_codegen_c."""
from __future__ import annotations

import ctypes
import itertools
import math

import numpy as np
import pytest
from conftest import ALL_ROBOTS, BUILDS, random_states, step_inputs

from pvfc.modeling import interface as itf
from pvfc.modeling.distribution import support_minors, supports
from pvfc.modeling.variables import (
    BAD_SAMPLE_MASK,
    STATUS_GAMMA_SATURATED,
    STATUS_TENSION_CLIPPED,
    parameter_slices,
)

_THROUGH_NUMBERS = ("gamma_min", "gamma_max", "gamma_paper", "gamma_ball")


def _as_arrays(out) -> dict[str, np.ndarray]:
    return {k: np.array(v, dtype=float).ravel() for k, v in out.items()}


def compose(kernels, **kw) -> tuple[dict[str, np.ndarray], list[str]]:
    """The C API's order: params (its p_ok cached in the state); law; the structure (A and the basis at q) and the
    interval, or the minimax, and the finish kernel (the law's gamma-dependent part with them, from the law's tail
    and A: the structure kernel's, or the matrix kernel's where the structure was not made) when asked; distribute
    when asked (the structure made for the interval, or made then); safe on a bad sample (the structure likewise);
    diagnostics (with a structure of their own)."""
    called = ["law"]
    structure = None
    params = kernels["params"](p=kw["p"])
    p_ok, p_pre = np.array(params["p_ok"]).ravel(), np.array(params["p_pre"]).ravel()
    p_box = np.array(params["p_box"]).ravel()
    out = _as_arrays(kernels["law"](**kw, p_ok=p_ok, p_pre=p_pre))
    assert not (out["need_interval"][0] > 0.5 and out["need_minimax"][0] > 0.5)
    null_box, need, gamma_box, gamma_mm = out["need_interval"][0], out["need_minimax"][0], np.zeros(2), 0.0
    # the paper's line: the minimax kernel gives its interval; the whole null space: the interval kernel
    box_given = max(null_box, need)
    tail = out.pop("tail")
    if null_box > 0.5:
        called += ["structure", "interval"]
        structure = kernels["structure"](q=kw["q"])["structure"]
        box = kernels["interval"](structure=structure, T_a=out["T_a"], T_b=out["T_b"], p=kw["p"])
        gamma_box, need = np.array(box["gamma_box"]).ravel(), float(box["need_minimax"])
    if need > 0.5:
        called.append("minimax")
        mm = kernels["minimax"](T_a=out["T_a"], T_b=out["T_b"], p=kw["p"])
        gamma_mm = float(mm["gamma_mm"])
        if null_box < 0.5:
            gamma_box = np.array(mm["gamma_box"]).ravel()
    if box_given > 0.5:
        if structure is None:  # A for the finish kernel: the structure kernel's without the search, else A alone
            matrix = "matrix" if "matrix" in kernels else "structure"
            called.append(matrix)
            A = np.array(kernels[matrix](q=kw["q"])[matrix]).ravel()
            if matrix == "structure":  # A alone: the safe kernel's too
                structure = A
        else:
            A = np.array(structure).ravel()
        called.append("finish")
        finish = kernels["finish"]
        given = {**kw, "gamma_mm": gamma_mm, "gamma_box": gamma_box, "p_ok": p_ok, "p_pre": p_pre, "tail": tail,
                 "matrix": A[:finish.numel_in("matrix")]}
        out.update(_as_arrays(finish(**{x: given[x] for x in finish.name_in()})))
    if out["need_distribution"][0] > 0.5:
        if structure is None:
            called.append("structure")
            structure = kernels["structure"](q=kw["q"])["structure"]
        called.append("distribute")
        d = _as_arrays(kernels["distribute"](structure=structure, T_a=out["T_a"], T_b=out["T_b"], gamma=out["gamma"][0],
                                             p=kw["p"], status_in=out["status"][0]))
        out.update(T=d["T"], tau=d["tau"], status=d["status"])
    if int(out["status"][0]) & BAD_SAMPLE_MASK:
        if structure is None:
            called.append("structure")
            structure = kernels["structure"](q=kw["q"])["structure"]
        called.append("safe")
        safe = _as_arrays(kernels["safe"](structure=structure, q=kw["q"], T_hold=kw["T_hold"], p=kw["p"],
                                          status_in=out["status"][0], p_box=p_box))
        out.update(T=safe["T"], tau=safe["tau"], status=safe["status"])
    # the diagnostics' null-space interval: the interval kernel's (a build without the search has none; its
    # diagnostics kernel reads the line's)
    box = (kernels["interval"](structure=kernels["structure"](q=kw["q"])["structure"], T_a=out["T_a"], T_b=out["T_b"],
                               p=kw["p"])["gamma_box"] if "interval" in kernels else np.zeros(2))
    out.update(_as_arrays(kernels["diagnostics"](T_a=out["T_a"], T_b=out["T_b"], p=kw["p"], status=out["status"][0],
                                                 gamma_box=box)))
    del out["need_minimax"], out["need_interval"], out["need_distribution"]
    return out, called


@pytest.mark.parametrize("robot", BUILDS)
def test_kernels_compose_to_the_one_piece_step(robot, specs, controllers):
    spec, ctl = specs[robot], controllers[robot]
    fns = ctl.model.functions()
    sl = parameter_slices(spec)
    rng = np.random.default_rng(77)
    paths, statuses, worst = set(), set(), 0.0
    for q, dq, qf, p in random_states(spec, rng, 600):
        if rng.uniform() < 0.2:  # a narrow box: adaptive mode often finds its interval empty
            p = p.copy()
            p[sl["T_max"]] = p[sl["T_min"]] + rng.uniform(0.05, 0.5) * (p[sl["T_max"]] - p[sl["T_min"]])
        kw = step_inputs(spec, fns, rng, q, dq, qf, p)
        ref = _as_arrays(ctl.step(**kw))
        got, called = compose(ctl.kernels, **kw)
        assert set(got) == set(ref)
        # gamma from a kernel boundary (the minimax or the interval kernel): the law's outputs within round-off
        minimax_path = "minimax" in called or "interval" in called
        for key in ref:
            if key in _THROUGH_NUMBERS or (minimax_path and key not in ("status",)):
                err = np.max(np.abs(got[key] - ref[key]) / np.maximum(1.0, np.abs(ref[key])))
                worst = max(worst, float(err))
            else:
                assert np.array_equal(got[key], ref[key], equal_nan=True), (key, got[key], ref[key])
        assert got["status"][0] == ref["status"][0]
        paths.add(tuple(called))
        statuses.add(int(ref["status"][0]))
        if minimax_path:  # only in adaptive mode, where gamma_nominal's line tension leaves the box
            assert p[sl["gamma_mode"]][0] == 1.0
        if "minimax" in called:  # the line's interval without gamma_nominal, or no gamma >= 0 in the null space's
            assert int(ref["status"][0]) & (STATUS_GAMMA_SATURATED | BAD_SAMPLE_MASK)
        if "interval" in called:
            assert p[sl["tension_distribution"]][0] == 1.0
    assert worst <= 1e-12, worst
    if not spec.controller.null_space_search:
        # built without the search: no interval or distribute kernel to call, the paper's line's paths only
        assert "interval" not in ctl.kernels and "distribute" not in ctl.kernels
        assert {("law",), ("law", "structure", "safe"), ("law", "minimax", "structure", "finish")} <= paths, paths
        assert all(set(c) <= {"law", "minimax", "structure", "finish", "safe"} for c in paths), paths
        assert any(s & STATUS_TENSION_CLIPPED for s in statuses)
        return
    # every path through the kernels was taken, and the minimax one clipped
    # (a gamma clamped into the null space's interval but outside the line's always leaves the box: distribute)
    # (the structure, A and the basis at q, is made once: for the interval kernel, or for distribute or safe without
    # it; the paper's line takes A alone from the matrix kernel, or where the structure is A alone from it)
    line_A = "matrix" if "matrix" in ctl.kernels else "structure"
    basis = itf.structure_size(spec) > spec.nq * spec.nt + (spec.nq if spec.has_gravity else 0)
    assert ("matrix" in ctl.kernels) == basis
    assert {("law",), ("law", "structure", "safe"), ("law", "minimax", line_A, "finish"),
            ("law", "structure", "distribute"), ("law", "structure", "interval", "finish", "distribute"),
            ("law", "structure", "interval", "minimax", "finish")} <= paths, paths
    assert any(s & STATUS_TENSION_CLIPPED for s in statuses)


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_hot_path_kernel_does_not_contain_the_rare_ones(robot, controllers):
    """The law kernel is the one-piece step minus what only some samples need: smaller by at least the
    minimax, and by at least the null space's interval (CasADi counts every instruction it would run)."""
    k = controllers[robot].kernels
    one_piece = controllers[robot].step.n_instructions()
    assert k["law"].n_instructions() + k["minimax"].n_instructions() < one_piece
    assert k["law"].n_instructions() + k["interval"].n_instructions() < one_piece


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_c_step_rechecks_parameters_whenever_they_change(precision, specs, c_libraries):
    """The C API caches the parameter checks in the state (p_seen, p_ok): a parameter made invalid between two
    steps of one controller is refused at once, a NaN at every step, and a restored one is accepted again;
    a -0 in place of a +0 changes bits, is re-checked, and stays valid."""
    from pvfc.codegen.cbuild import CController
    from pvfc.modeling.start import start_configuration
    from pvfc.modeling.variables import STATUS_INVALID_INPUT

    spec = specs["seed"]
    c = CController(spec, c_libraries[("seed", precision)], use_float=precision == "float")
    q, dq = start_configuration(spec), np.zeros(spec.nq)
    assert c.init(q, dq) & STATUS_INVALID_INPUT == 0
    ok = c.default_params()

    def step() -> int:
        return c.step(q, dq, spec.controller.period)

    assert step() & STATUS_INVALID_INPUT == 0
    c.params.Ebar = float("nan")
    assert step() & STATUS_INVALID_INPUT and step() & STATUS_INVALID_INPUT
    c.params.Ebar = ok.Ebar
    assert step() & STATUS_INVALID_INPUT == 0
    c.params.T_max[3] = c.params.T_min[3] - 0.5     # T_max < T_min: an invalid box
    assert step() & STATUS_INVALID_INPUT
    c.params.T_max[3] = ok.T_max[3]
    assert step() & STATUS_INVALID_INPUT == 0
    c.params.gamma_mode = 7                          # an int parameter out of its range
    assert step() & STATUS_INVALID_INPUT
    c.params.gamma_mode = ok.gamma_mode
    c.params.T_min[0] = -0.0
    assert step() & STATUS_INVALID_INPUT == 0 and math.copysign(1.0, c.state.p_seen[4]) < 0
    assert list(c.state.p_ok) == [1.0, 1.0]
    # a state whose cache lies (valid p_ok for invalid parameters) is corrected by <robot>_pvfc_check_params,
    # which returns the verdict
    check = c.lib.seed_pvfc_check_params
    check.argtypes = [ctypes.POINTER(c.State), ctypes.POINTER(c.Params)]
    check.restype = ctypes.c_uint
    assert check(ctypes.byref(c.state), ctypes.byref(c.params)) == 0
    c.params.T_max[2] = -1.0
    assert step() & STATUS_INVALID_INPUT
    c.state.p_ok[0] = c.state.p_ok[1] = 1.0   # the step would trust this cache: its parameters did not change
    assert check(ctypes.byref(c.state), ctypes.byref(c.params)) == STATUS_INVALID_INPUT
    assert list(c.state.p_ok) == [0.0, 1.0] and step() & STATUS_INVALID_INPUT
    assert check(None, ctypes.byref(c.params)) == STATUS_INVALID_INPUT


def _in_twos(table: list) -> list[tuple]:
    """The C loops' pairs of a table's rows: consecutive rows together, the last repeated where their count is odd
    (written here, not taken from distribution.in_pairs)."""
    table = list(table) + (list(table[-1:]) if len(table) % 2 else [])
    return list(zip(table[::2], table[1::2]))


def _pair_inputs(n: int, m: int, rows: np.ndarray, minors: np.ndarray):
    """A pair kernel's own inputs, pair after pair, as the C loop sets them from the supports C of the (m+1)-subsets
    (distribution.supports, support_minors): each support's cables' rows of 3 and its minors, an odd count
    repeating the last support. Built here from the subsets, not from in_pairs' table."""
    for (C1, idx1), (C2, idx2) in _in_twos(list(zip(supports(n, m), support_minors(n, m)))):
        yield [a for C, idx in ((C1, idx1), (C2, idx2))
               for a in [*[rows[3 * i:3 * i + 3] for i in C], *[minors[j] for j in idx]]]


def _cable_pair_inputs(n: int, m: int, rows: np.ndarray):
    """The same for the interval's supports from A: for each (m-1)-subset S of the cables (in combinations' order),
    the rows of 2 + m of S's cables, then of the cables outside S."""
    w = 2 + m
    table = [S + tuple(j for j in range(n) if j not in S) for S in itertools.combinations(range(n), m - 1)]
    for first, second in _in_twos(table):
        yield [rows[w * i:w * i + w] for i in first + second]


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_interval_loop_is_the_interval_kernel(robot, specs, controllers):
    """The C API computes the interval in a loop: the rows kernel, the support kernel over the supports' table in
    pairs (a platform's cocircuits from a basis: modeling.distribution.supports, support_minors; an arm's from A's
    columns: one support per (nq - 1)-subset of the cables) and the end kernel give the interval kernel's gamma_box
    and need_minimax bit for bit, on random states and lines of tensions, narrow boxes (empty intervals, blocked
    supports) included."""
    from pvfc.modeling.controller import interval_from_A

    spec, ctl = specs[robot], controllers[robot]
    k = ctl.kernels
    sl = parameter_slices(spec)
    r = spec.nt - spec.nq
    rng = np.random.default_rng(5)
    empty = 0
    for q, _dq, _qf, p in random_states(spec, rng, 200):
        if rng.uniform() < 0.3:
            p = p.copy()
            p[sl["T_max"]] = p[sl["T_min"]] + rng.uniform(0.01, 0.5) * (p[sl["T_max"]] - p[sl["T_min"]])
        T_a = rng.uniform(-50.0, 150.0, spec.nt)
        T_b = rng.normal(0.0, 5.0, spec.nt) * (rng.uniform(size=spec.nt) > 0.1)  # some exact zeros: beta = 0
        structure = k["structure"](q=q)["structure"]
        ref = k["interval"](structure=structure, T_a=T_a, T_b=T_b, p=p)
        parts = k["interval_rows"](structure=structure, T_a=T_a, T_b=T_b, p=p)
        rows = np.array(parts["rows"]).ravel()
        acc = np.array([-1e30, 1e30])
        if interval_from_A(spec):
            for own in _cable_pair_inputs(spec.nt, spec.nq, rows):
                acc = np.array(k["interval_support"](*own, parts["Ab"], acc)).ravel()
        else:
            for own in _pair_inputs(spec.nt, r, rows, np.array(parts["minors"]).ravel()):
                acc = np.array(k["interval_support"](*own, float(parts["floor"]), acc)).ravel()
        got = k["interval_end"](acc=acc)
        box = np.array(got["gamma_box"]).ravel()
        assert np.array_equal(box, np.array(ref["gamma_box"]).ravel()), (box, ref["gamma_box"])
        assert float(got["need_minimax"]) == float(ref["need_minimax"])
        empty += box[0] > box[1]
    assert 0 < empty < 200, empty


@pytest.mark.parametrize("n, r", [(7, 3), (9, 3), (8, 2)])
def test_supports_in_pairs_are_the_supports_one_by_one(n, r):
    """The loops' pair kernels (distribution.two_supports over in_pairs' table) give the single support step's bits
    run support by support, where the count is odd too (C(7, 2) = 21 and C(9, 2) = 36 first-coordinate supports,
    C(7, 4) = 35 interval supports: the last is repeated), on random rows, minors and tight strips."""
    from pvfc.modeling import distribution as dist

    rng = np.random.default_rng(n * 10 + r)
    for step, size, m, shared in ((dist.first_support_step(r), r, r - 1, 2), (dist.support_step(r), r + 1, r, 1)):
        pair = dist.two_supports(step, 2 * size, "pair")
        table = list(zip(dist.supports(n, m), dist.support_minors(n, m)))
        paired = dist.in_pairs([tuple(3 * i for i in C) + idx for C, idx in table])  # as the C table: offsets 3 i
        assert len(paired) == (len(table) + 1) // 2
        for _ in range(40):
            rows = rng.normal(0.0, 3.0, 3 * n) * (rng.uniform(size=3 * n) > 0.1)
            minors = rng.normal(0.0, 1.0, math.comb(n, m)) * (rng.uniform(size=math.comb(n, m)) > 0.1)
            extra = [float(rng.uniform(1.0, 1e3)), float(rng.uniform(0.0, 1e-3))][-shared:]
            one = np.array([-1e30, 1e30])
            for C, idx in table:
                one = np.array(step(*[rows[3 * i:3 * i + 3] for i in C], *[minors[j] for j in idx], *extra,
                                    one)).ravel()
            two = np.array([-1e30, 1e30])
            for row in paired:
                args = [rows[row[k]:row[k] + 3] if k % (2 * size) < size else minors[row[k]]
                        for k in range(4 * size)]
                two = np.array(pair(*args, *extra, two)).ravel()
            assert np.array_equal(one, two), (one, two)


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_init_kernel_reads_the_cached_checks(robot, specs, controllers):
    """The C API's init kernel takes the parameter checks from the state's p_ok and p_box (the params kernel's,
    made by check_params just before) instead of making them again: with them it gives init's outputs bit for bit,
    on random states and parameters, a third of them with one parameter out of its range or NaN."""
    from pvfc.modeling.variables import parameter_variables

    spec, ctl = specs[robot], controllers[robot]
    sl = parameter_slices(spec)
    names = [v.name for v in parameter_variables(spec)]
    rng = np.random.default_rng(8)
    refused = 0
    for q, dq, _qf, p in random_states(spec, rng, 150, speed=0.3):
        if rng.uniform() < 0.35:
            p = p.copy()
            p[sl[names[rng.integers(len(names))]].start] = rng.choice([np.nan, -1e9, 1e9])
        checks = ctl.kernels["params"](p=p)
        p_ok, p_box = (np.array(checks[x]).ravel() for x in ("p_ok", "p_box"))
        ref = _as_arrays(ctl.init(q=q, dq=dq, p=p))
        got = _as_arrays(ctl.init_kernel(q=q, dq=dq, p=p, p_ok=p_ok, p_box=p_box))
        assert set(got) == set(ref)
        for key in ref:
            assert np.array_equal(got[key], ref[key], equal_nan=True), (key, got[key], ref[key])
        refused += ref["status"][0] != 0
    assert refused > 10, refused


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_minimax_loop_is_the_minimax_kernel(robot, specs, controllers):
    """The C API's minimax gamma: the line kernel once per cable (its lines and row), the row kernel once per cable
    (in the cables' order, as the C loop runs it: the crossing and the line's interval) and the end kernel give the
    minimax kernel's gamma_mm and
    gamma_box bit for bit, on random lines of tensions with exact zeros in T_b (inactive cables), all-zero ones (the
    gamma_nominal fallback) and narrow boxes (empty line intervals)."""
    spec, ctl = specs[robot], controllers[robot]
    k = ctl.kernels
    sl = parameter_slices(spec)
    rng = np.random.default_rng(7)
    fallbacks = empty = 0
    for i, (_q, _dq, _qf, p) in enumerate(random_states(spec, rng, 200)):
        if rng.uniform() < 0.3:
            p = p.copy()
            p[sl["T_max"]] = p[sl["T_min"]] + rng.uniform(0.01, 0.5) * (p[sl["T_max"]] - p[sl["T_min"]])
        # half the lines through the box's middle (a line interval holding 0), half anywhere (mostly empty ones)
        T_a = (p[sl["T_min"]] + p[sl["T_max"]]) / 2 if i % 2 else rng.uniform(-50.0, 150.0, spec.nt)
        T_b = rng.normal(0.0, 5.0, spec.nt) * (rng.uniform(size=spec.nt) > 0.2) * (i % 40 != 0)
        ref = k["minimax"](T_a=T_a, T_b=T_b, p=p)
        # the rows one cable at a time, each from the cable's T_a, T_b, T_min, T_max, as the C loop reads them
        T_min, T_max = p[sl["T_min"]], p[sl["T_max"]]
        lines = [k["minimax_line"](a=T_a[c], b=T_b[c], T_min=T_min[c], T_max=T_max[c]) for c in range(spec.nt)]
        own = np.concatenate([np.array(one["own"]).ravel() for one in lines])
        v, s = (np.array([float(one[x]) for one in lines]) for x in ("v", "s"))
        acc = np.array([1e30, -1e30, 1e30])
        for c in range(spec.nt):
            acc = np.array(k["minimax_row"](own[7 * c:7 * c + 7], v, s, acc)).ravel()
        got = k["minimax_end"](T_a=T_a, T_b=T_b, p=p, acc=acc)
        for name in ("gamma_mm", "gamma_box"):
            assert np.array_equal(np.array(got[name]), np.array(ref[name])), (name, got[name], ref[name])
        fallbacks += not np.any(T_b)
        empty += float(np.array(ref["gamma_box"])[0, 0]) > float(np.array(ref["gamma_box"])[1, 0])
    assert fallbacks == 5 and 0 < empty < 200, (fallbacks, empty)


def _by_cables_loop(spec, ctl, args: dict, rows: np.ndarray, bounds):
    """The distribution by cables as the C loop runs it, its tables built here from the order (not from
    by_cables_groups)."""
    k, m, n = ctl.kernels, spec.nq, spec.nt
    order, w = ctl.distribution_plan.order, 4 + m
    W = np.zeros(m)
    for pos, cable in enumerate(order[:n - m]):
        own = rows[w * cable:w * cable + w]
        acc = np.array([own[0], own[1], 0.0, 0.0])
        group = [(cable, *S, *[j for j in order[::-1] if j != cable and j not in S])
                 for S in itertools.combinations(sorted(order[pos + 1:]), m - 1)]
        for first, second in _in_twos(group):
            acc = np.array(k["distribute_support"](*[rows[w * i:w * i + w] for i in first + second], bounds, W,
                                                   acc)).ravel()
        fixed, W = (np.array(x).ravel() for x in k["distribute_choose"](own, acc, W))
        rows[w * cable:w * cable + 3] = fixed
    return k["distribute_end"](**args, rows=rows, bounds=bounds, W=W)


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_distribution_loop_is_the_distribute_kernel(robot, specs, controllers):
    """Where the C API runs the distribution in a loop, its kernels as the C composes them give the distribute
    kernel's T, tau and status bit for bit, on random states and tensions, narrow boxes (failed distributions) and
    exact zeros included: in a basis of r >= 2 columns the rows kernel, the support kernel over the first
    coordinate's supports in pairs (supports(n, r - 1), support_minors(n, r - 1), in_pairs: the table the C loop is
    generated from), the mid kernel (the coordinates before the last), the last one's kernel over the cables and the
    end kernel; by cables (a serial arm's) the rows kernel, for each free cable of the
    build-time order the support kernel over its supports in pairs (the cable, each (nq - 1)-subset S of the cables
    after it, every other cable from the end of the order) and the choose kernel, whose values replace the first
    three of the cable's row and the wrench W of the cables fixed so far, then the end kernel."""
    from pvfc.modeling.controller import distribute_from_A, distribute_loop

    spec, ctl = specs[robot], controllers[robot]
    k = ctl.kernels
    if not distribute_loop(spec):
        assert "distribute_support" not in k  # straight-line: a single coordinate
        return
    sl = parameter_slices(spec)
    r = spec.nt - spec.nq
    rng = np.random.default_rng(6)
    outcomes = set()
    for q, _dq, _qf, p in random_states(spec, rng, 200):
        if rng.uniform() < 0.3:
            p = p.copy()
            p[sl["T_max"]] = p[sl["T_min"]] + rng.uniform(0.01, 0.5) * (p[sl["T_max"]] - p[sl["T_min"]])
        T_a = rng.uniform(-50.0, 150.0, spec.nt) * (rng.uniform(size=spec.nt) > 0.1)
        T_b = rng.normal(0.0, 5.0, spec.nt) * (rng.uniform(size=spec.nt) > 0.1)
        args = dict(structure=k["structure"](q=q)["structure"], T_a=T_a, T_b=T_b, gamma=rng.uniform(0.0, 2.0), p=p,
                    status_in=float(rng.choice([0, 4])))
        ref = k["distribute"](**args)
        parts = k["distribute_rows"](**args)
        if distribute_from_A(spec):
            got = _by_cables_loop(spec, ctl, args, np.array(parts["rows"]).ravel(), parts["bounds"])
        else:
            rows, minors = np.array(parts["rows"]).ravel(), np.array(parts["minors"]).ravel()
            acc = np.array([-1e30, 1e30])
            bounds = np.array(parts["bounds"]).ravel()  # reach, floor, scale
            for own in _pair_inputs(spec.nt, r - 1, rows, minors):
                acc = np.array(k["distribute_support"](*own, bounds[0], bounds[1], acc)).ravel()
            mid = k["distribute_mid"](**args, acc=acc, bounds=bounds)
            last_rows, last = np.array(mid["rows"]).ravel(), np.array([-1e30, 1e30])
            for i in range(spec.nt):  # the last coordinate one cable at a time, as the C loop runs it
                last = np.array(k["distribute_last"](last_rows[3 * i:3 * i + 3], bounds[0], bounds[1], last)).ravel()
            got = k["distribute_end"](**args, bounds=bounds, last=last, cur=mid["cur"])
        for name in ("T", "tau", "status"):
            assert np.array_equal(np.array(got[name]), np.array(ref[name])), (name, got[name], ref[name])
        outcomes.add(float(ref["status"]) - args["status_in"])
    assert len(outcomes) > 1, outcomes  # distributions that succeeded and ones that failed


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_law_computes_nothing_from_the_parameters_alone(robot, specs, controllers):
    """Every value of the parameters alone comes from the params kernel (the state's p_pre, made when they
    change), none is computed per sample: no operation of the law kernel reads only p, p_pre and constants; and
    with p_pre from the params kernel the law gives the values of the one-piece law (test_kernels_compose... checks
    every output bit for bit)."""
    import casadi as ca

    law, params = controllers[robot].kernels["law"], controllers[robot].kernels["params"]
    assert params.numel_out(1) == law.numel_in(law.index_in("p_pre")) > 0
    fixed = {law.index_in("p"), law.index_in("p_pre")}
    from_p: dict[int, bool] = {}  # work slot -> holds a value of p, p_pre and constants only
    computed = 0
    for k in range(law.n_instructions()):
        op, ins, outs = law.instruction_id(k), law.instruction_input(k), law.instruction_output(k)
        if op == ca.OP_INPUT:
            from_p[outs[0]] = ins[0] in fixed
        elif op == ca.OP_CONST:
            from_p[outs[0]] = True
        elif op != ca.OP_OUTPUT:
            only = all(from_p[i] for i in ins if i >= 0)
            computed += only
            from_p[outs[0]] = only
    assert computed == 0, f"{computed} operations of the law read the parameters alone"


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))))


@pytest.mark.parametrize("robot", BUILDS)
def test_the_law_is_the_unspecialised_law_without_the_box(robot, specs, controllers):
    """The law kernel, specialised to its first run with constants (SX folds them), gives the bits the law with
    gamma_mm, gamma_box and box_given as inputs gives at run time with 0: the sign of zero included, with NaN, Inf
    and huge values in the inputs too."""
    spec, ctl = specs[robot], controllers[robot]
    k, raw = ctl.kernels, ctl.unspecialised_law
    fns = ctl.model.functions()
    rng = np.random.default_rng(12)
    for n, (q, dq, qf, p) in enumerate(random_states(spec, rng, 300)):
        kw = step_inputs(spec, fns, rng, q, dq, qf, p, wild=n % 2 == 1)
        params = k["params"](p=kw["p"])
        p_ok, p_pre = np.array(params["p_ok"]).ravel(), np.array(params["p_pre"]).ravel()
        got = _as_arrays(k["law"](**kw, p_ok=p_ok, p_pre=p_pre))
        ref = _as_arrays(raw(**kw, p_ok=p_ok, gamma_mm=0.0, gamma_box=np.zeros(2), box_given=0.0))
        del got["tail"]
        assert set(got) == set(ref)
        for key in ref:
            assert _same_bits(got[key], ref[key]), (n, key, got[key], ref[key])


@pytest.mark.parametrize("robot", BUILDS)
def test_the_finish_kernel_is_the_law_with_the_box_given(robot, specs, controllers):
    """The finish kernel, from the law's tail and A as the structure (or matrix) kernel makes it, gives the values of
    the law run with gamma_mm and gamma_box given (what the C API ran as the law's second run), bit for bit but for
    the sign of an exactly zero torque where the law reads -A (modeling.tail), on every sample, rare or not, with any
    given gamma, and with NaN, Inf and huge values in the inputs. A from the matrix kernel and from the structure
    kernel's array (the interval's path), which begins with the same A."""
    spec, ctl = specs[robot], controllers[robot]
    k, raw = ctl.kernels, ctl.unspecialised_law
    fns = ctl.model.functions()
    rng = np.random.default_rng(11)
    names = k["finish"].name_out()
    for n, (q, dq, qf, p) in enumerate(random_states(spec, rng, 300)):
        kw = step_inputs(spec, fns, rng, q, dq, qf, p, wild=n % 3 == 2)
        params = k["params"](p=kw["p"])
        p_ok, p_pre = np.array(params["p_ok"]).ravel(), np.array(params["p_pre"]).ravel()
        gamma_mm, lo = float(rng.uniform(0.0, 4.0)), float(rng.uniform(-2.0, 2.0))
        gamma_box = np.array([lo, lo + rng.choice([-0.5, 1.0, 3.0])])  # empty or not
        tail = np.array(k["law"](**kw, p_ok=p_ok, p_pre=p_pre)["tail"]).ravel()
        source = "matrix" if "matrix" in k and n % 2 == 0 else "structure"
        A = np.array(k[source](q=kw["q"])[source]).ravel()[:k["finish"].numel_in("matrix")]
        given = {**kw, "p_ok": p_ok, "p_pre": p_pre, "gamma_mm": gamma_mm, "gamma_box": gamma_box, "tail": tail,
                 "matrix": A}
        got = _as_arrays(k["finish"](**{x: given[x] for x in k["finish"].name_in()}))
        ref = _as_arrays(raw(**kw, p_ok=p_ok, gamma_mm=gamma_mm, gamma_box=gamma_box, box_given=1.0))
        assert {"T", "gamma", "status", "qf_next"} <= set(got) <= set(ref)
        for key in names:
            assert np.array_equal(got[key], ref[key], equal_nan=True), (n, key, got[key], ref[key])


@pytest.mark.parametrize("precision", [np.float64, np.float32])
def test_a_status_bit_is_read_exactly_in_both_precisions(precision):
    """The kernels read a status bit from the status word held as a float (floor and a doubling, no fmod): every
    word of the status bits and every bit agree with the integer test, in double and in float arithmetic (the C
    float build's); NaN and Inf set no bit."""
    import casadi as ca

    from pvfc.modeling.controller import _bit_set
    from pvfc.modeling.variables import STATUS_ALL_BITS, STATUS_BITS

    x = ca.SX.sym("status")
    bits = [bit for bit, _, _ in STATUS_BITS]
    f = ca.Function("bits", [x], [ca.vertcat(*[_bit_set(x, bit) for bit in bits])])
    words = list(range(STATUS_ALL_BITS + 1))
    for word in words:
        got = np.array(f(float(precision(word)))).ravel()
        assert list(got) == [float(word & bit != 0) for bit in bits], word
    for odd in (np.nan, np.inf, -np.inf):
        assert not np.array(f(odd)).any(), odd
    # the same operations in the working precision, as the float build's C evaluates them
    for word in words:
        for bit in bits:
            k = np.floor(precision(word) / precision(bit))
            assert (k - precision(2.0) * np.floor(k / precision(2.0)) > 0.5) == bool(word & bit), (word, bit)
