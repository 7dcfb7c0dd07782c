"""How the constants of templates/double_math.c.j2 (the double build's own sin, cos, exp) were made.

`python -m pvfc.codegen.double_math_fit` prints them as C99 hexadecimal double literals. The polynomials are
Chebyshev fits (mpmath's chebyfit, near-minimax) of the part of each function that the leading terms leave,
in 200-bit arithmetic, rounded to double: (sin h - h) / h^3 and (cos h - 1 + h^2/2) / h^4 as polynomials in
z = h^2 on the reduced interval, (exp r - 1 - r) / r^2 in r. The leading terms are exact in double, and each
coefficient's rounding moves the result by less than 0.1 ulp, so rounding them one at a time and refitting
(as codegen/float_math_fit.py does for float) is not needed. The truncation errors, measured here on 2,000
points in 200-bit arithmetic, are 0.18 ulp (sin), 0.011 ulp (cos) and 0.15 ulp (exp). The reduction
constants are pi/2 and ln 2 split into parts with few significant bits, so that k * part is exact in double
for every k the reduction meets, and, for the wide reduction, 2pi rounded to double as an integer times
2^-50 and the rest of 2pi in two doubles. The accuracy of the C functions is checked in
tests/test_double_math.py, not here.
"""
from __future__ import annotations

from collections.abc import Callable

import mpmath as mp

from pvfc.codegen.float_math_fit import hex_literal as c_literal
from pvfc.codegen.float_math_fit import split as split_float

PREC = 200
SIN_COS_REDUCED = "1.0005"   # the reduced interval: pi/4 times this (k may be off by one at ties)
TERMS = {"sin": 6, "cos": 6, "exp": 10}


def split(value: mp.mpf, bits: tuple[int, ...]) -> list[float]:
    """value as a sum of doubles with the given numbers of significant bits (the last: a whole double)."""
    return split_float(value, bits, to=float)


def _fit(g: Callable[[mp.mpf], mp.mpf], a: mp.mpf, b: mp.mpf, n: int) -> list[float]:
    """The n coefficients, lowest order first, of the Chebyshev fit of g on [a, b], rounded to double."""
    poly, _ = mp.chebyfit(g, [a, b], n, error=True)
    return [float(c) for c in reversed(poly)]


def _largest_below(bound: mp.mpf) -> float:
    """The largest double below the real number bound (bound itself is never a double here)."""
    x = float(bound)
    while mp.mpf(x) > bound:
        x = float(mp.mpf(x) - mp.mpf(2) ** (mp.floor(mp.log(abs(x), 2)) - 52))
    return x


def _smallest_above(bound: mp.mpf) -> float:
    return -_largest_below(-bound)


def coefficients() -> dict[str, list[float]]:
    with mp.workprec(PREC):
        reduced = mp.pi / 4 * mp.mpf(SIN_COS_REDUCED)
        half_ln2 = mp.log(2) / 2 * mp.mpf(SIN_COS_REDUCED)

        def sin_rest(z: mp.mpf) -> mp.mpf:
            h = mp.sqrt(z)
            return (mp.sin(h) - h) / (h * z)

        def cos_rest(z: mp.mpf) -> mp.mpf:
            return (mp.cos(mp.sqrt(z)) - 1 + z / 2) / (z * z)

        def exp_rest(r: mp.mpf) -> mp.mpf:
            return (mp.exp(r) - 1 - r) / (r * r)

        two_pi = float(2 * mp.pi)
        max_finite = (2 - mp.mpf(2) ** -52) * mp.mpf(2) ** 1023
        return {
            "sin": _fit(sin_rest, mp.mpf(0), reduced ** 2, TERMS["sin"]),
            "cos": _fit(cos_rest, mp.mpf(0), reduced ** 2, TERMS["cos"]),
            # an even number of Chebyshev nodes: none is r = 0, where exp_rest is 0/0
            "exp": _fit(exp_rest, -half_ln2, half_ln2, TERMS["exp"]),
            # pi/2 in two parts (the first k * part exact), and in four for x near a multiple of pi/2
            "pio2": split(mp.pi / 2, (33, 53)) + split(mp.pi / 2, (33, 33, 33, 53))[1:], "pi/4": [float(mp.pi / 4)],
            "2/pi": [float(2 / mp.pi)], "ln2": split(mp.log(2), (32, 53)), "1/ln2": [float(1 / mp.log(2))],
            # exp(x) rounds to a finite double up to here (below DBL_MAX plus half its ulp) ...
            "exp_max": [_largest_below(mp.log(max_finite + mp.mpf(2) ** 970))],
            # ... and to 0 below here (at most half the smallest subnormal)
            "exp_min": [_smallest_above(mp.log(mp.mpf(2) ** -1075))],
            # the wide reduction (|x| > 2^19): the remainder by 2pi rounded to double, then 2pi - that
            "2pi": [two_pi], "2pi-c": split(2 * mp.pi - mp.mpf(two_pi), (53, 53)),
        }


def main() -> None:
    constants = coefficients()
    for name, values in constants.items():
        print(f"{name:8s}", "  ".join(c_literal(v) for v in values))
    print(f"{'2pi*2^50':8s}", f"{int(constants['2pi'][0] * 2 ** 50):#x}ull")


if __name__ == "__main__":
    main()
