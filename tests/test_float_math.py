"""The float build's own sin, cos and exp (codegen/templates/float_math.c.j2, generated into
<robot>_casadi.c): within 2 ulp of the correctly rounded value (3e-7 absolute for sin and cos beyond 8192),
IEEE special cases, and no fmodf of its own.

The reference is numpy's double-precision function rounded to float32: correctly rounded except where the
exact value lies within a double's error of a float midpoint (about one argument in 2^28), which costs at
most one ulp more than the functions' own error. An exhaustive run over every float of the supported
ranges (|x| <= 8192 for sin and cos, [-104, 104] for exp) measured at most 1 ulp for each of the three.
"""
from __future__ import annotations

import re

import numpy as np
import pytest
from own_math import c_functions, checked_template_constants, neighbours, ulp_error

from pvfc.codegen.generate import OWN_MATH, own_math_source

SIN_COS_LIMIT = 8192.0          # above it sin and cos reduce by an exact remainder first
EXP_OVERFLOW = np.float32(88.72283172607422)    # the largest float whose exp is finite in float
EXP_UNDERFLOW = np.float32(-103.97207641601562)  # the smallest float whose exp is not 0 in float
MAX_ULP = 2

WRAPPER = """#define SEED_USE_FLOAT
#include "seed_casadi.c"
void t_sin(const float *x, float *y, int n);
void t_cos(const float *x, float *y, int n);
void t_exp(const float *x, float *y, int n);
void t_sin(const float *x, float *y, int n) { int i; for (i = 0; i < n; ++i) y[i] = seed_sinf(x[i]); }
void t_cos(const float *x, float *y, int n) { int i; for (i = 0; i < n; ++i) y[i] = seed_cosf(x[i]); }
void t_exp(const float *x, float *y, int n) { int i; for (i = 0; i < n; ++i) y[i] = seed_expf(x[i]); }
void t_wide(const float *x, float *y, int n);
void t_wide(const float *x, float *y, int n) { int i; for (i = 0; i < n; ++i) y[i] = seed_fm_wide(x[i]); }
"""


@pytest.fixture(scope="module")
def fm(seed_sources, tmp_path_factory):
    """{name: f(float32 array) -> float32 array} of the generated float functions."""
    fns = c_functions(seed_sources, tmp_path_factory.mktemp("float_math"), WRAPPER,
                      [f"t_{fn}" for fn in ("sin", "cos", "exp", "wide")], np.float32, "the float math test")
    return {symbol[2:]: f for symbol, f in fns.items()}


def sin_cos_arguments() -> np.ndarray:
    rng = np.random.default_rng(20240611)
    tiny = np.logspace(-45, 0, 20_000)
    k = np.arange(-5215, 5216)     # every multiple of pi/4 in the range, and the floats around it
    x = np.concatenate([
        np.linspace(-SIN_COS_LIMIT, SIN_COS_LIMIT, 1_000_001), np.linspace(-8.0, 8.0, 400_001),
        tiny, -tiny, rng.uniform(-SIN_COS_LIMIT, SIN_COS_LIMIT, 500_000), rng.uniform(-7.0, 7.0, 500_000),
        neighbours((k * (np.pi / 2)).astype(np.float32), 8), neighbours((k * (np.pi / 4)).astype(np.float32), 2),
    ]).astype(np.float32)
    return x[np.abs(x) <= SIN_COS_LIMIT]


def exp_arguments() -> np.ndarray:
    rng = np.random.default_rng(20240612)
    tiny = np.logspace(-45, 0, 20_000)
    k = np.arange(-150, 129)
    x = np.concatenate([
        np.linspace(-104.0, 89.0, 2_000_001), np.linspace(-1.0, 1.0, 200_001), tiny, -tiny,
        rng.uniform(-104.0, 89.0, 500_000), rng.uniform(-88.0, -87.0, 100_000),
        neighbours((k * np.log(2)).astype(np.float32), 8), neighbours(((k + 0.5) * np.log(2)).astype(np.float32), 4),
        neighbours(np.array([EXP_OVERFLOW, EXP_UNDERFLOW], dtype=np.float32), 1000),
    ]).astype(np.float32)
    return x


