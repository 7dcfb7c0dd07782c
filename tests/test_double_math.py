"""The double build's own sin, cos and exp (codegen/templates/double_math.c.j2, generated into
<robot>_casadi.c, compiled with <ROBOT>_OWN_MATH): within 2 ulp of the correctly rounded value (1e-15 absolute
for sin and cos beyond 2^19), IEEE special cases, and no libm transcendental in either precision.

Two references. mpmath, correctly rounded, on samples (it is slow); and the C library's own sin, cos and exp
(glibc's, called from the same test library) on millions of arguments: glibc's are within a fraction of an ulp
(correctly rounded but for about one argument in a thousand, measured against mpmath), so two results within
1 ulp of each other mean ours is within 2 ulp of the correctly rounded one. Measured here: at most 1 ulp from
mpmath's for each of the three, and from glibc's.
"""
from __future__ import annotations

import math
import subprocess
from fractions import Fraction

import mpmath as mp
import numpy as np
import pytest
from own_math import EMBEDDED_WARNINGS, c_functions, checked_template_constants, neighbours, ulp_error

from pvfc.codegen.cbuild import find_compiler

MEDIUM = 2.0 ** 19              # above it sin and cos reduce by an exact remainder of 2pi first
REFUSED = 2.0 ** 53             # from here on they are NaN
EXP_OVERFLOW = float.fromhex("0x1.62e42fefa39efp+9")     # the largest double whose exp is finite
EXP_UNDERFLOW = -float.fromhex("0x1.74910d52d3051p+9")   # the smallest double whose exp is not 0
TWO_PI_C = float.fromhex("0x1.921fb54442d18p+2")         # 2pi rounded to double
MAX_ULP = 1
FUNCTIONS = ("sin", "cos", "exp", "dm_wide")

WRAPPER = "#define SEED_OWN_MATH\n#include <math.h>\n#include \"seed_casadi.c\"\n" + "".join(
    f"void t_{fn}(const double *x, double *y, int n);\n"
    f"void t_{fn}(const double *x, double *y, int n) {{ int i; for (i = 0; i < n; ++i) y[i] = seed_{fn}(x[i]); }}\n"
    for fn in FUNCTIONS) + "".join(
    f"void libm_{fn}(const double *x, double *y, int n);\n"
    f"void libm_{fn}(const double *x, double *y, int n) {{ int i; for (i = 0; i < n; ++i) y[i] = {fn}(x[i]); }}\n"
    for fn in ("sin", "cos", "exp"))


@pytest.fixture(scope="module")
def dm(seed_sources, tmp_path_factory):
    """{name: f(float64 array) -> float64 array}: ours (sin, cos, exp, dm_wide) and libm's (libm_sin, ...)."""
    symbols = [f"t_{fn}" for fn in FUNCTIONS] + [f"libm_{fn}" for fn in ("sin", "cos", "exp")]
    fns = c_functions(seed_sources, tmp_path_factory.mktemp("double_math"), WRAPPER, symbols, np.float64,
                      "the double math test")
    return {symbol.removeprefix("t_"): f for symbol, f in fns.items()}


def sin_cos_arguments() -> np.ndarray:
    """The short reduction's range: dense grids, random, tiny, and the doubles next to every multiple of
    pi/2 (where the reduction cancels most: its four-part path) and of pi/4 (its quadrant boundaries)."""
    rng = np.random.default_rng(20261221)
    k = np.arange(-333_000, 333_001)
    tiny = np.logspace(-320, 0, 20_000)
    x = np.concatenate([
        np.linspace(-MEDIUM, MEDIUM, 2_000_001), np.linspace(-8.0, 8.0, 400_001), tiny, -tiny,
        rng.uniform(-MEDIUM, MEDIUM, 1_000_000), rng.uniform(-7.0, 7.0, 1_000_000),
        neighbours(k * (np.pi / 2), 3), neighbours(k[::7] * (np.pi / 4), 2),
    ])
    return x[np.abs(x) <= MEDIUM]


def exp_arguments() -> np.ndarray:
    rng = np.random.default_rng(20261222)
    k = np.arange(-1076, 1025)
    tiny = np.logspace(-320, 0, 20_000)
    return np.concatenate([
        np.linspace(-746.0, 710.0, 2_000_001), np.linspace(-1.0, 1.0, 200_001), tiny, -tiny,
        rng.uniform(-746.0, 710.0, 500_000), rng.uniform(-745.2, -708.0, 300_000),   # subnormal results
        neighbours(k * np.log(2), 4), neighbours((k + 0.5) * np.log(2), 4),
        neighbours(np.array([EXP_OVERFLOW, EXP_UNDERFLOW]), 1000),
    ])


