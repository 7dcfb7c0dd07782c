"""How the constants of templates/float_math.c.j2 (the float build's own sin, cos, exp) were made.

`python -m pvfc.codegen.float_math_fit` prints them as C99 hexadecimal float literals. The polynomials are
minimax fits of the relative error on a dense grid (Lawson's iteratively reweighted least squares), the coefficients
rounded to float one at a time, lowest order first, the higher ones refitted after each rounding. The
reduction constants are pi/2 and ln 2 split into parts with few significant bits, so that k * part is
exact in float for every k the reduction meets (and, for |x| > 8192, 2pi rounded to float and the rest of 2pi
in two floats). The template's constants are this script's output; the
accuracy of the C functions is checked in tests/test_float_math.py, not here.
"""
from __future__ import annotations

from collections.abc import Callable

import mpmath as mp
import numpy as np

mp.mp.prec = 120
SIN_COS_REDUCED = float(mp.pi / 4) * 1.0005   # |r| after the reduction, with room for k off by one at ties
EXP_REDUCED = float(mp.log(2) / 2) * 1.0005


def to_float32(v: float) -> float:
    return float(np.float32(v))


def split(value: mp.mpf, bits: tuple[int, ...], to: Callable[[float], float] = to_float32) -> list[float]:
    """value as a sum of floats (`to`: of doubles, with float) with the given numbers of significant bits (the
    last: a whole one)."""
    parts, rest = [], mp.mpf(value)
    for b in bits:
        e = int(mp.floor(mp.log(abs(rest), 2))) + 1 - b
        part = mp.nint(rest / mp.mpf(2) ** e) * mp.mpf(2) ** e
        parts.append(to(float(part)))
        rest -= mp.mpf(parts[-1])
    return parts


def lawson(cols: np.ndarray, b: np.ndarray, iterations: int = 400) -> np.ndarray:
    """The discrete minimax solution of cols c = b, by Lawson's weight updates on least squares."""
    w = np.full(len(b), 1.0 / len(b))
    norms = np.linalg.norm(cols, axis=0)
    for _ in range(iterations):
        sw = np.sqrt(w)[:, None]
        c = np.linalg.lstsq(cols / norms * sw, b * sw[:, 0], rcond=None)[0] / norms
        err = np.abs(cols @ c - b)
        w = w * err
        w /= w.sum()
    return c


def minimax(basis: Callable[[np.ndarray, int], np.ndarray], target: np.ndarray, scale: np.ndarray,
            x: np.ndarray, n: int) -> list[float]:
    """Float coefficients c minimising max |sum_i c_i basis(x, i) - target| / scale, rounded one by one."""
    fixed: list[float] = []
    for _ in range(n):
        free = n - len(fixed)
        rest = target - sum((c * basis(x, i) for i, c in enumerate(fixed)), np.zeros_like(x))
        cols = np.stack([basis(x, len(fixed) + i) / scale for i in range(free)], axis=1)
        fixed.append(float(np.float32(lawson(cols, rest / scale)[0])))
    return fixed


def coefficients() -> dict[str, list[float]]:
    two_pi = float(np.float32(float(2 * mp.pi)))
    r = np.linspace(1e-3, SIN_COS_REDUCED, 4000)
    # sin r = r + r^3 (s0 + s1 z + ...), relative error
    sin_target = np.array([float(mp.sin(v) - v) for v in r])
    s = minimax(lambda x, i: x ** 3 * (x * x) ** i, sin_target, np.sin(r), r, 4)
    # cos r = 1 - z/2 + z^2 (c0 + c1 z + ...), relative error
    cos_target = np.array([float(mp.cos(v) - 1 + mp.mpf(v) ** 2 / 2) for v in r])
    c = minimax(lambda x, i: x ** 4 * (x * x) ** i, cos_target, np.cos(r), r, 4)
    # exp r = 1 + r + r^2 (e0 + e1 r + ...), relative error
    re = np.linspace(-EXP_REDUCED, EXP_REDUCED, 4001)
    re = re[np.abs(re) > 1e-4]
    exp_target = np.array([float(mp.exp(v) - 1 - v) for v in re])
    e = minimax(lambda x, i: x ** (2 + i), exp_target, np.exp(re), re, 6)
    return {"sin": s, "cos": c, "exp": e,
            "pio2": split(mp.pi / 2, (11, 11, 11, 24)), "ln2": split(mp.log(2), (16, 24)),
            "2/pi": [float(np.float32(float(2 / mp.pi)))], "1/ln2": [float(np.float32(float(1 / mp.log(2))))],
            # the wide reduction (|x| > 8192): fmodf by 2pi rounded to float, then 2pi - that in two floats
            "2pi": [two_pi], "2pi-c": split(2 * mp.pi - mp.mpf(two_pi), (24, 24))}


def hex_literal(v: float) -> str:
    """A double as a C99 hexadecimal floating literal: 0x1.5555555555555p-3."""
    mantissa, exponent = float(v).hex().split("p")
    return f"{mantissa.rstrip('0').rstrip('.')}p{exponent}"


def c_literal(v: float) -> str:
    """A float as a C99 hexadecimal float literal with the f suffix: 0x1.555556p-3f."""
    return hex_literal(v) + "f"


def main() -> None:
    for name, values in coefficients().items():
        print(f"{name:6s}", "  ".join(c_literal(v) for v in values))


if __name__ == "__main__":
    main()