@pytest.mark.parametrize("fn", ["sin", "cos"])
def test_sin_cos_within_2_ulp_over_the_supported_range(fm, fn):
    x = sin_cos_arguments()
    ref = getattr(np, fn)(x.astype(np.float64)).astype(np.float32)
    err = ulp_error(fm[fn](x), ref)
    worst = int(np.argmax(err))
    assert err[worst] <= MAX_ULP, f"{fn}({x[worst]!r}) off by {err[worst]} ulp"
    assert np.mean(err == 0) > 0.9   # mostly correctly rounded


def test_exp_within_2_ulp_including_subnormal_results_and_overflow(fm):
    x = exp_arguments()
    with np.errstate(over="ignore", under="ignore"):
        ref = np.exp(x.astype(np.float64)).astype(np.float32)
    got = fm["exp"](x)
    err = ulp_error(got, ref)
    worst = int(np.argmax(err))
    assert err[worst] <= MAX_ULP, f"exp({x[worst]!r}) off by {err[worst]} ulp"
    assert np.mean(err == 0) > 0.9
    sub = (ref > 0) & (ref < np.finfo(np.float32).tiny)
    assert sub.sum() > 10_000 and np.all(got[sub] > 0)     # the subnormal results were exercised
    np.testing.assert_array_equal(np.isinf(got), x > EXP_OVERFLOW)
    np.testing.assert_array_equal(got == 0, x < EXP_UNDERFLOW)


def test_the_error_measure_sees_one_ulp():
    """The test's own measure: the next float is 1 ulp away, across zero and powers of two too."""
    y = np.array([1.0, 0.5, 1e-40, 3.0e38, -2.0, 0.0], dtype=np.float32)
    np.testing.assert_array_equal(ulp_error(np.nextafter(y, np.float32(np.inf)), y), 1)
    assert ulp_error(np.float32([-0.0]), np.float32([0.0]))[0] == 0


def test_special_cases(fm):
    inf, nan = np.float32(np.inf), np.float32(np.nan)
    x = np.array([0.0, -0.0, nan, inf, -inf], dtype=np.float32)
    s, c, e = fm["sin"](x), fm["cos"](x), fm["exp"](x)
    assert s[0] == 0 and not np.signbit(s[0]) and s[1] == 0 and np.signbit(s[1])   # sin(-0) = -0
    assert np.all(np.isnan(s[2:])) and np.all(np.isnan(c[2:]))                    # NaN, +-Inf -> NaN
    np.testing.assert_array_equal(c[:2], [1.0, 1.0])
    np.testing.assert_array_equal(e[:2], [1.0, 1.0])
    assert np.isnan(e[2]) and e[3] == inf and e[4] == 0 and not np.signbit(e[4])
    sub = np.array([1e-45, -1e-45, 1e-39, -3e-39], dtype=np.float32)               # subnormal arguments
    np.testing.assert_array_equal(fm["sin"](sub), sub)
    np.testing.assert_array_equal(fm["cos"](sub), np.ones(4, np.float32))
    np.testing.assert_array_equal(fm["exp"](sub), np.ones(4, np.float32))
    edge = np.array([EXP_OVERFLOW, np.nextafter(EXP_OVERFLOW, inf), EXP_UNDERFLOW,
                     np.nextafter(EXP_UNDERFLOW, -inf)], dtype=np.float32)
    ee = fm["exp"](edge)
    assert np.isfinite(ee[0]) and ee[0] > 3e38 and ee[1] == inf
    assert ee[2] == np.float32(1e-45) and ee[3] == 0          # 2^-149, the smallest subnormal, then 0


