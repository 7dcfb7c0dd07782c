"""Desired task-space velocity fields (docs/method.md), pluggable by `[field] kind`.

A field maps the end-effector position x and its parameters to a desired planar velocity.
All fields here are built from a closed curve given as a level set: a signed distance d(x)
(negative inside) and the outward unit normal n(x). With g = exp(-d^2/sigma^2):
    V_xy = speed * ( -(2 d / sigma^2) g n  +  g (n_y, -n_x) )
i.e. attraction to the curve from both sides plus clockwise circulation along it.
Register a new kind by subclassing `LevelSetField` and adding it to `_KINDS`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from .spec import _Reader

# Keeps |e| differentiable at the centre without changing any double result farther than 1e-4 m from it.
_RHO_EPS2 = 1e-24


@dataclass(frozen=True)
class FieldParam:
    name: str  # identifier used in C structs, FMU variables and docs
    unit: str
    description: str


class LevelSetField:
    kind: str = ""
    params: tuple[FieldParam, ...] = ()
    positive: tuple[str, ...] = ()  # parameters that must be > 0 besides sigma

    # --- spec reading -------------------------------------------------------------------------
    @classmethod
    def read_params(cls, reader: "_Reader") -> tuple[tuple[str, float], ...]:
        raise NotImplementedError

    @classmethod
    def parameters_valid(cls, p: dict[str, ca.SX]) -> ca.SX:
        """1 where the run-time parameters describe a usable field (checked on every sample)."""
        ok = ca.logic_and(p["sigma"] > 0, p["speed"] >= 0)
        for name in cls.positive:
            ok = ca.logic_and(ok, p[name] > 0)
        return ok

    # --- symbolic geometry --------------------------------------------------------------------
    @classmethod
    def geometry(cls, x: ca.SX, p: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
        """Signed distance d (negative inside) and outward unit normal n at x."""
        raise NotImplementedError

    @classmethod
    def velocity(cls, x: ca.SX, p: dict[str, ca.SX]) -> ca.SX:
        d, n = cls.geometry(x, p)
        sigma2 = p["sigma"] ** 2
        g = ca.exp(-d * d / sigma2)
        v_normal = -(2.0 * d / sigma2) * g * n
        v_tangent = g * ca.vertcat(n[1], -n[0])
        return p["speed"] * (v_normal + v_tangent)

    # --- numeric helpers for design checks and metrics ----------------------------------------
    @classmethod
    def path_points(cls, values: dict[str, float], count: int) -> np.ndarray:
        """`count` points (count x 2) on the task path, in the clockwise direction of travel."""
        raise NotImplementedError

    @classmethod
    def path_offset(cls, values: dict[str, float], point: np.ndarray, offset: float) -> np.ndarray:
        """The point moved by `offset` along the outward normal (for the Ebar band scan)."""
        raise NotImplementedError


class CircleField(LevelSetField):
    kind = "circle"
    params = (
        FieldParam("center_x", "m", "circle centre, x"),
        FieldParam("center_y", "m", "circle centre, y"),
        FieldParam("radius", "m", "circle radius R"),
        FieldParam("sigma", "m", "width of the attraction band"),
        FieldParam("speed", "1", "speed factor s (1 = the paper)"),
    )
    positive = ("radius",)

    @classmethod
    def read_params(cls, reader):
        center = reader.vector("center", 2)
        values = (
            ("center_x", center[0]),
            ("center_y", center[1]),
            ("radius", reader.number("radius", low=0.0, low_open=True)),
            ("sigma", reader.number("sigma", low=0.0, low_open=True)),
            ("speed", reader.number("speed", 1.0, low=0.0, low_open=True)),
        )
        return values

    @classmethod
    def geometry(cls, x, p):
        e = x - ca.vertcat(p["center_x"], p["center_y"])
        rho = ca.sqrt(e[0] ** 2 + e[1] ** 2 + _RHO_EPS2)
        return rho - p["radius"], e / rho

    @classmethod
    def path_points(cls, values, count):
        t = -2.0 * math.pi * np.arange(count) / count
        return np.column_stack([values["center_x"] + values["radius"] * np.cos(t),
                                values["center_y"] + values["radius"] * np.sin(t)])

    @classmethod
    def path_offset(cls, values, point, offset):
        e = np.asarray(point) - np.array([values["center_x"], values["center_y"]])
        return point + offset * e / np.linalg.norm(e)


class EllipseField(LevelSetField):
    """Axis-aligned ellipse; d is the first-order distance phi/|grad phi| of phi = |E^-1 e| - 1."""

    kind = "ellipse"
    params = (
        FieldParam("center_x", "m", "ellipse centre, x"),
        FieldParam("center_y", "m", "ellipse centre, y"),
        FieldParam("radius_x", "m", "semi-axis along x"),
        FieldParam("radius_y", "m", "semi-axis along y"),
        FieldParam("sigma", "m", "width of the attraction band"),
        FieldParam("speed", "1", "speed factor s"),
    )
    positive = ("radius_x", "radius_y")

    @classmethod
    def read_params(cls, reader):
        center = reader.vector("center", 2)
        return (
            ("center_x", center[0]),
            ("center_y", center[1]),
            ("radius_x", reader.number("radius_x", low=0.0, low_open=True)),
            ("radius_y", reader.number("radius_y", low=0.0, low_open=True)),
            ("sigma", reader.number("sigma", low=0.0, low_open=True)),
            ("speed", reader.number("speed", 1.0, low=0.0, low_open=True)),
        )

    @classmethod
    def geometry(cls, x, p):
        # The normal is a derivative, so CasADi makes it: on a plain symbol (x itself is an expression
        # in q), then substituted.
        xs = ca.SX.sym("x_task", 2)
        e = xs - ca.vertcat(p["center_x"], p["center_y"])
        phi = ca.sqrt((e[0] / p["radius_x"]) ** 2 + (e[1] / p["radius_y"]) ** 2 + _RHO_EPS2) - 1.0
        grad = ca.gradient(phi, xs)
        norm = ca.sqrt(ca.sumsqr(grad))
        d, n = ca.substitute([phi / norm, grad / norm], [xs], [x])
        return d, n

    @classmethod
    def path_points(cls, values, count):
        t = -2.0 * math.pi * np.arange(count) / count
        return np.column_stack([values["center_x"] + values["radius_x"] * np.cos(t),
                                values["center_y"] + values["radius_y"] * np.sin(t)])

    @classmethod
    def path_offset(cls, values, point, offset):
        e = np.asarray(point) - np.array([values["center_x"], values["center_y"]])
        grad = np.array([e[0] / values["radius_x"] ** 2, e[1] / values["radius_y"] ** 2])
        return point + offset * grad / np.linalg.norm(grad)


_KINDS: dict[str, type[LevelSetField]] = {f.kind: f for f in (CircleField, EllipseField)}


def field_kinds() -> dict[str, type[LevelSetField]]:
    return dict(_KINDS)


def field_class(kind: str) -> type[LevelSetField]:
    try:
        return _KINDS[kind]
    except KeyError as exc:
        raise ValueError(f"unknown field kind {kind!r}; known: {', '.join(sorted(_KINDS))}") from exc