def correctly_rounded(fn, x: np.ndarray) -> np.ndarray:
    """fn(x) rounded once to double; a subnormal result straight to the grid of 2^-1074 (float() of an mpf would
    round to 53 bits first, then again)."""
    tiny, grid = mp.mpf(2) ** -1022, mp.mpf(2) ** 1074
    with mp.workprec(200):
        out = []
        for v in x:
            r = getattr(mp, fn)(mp.mpf(float(v)))
            out.append(float(mp.nint(r * grid) / grid) if abs(r) < tiny else float(r))
        return np.array(out)


@pytest.mark.parametrize("fn", ["sin", "cos"])
def test_sin_cos_within_1_ulp_of_libm_and_of_the_correctly_rounded_value(dm, fn):
    x = sin_cos_arguments()
    err = ulp_error(dm[fn](x), dm[f"libm_{fn}"](x))
    worst = int(np.argmax(err))
    assert err[worst] <= MAX_ULP, f"{fn}({x[worst]!r}) {err[worst]} ulp from libm's"
    assert np.mean(err == 0) > 0.95
    rng = np.random.default_rng(3)
    sample = np.concatenate([x[rng.integers(0, x.size, 15_000)],
                             neighbours(np.arange(1, 333_000, 911) * (np.pi / 2), 1)])
    exact = ulp_error(dm[fn](sample), correctly_rounded(fn, sample))
    assert exact.max() <= MAX_ULP, f"{fn}({sample[np.argmax(exact)]!r}) {exact.max()} ulp from the exact value"


def test_exp_within_1_ulp_including_subnormal_results_and_overflow(dm):
    x = exp_arguments()
    with np.errstate(over="ignore", under="ignore"):
        got, ref = dm["exp"](x), dm["libm_exp"](x)
    err = ulp_error(got, ref)
    worst = int(np.argmax(err))
    assert err[worst] <= MAX_ULP, f"exp({x[worst]!r}) {err[worst]} ulp from libm's"
    assert np.mean(err == 0) > 0.9
    sub = (ref > 0) & (ref < np.finfo(np.float64).tiny)
    assert sub.sum() > 10_000 and np.all(got[sub] > 0)     # the subnormal results were exercised
    np.testing.assert_array_equal(np.isinf(got), x > EXP_OVERFLOW)
    np.testing.assert_array_equal(got == 0, x < EXP_UNDERFLOW)
    sample = np.concatenate([x[np.random.default_rng(4).integers(0, x.size, 15_000)],
                             np.random.default_rng(5).uniform(-745.13, -708.4, 5_000),   # subnormal results
                             neighbours(np.array([EXP_OVERFLOW, EXP_UNDERFLOW]), 3)])
    exact = ulp_error(dm["exp"](sample), correctly_rounded("exp", sample))
    assert exact.max() <= MAX_ULP, f"exp({sample[np.argmax(exact)]!r}) {exact.max()} ulp from the exact value"


def test_the_error_measure_sees_one_ulp():
    y = np.array([1.0, 0.5, 5e-324, 1e308, -2.0, 0.0])
    np.testing.assert_array_equal(ulp_error(np.nextafter(y, np.inf), y), 1)
    assert ulp_error(np.array([-0.0]), np.array([0.0]))[0] == 0


def test_special_cases(dm):
    inf, nan = np.inf, np.nan
    x = np.array([0.0, -0.0, nan, inf, -inf])
    s, c, e = dm["sin"](x), dm["cos"](x), dm["exp"](x)
    assert s[0] == 0 and not np.signbit(s[0]) and s[1] == 0 and np.signbit(s[1])   # sin(-0) = -0
    assert np.all(np.isnan(s[2:])) and np.all(np.isnan(c[2:]))                    # NaN, +-Inf -> NaN
    np.testing.assert_array_equal(c[:2], [1.0, 1.0])
    np.testing.assert_array_equal(e[:2], [1.0, 1.0])
    assert np.isnan(e[2]) and e[3] == inf and e[4] == 0 and not np.signbit(e[4])
    sub = np.array([5e-324, -5e-324, 1e-310, -3e-310])                            # subnormal arguments
    np.testing.assert_array_equal(dm["sin"](sub), sub)
    np.testing.assert_array_equal(dm["cos"](sub), np.ones(4))
    np.testing.assert_array_equal(dm["exp"](sub), np.ones(4))
    edge = np.array([EXP_OVERFLOW, np.nextafter(EXP_OVERFLOW, inf), EXP_UNDERFLOW, np.nextafter(EXP_UNDERFLOW, -inf)])
    ee = dm["exp"](edge)
    assert np.isfinite(ee[0]) and ee[0] > 1.79e308 and ee[1] == inf
    assert ee[2] == 5e-324 and ee[3] == 0          # 2^-1074, the smallest subnormal, then 0


