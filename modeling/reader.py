"""Typed access to the tables of a TOML file (a spec, a scenario file), and what the spec and the fields both
read with it: SpecError, the XYZ Euler angles' limit.

The bottom of the spec layer: modeling.fields reads its [field] keys with a Reader, and modeling.spec
(above both) parses the whole file; neither needs the other's module to load.
"""
from __future__ import annotations

import math
from typing import Any

# XYZ Euler angles are singular at beta = +-pi/2; a start or orientation target with |beta| above this is refused.
EULER_BETA_MAX = 1.3  # rad, about 74.5 degrees


class SpecError(ValueError):
    """A robot specification that cannot be used; the message names the key and the value."""


def euler_beta_problem(beta: float, label: str = "beta") -> str | None:
    """Why an XYZ Euler angle beta is refused (too near the singularity at +-pi/2), or None."""
    if abs(beta) <= EULER_BETA_MAX:
        return None
    return (f"{label} = {beta:g} rad is within {math.pi / 2 - EULER_BETA_MAX:.2f} rad of the XYZ Euler angles' "
            f"singularity at +-pi/2 (|beta| <= {EULER_BETA_MAX:g} rad)")


class Reader:
    """Typed access to one TOML table that remembers where it is, for error messages."""

    def __init__(self, source: str, where: str, table: Any):
        self.source = source
        self.where = where
        if not isinstance(table, dict):
            self.fail(f"must be a table, got {table!r}")
        self.table = table
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def fail(self, message: str, name: str | None = None) -> None:
        where = self.key(name) if name is not None else (self.where or "<top level>")
        raise SpecError(f"{self.source}: {where}: {message}")

    def raw(self, name: str, default: Any = ...) -> Any:
        self.used.add(name)
        if name not in self.table:
            if default is ...:
                self.fail("missing required key", name)
            return default
        return self.table[name]

    def number(self, name: str, default: Any = ..., *, low: float | None = None,
               low_open: bool = False, high: float | None = None) -> float:
        value = self.raw(name, default)
        return self._check_number(name, value, low, low_open, high)

    def _check_number(self, name: str, value: Any, low, low_open, high) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"must be a number, got {value!r}", name)
        try:
            value = float(value)
        except OverflowError:  # a TOML integer beyond 1.8e308
            digits = len(str(abs(value)))
            self.fail(f"must be finite, got an integer of {digits} digits (beyond the range of a float)", name)
        if not math.isfinite(value):
            self.fail(f"must be finite, got {value!r}", name)
        if low is not None and (value < low or (low_open and value == low)):
            self.fail(f"must be {'>' if low_open else '>='} {low:g}, got {value:g}", name)
        if high is not None and value > high:
            self.fail(f"must be <= {high:g}, got {value:g}", name)
        return value

    def vector(self, name: str, size: int | None, default: Any = ...) -> tuple[float, ...]:
        value = self.raw(name, default)
        if value is None:
            return None  # type: ignore[return-value]
        if not isinstance(value, list):
            self.fail(f"must be a list of numbers, got {value!r}", name)
        if size is not None and len(value) != size:
            self.fail(f"must have {size} entries, got {len(value)} ({value!r})", name)
        return tuple(self._check_number(f"{name}[{i}]", v, None, False, None) for i, v in enumerate(value))

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            self.fail(f"must be a string, got {value!r}", name)
        if choices is not None and value not in choices:
            self.fail(f"must be one of {', '.join(choices)}; got {value!r}", name)
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            self.fail(f"must be true or false, got {value!r}", name)
        return value

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            self.fail(f"unknown key(s) {', '.join(unknown)} (typo?)")
