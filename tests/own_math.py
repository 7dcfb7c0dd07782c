"""What tests/test_float_math.py and tests/test_double_math.py share: the generated functions called from a test
library over numpy arrays, and distances in units in the last place of either precision."""
from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pvfc.codegen.cbuild import BuildOptions, compile_shared

EMBEDDED_WARNINGS = ("-Wdouble-promotion", "-Wconversion", "-Wshadow", "-Wcast-qual")
_BITS = {np.dtype(np.float32): (np.int32, 0x7FFFFFFF), np.dtype(np.float64): (np.int64, 0x7FFFFFFFFFFFFFFF)}
_CTYPE = {np.dtype(np.float32): ctypes.c_float, np.dtype(np.float64): ctypes.c_double}


def c_functions(sources: dict[str, str], directory: Path, wrapper: str, symbols: list[str], dtype,
                what: str) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """{symbol: f(array) -> array} for the `symbols` of `wrapper` (C: void symbol(const T *x, T *y, int n)),
    compiled with the controller's `sources` under the embedded warning set."""
    dtype = np.dtype(dtype)
    for name, text in sources.items():
        (directory / name).write_text(text)
    (directory / "wrapper.c").write_text(wrapper)
    lib = ctypes.CDLL(str(compile_shared(["wrapper.c"], directory / "lib.so", directory, what, BuildOptions(),
                                         ("-I.", *EMBEDDED_WARNINGS))))
    ptr = ctypes.POINTER(_CTYPE[dtype])

    def wrap(symbol: str) -> Callable[[np.ndarray], np.ndarray]:
        f = getattr(lib, symbol)
        f.argtypes, f.restype = [ptr, ptr, ctypes.c_int], None

        def call(x: np.ndarray) -> np.ndarray:
            x = np.ascontiguousarray(x, dtype=dtype)
            y = np.empty_like(x)
            f(x.ctypes.data_as(ptr), y.ctypes.data_as(ptr), len(x))
            return y
        return call
    return {symbol: wrap(symbol) for symbol in symbols}


def ordered(y: np.ndarray) -> np.ndarray:
    """float32 or float64 -> int64 that counts the values of that precision: the difference of two is their
    distance in ulps (-0 == +0)."""
    y = np.asarray(y)
    signed, magnitude = _BITS[y.dtype]
    i = y.view(signed).astype(np.int64)
    return np.where(i < 0, -(i & magnitude), i)


def ulp_error(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(ordered(got) - ordered(ref))


def neighbours(x: np.ndarray, n: int = 3) -> np.ndarray:
    """x and the n values of its precision on each side of every element."""
    inf = np.array(np.inf, dtype=x.dtype)
    out, lo, hi = [x], x.copy(), x.copy()
    for _ in range(n):
        lo, hi = np.nextafter(lo, -inf), np.nextafter(hi, inf)
        out += [lo, hi]
    return np.concatenate(out)


def misplaced_constants(template: str, coefficients: dict[str, list[float]],
                        c_literal: Callable[[float], str]) -> list[str]:
    """The fit script's constants that the template lacks, holds more than once (the order would then be
    ambiguous) or holds out of the script's order (a polynomial's coefficients lowest degree first, a split
    constant's parts leading part first), each as "name: literal"."""
    out = []
    for name, values in coefficients.items():
        at = -1
        for v in values:
            literal = c_literal(v)
            at = template.find(literal, at + 1)
            if at < 0 or template.count(literal) != 1:
                out.append(f"{name}: {literal}")
                break
    return out


def swapped(template: str, first: str, second: str) -> str:
    """The template with two literals' places exchanged (the order check must see it)."""
    mark = "\0"
    return template.replace(first, mark).replace(second, first).replace(mark, second)


def checked_template_constants(template: str, fit) -> tuple[dict[str, list[float]], str]:
    """Assert that the fit script `fit` (its coefficients() and c_literal) made the constants of the codegen template
    `template` (a file name), each once and in the script's order, and that the check sees two of sin's coefficients
    exchanged; returns the script's constants and the template's text."""
    import pvfc.codegen

    text = (Path(pvfc.codegen.__file__).parent / "templates" / template).read_text()
    made = fit.coefficients()
    assert not misplaced_constants(text, made, fit.c_literal)
    sin = [fit.c_literal(v) for v in made["sin"]]
    assert misplaced_constants(swapped(text, sin[0], sin[1]), made, fit.c_literal)
    return made, text