def test_large_arguments_within_1e_15_and_refused_from_2_to_the_53(dm):
    """Above |x| = 2^19 sin and cos reduce by an exact remainder first: within 1e-15 of the exact value, where the
    angle's own resolution is 1e-10 rad or coarser; from 2^53 on (2 rad) they are NaN. A reduction that dropped
    the 2pi - C correction would be off by up to 0.55 (n up to 1.4e15 times 2.4e-16)."""
    rng = np.random.default_rng(12)
    mags = np.concatenate([np.exp(rng.uniform(np.log(MEDIUM * 1.0000001), np.log(REFUSED), 1500)),
                           [np.nextafter(MEDIUM, np.inf), 1e6, 3.3e12, 1e15, np.nextafter(REFUSED, 0)]])
    x = mags * rng.choice([-1.0, 1.0], mags.size)
    for fn in ("sin", "cos"):
        err = np.abs(dm[fn](x) - correctly_rounded(fn, x))
        assert err.max() <= 1e-15, (fn, float(err.max()), x[np.argmax(err)])
        near_libm = np.abs(dm[fn](x) - dm[f"libm_{fn}"](x))
        assert near_libm.max() <= 1e-15
    huge = np.array([REFUSED, -REFUSED, 1e30, -1.7e308])
    assert np.all(np.isnan(dm["sin"](huge))) and np.all(np.isnan(dm["cos"](huge)))
    edge = np.array([MEDIUM, -MEDIUM])          # still the short reduction, still 1 ulp
    assert np.all(ulp_error(dm["sin"](edge), correctly_rounded("sin", edge)) <= MAX_ULP)


def test_wide_reduction_is_the_exact_remainder(dm):
    """The wide reduction's integer remainder is fmod(|x|, C) exactly and its quotient is exact: its result is,
    bit for bit, the same double formula run on math.fmod (exact by IEEE 754) and on the quotient in rational
    arithmetic, over every exponent from 2^19 to 2^53, remainders near 0 and near C included. A remainder off by
    one unit of 2^-50 (a missed subtraction, a dropped fraction bit) changes the result by 9e-16, a quotient off
    by one by 2.4e-16: either is at least one ulp of most results."""
    rng = np.random.default_rng(6)
    mags = np.exp(rng.uniform(np.log(MEDIUM), np.log(REFUSED), 20_000))
    near = np.arange(83_500, 1.4e15, 7.3e10) * TWO_PI_C        # |x| ~ n C
    x = np.concatenate([mags, neighbours(near, 2), [np.nextafter(REFUSED, 0), np.nextafter(MEDIUM, np.inf)]])
    x = x[(x > MEDIUM) & (x < REFUSED)]
    y = np.array([math.fmod(v, TWO_PI_C) for v in x])
    n = np.array([float((Fraction(v) - Fraction(r)) / Fraction(TWO_PI_C)) for v, r in zip(x, y)])
    assert np.all(n == np.round(n))
    ref = (y - n * float.fromhex("0x1.1a62633145c07p-52")) - n * float.fromhex("-0x1.f1976b7ed8fbcp-108")
    np.testing.assert_array_equal(dm["dm_wide"](x).view(np.int64), ref.view(np.int64))


def test_no_libm_transcendental_with_the_own_math(seed_sources, tmp_path):
    """nm -u of the kernels: with SEED_OWN_MATH in double, and always in float, sqrt (and the exact fmod, floor,
    fabs) only, no sin, cos, exp or their sincos; without it the double build calls libm's, as CasADi does."""
    for name, text in seed_sources.items():
        (tmp_path / name).write_text(text)
    cc = find_compiler("cc")
    for defines, allowed, needed in (
            (["-DSEED_OWN_MATH"], {"sqrt", "fmod", "floor", "fabs"}, set()),
            (["-DSEED_USE_FLOAT"], {"sqrtf", "fmodf", "floorf", "fabsf"}, set()),
            (["-DSEED_USE_FLOAT", "-DSEED_OWN_MATH"], {"sqrtf", "fmodf", "floorf", "fabsf"}, set()),
            ([], {"sqrt", "fmod", "floor", "fabs", "sin", "cos", "exp", "sincos"}, {"exp"})):
        obj = tmp_path / "k.o"
        subprocess.run([cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", *EMBEDDED_WARNINGS, "-O2",
                        *defines, "-c", "seed_casadi.c", "-o", str(obj)], cwd=tmp_path, check=True)
        nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
        undefined = {line.split()[-1] for line in nm.splitlines() if line.strip()}
        assert undefined <= allowed, (defines, undefined - allowed)
        assert needed <= undefined and (bool(undefined & {"sin", "sincos"}) == (not defines)), (defines, undefined)


def test_the_template_constants_are_the_fit_scripts_output():
    """codegen/double_math_fit.py makes every polynomial coefficient and reduction constant of the template."""
    from pvfc.codegen import double_math_fit

    made, template = checked_template_constants("double_math.c.j2", double_math_fit)
    assert f"{int(made['2pi'][0] * 2 ** 50):#x}ull" in template