def test_large_arguments_are_reduced_exactly_and_refused_from_2_to_the_24(fm):
    """Above |x| = 8192 sin and cos reduce by an exact remainder first: within 3e-7 of the exact value, on every
    target the same; from 2^24 on (a float angle's resolution is then 2 rad) they are NaN. A reduction that
    dropped the 2pi - C correction would be off by up to 0.47 (n up to 2.7e6 times 1.7e-7)."""
    rng = np.random.default_rng(11)
    mags = np.concatenate([np.exp(rng.uniform(np.log(8192.01), np.log(2.0 ** 24 - 2), 20000)),
                           [8192.001, 9000.0, 1e5, 3.5e6, 1.6e7, 2.0 ** 24 - 1]])
    x = (mags * rng.choice([-1.0, 1.0], mags.size)).astype(np.float32)
    x = x[np.abs(x) > SIN_COS_LIMIT]
    for fn, ref in (("sin", np.sin), ("cos", np.cos)):
        err = np.abs(fm[fn](x).astype(np.float64) - ref(x.astype(np.float64)))
        assert err.max() <= 3e-7, (fn, float(err.max()), x[np.argmax(err)])
    huge = np.array([2.0 ** 24, -2.0 ** 24, 1e30, -3.4e38], dtype=np.float32)
    assert np.all(np.isnan(fm["sin"](huge))) and np.all(np.isnan(fm["cos"](huge)))
    edge = np.array([8192.0, -8192.0], dtype=np.float32)       # still the short reduction, still 2 ulp
    assert np.all(ulp_error(fm["sin"](edge), np.sin(edge.astype(np.float64)).astype(np.float32)) <= MAX_ULP)


def test_wide_reduction_is_fmodf_exactly(fm):
    """The wide reduction's integer remainder is fmod(x, C) exactly: its result is, bit for bit, the same float
    formula run on libm's fmodf (numpy's float32 fmod), over every exponent from 2^13 to 2^24 and both signs,
    remainders near 0 and near C included. A remainder off by one unit of 2^-21 (a missed subtraction, a dropped
    fraction bit) changes the result by 5e-7, far more than one ulp of it."""
    rng = np.random.default_rng(5)
    c = np.float32(float.fromhex("0x1.921fb6p+2"))
    mags = np.exp(rng.uniform(np.log(8192.0), np.log(2.0 ** 24), 200000)).astype(np.float32)
    near = (np.arange(1310, 2670000, 997, dtype=np.float64) * float(c)).astype(np.float32)   # x ~ n C
    x = np.concatenate([mags, neighbours(near, 2), [np.float32(2.0 ** 24 - 1), np.float32(8192.0009765625)]])
    x = x[(np.abs(x) > SIN_COS_LIMIT) & (np.abs(x) < 2.0 ** 24)]
    x = np.concatenate([x, -x]).astype(np.float32)
    y = np.fmod(x, c)
    n = (x - y) / c
    n = (n + np.where(n < 0, np.float32(-0.5), np.float32(0.5))).astype(np.int64).astype(np.float32)
    ref = (y - n * np.float32(float.fromhex("-0x1.777a5cp-23"))) - n * np.float32(float.fromhex("-0x1.ee59dap-48"))
    assert ref.dtype == np.float32
    np.testing.assert_array_equal(fm["wide"](x).view(np.int32), ref.view(np.int32))


def test_the_wide_reduction_calls_no_fmodf():
    """The float math's own code calls no fmodf (its library frames are stack); tests/test_double_math.py checks
    that the kernels of either precision call no libm transcendental."""
    own = re.sub(r"/\*.*?\*/", "", own_math_source("SEED_SIN(a) SEED_COS(b) SEED_EXP(c)", "seed"), flags=re.S)
    assert "fmod" not in own


def test_only_the_functions_the_kernels_call_are_generated():
    """static functions nobody calls would warn (-Wunused-function): pointmass4's kernels call exp only."""
    only_exp = own_math_source("a = POINTMASS4_EXP(b);", "pointmass4")
    assert "static float pointmass4_expf" in only_exp and "pointmass4_sinf" not in only_exp
    assert "fm_reduce" not in only_exp and only_exp.startswith("#ifdef POINTMASS4_USE_FLOAT")
    assert "static double pointmass4_exp(double x)" in only_exp and "dm_reduce" not in only_exp
    assert own_math_source("a = sqrt(b);", "x") == ""
    both = own_math_source("SEED_SIN(a) SEED_COS(b) SEED_EXP(c)", "seed")
    assert all(f"static float seed_{fn}f(float x)" in both for fn in OWN_MATH)
    assert all(f"static double seed_{fn}(double x)" in both for fn in OWN_MATH)


def test_the_template_constants_are_the_fit_scripts_output():
    """codegen/float_math_fit.py makes every polynomial coefficient and reduction constant of the template."""
    from pvfc.codegen import float_math_fit

    checked_template_constants("float_math.c.j2", float_math_fit)
