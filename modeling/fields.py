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

import casadi as ca
import numpy as np

from .reader import Reader, euler_beta_problem

# Keeps |e| differentiable at the centre without changing any double result farther than 1e-4 m from it.
_RHO_EPS2 = 1e-24


@dataclass(frozen=True)
class FieldParam:
    name: str  # identifier used in C structs, FMU variables and docs
    unit: str
    description: str


class LevelSetField:
    kind: str = ""
    params: tuple[FieldParam, ...] = ()  # in the plane
    positive: tuple[str, ...] = ()  # parameters that must be > 0 besides sigma
    spaces: tuple[int, ...] = (2,)  # dimensions of the robot's space the path can live in

    @classmethod
    def params_for(cls, space: int) -> tuple[FieldParam, ...]:
        return cls.params

    # --- spec reading -------------------------------------------------------------------------
    @classmethod
    def read_params(cls, reader: Reader, space: int = 2) -> tuple[tuple[str, float], ...]:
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

    @classmethod
    def tube(cls, x: ca.SX, p: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX, ca.SX]:
        """For the parallel kinds: (delta^2, d(delta^2)/dx, unit tangent) at the task point x, with delta the
        distance to the path in units of sigma."""
        d, n = cls.geometry(x, p)
        sigma2 = p["sigma"] ** 2
        return d * d / sigma2, 2.0 * d * n / sigma2, ca.vertcat(n[1], -n[0])

    # --- numeric helpers for design checks and metrics ----------------------------------------
    @classmethod
    def path_points(cls, values: dict[str, float], count: int) -> np.ndarray:
        """`count` points (count x 2) on the task path, in the clockwise direction of travel."""
        raise NotImplementedError

    @classmethod
    def path_offset(cls, values: dict[str, float], point: np.ndarray, offset: float | np.ndarray) -> np.ndarray:
        """The point moved by `offset` along the outward normal (for the Ebar band scan); for an array of k
        offsets, the k points (k x dim), each bit for bit the scalar offset's."""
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
    spaces = (2, 3)
    params_3d = (
        FieldParam("center_x", "m", "circle centre, x"),
        FieldParam("center_y", "m", "circle centre, y"),
        FieldParam("center_z", "m", "circle centre, z"),
        FieldParam("normal_x", "1", "normal of the circle's plane, x (normalised inside; travel is clockwise "
                   "seen from its tip)"),
        FieldParam("normal_y", "1", "normal of the circle's plane, y"),
        FieldParam("normal_z", "1", "normal of the circle's plane, z"),
    ) + params[2:]

    @classmethod
    def params_for(cls, space):
        return cls.params if space == 2 else cls.params_3d

    @classmethod
    def read_params(cls, reader, space=2):
        center = reader.vector("center", space)
        values: tuple[tuple[str, float], ...] = tuple(zip(("center_x", "center_y", "center_z"), center))
        if space == 3:
            normal = reader.vector("normal", 3, [0.0, 0.0, 1.0])
            if math.sqrt(sum(v * v for v in normal)) < 1e-6:
                reader.fail(f"must be a non-zero vector, got {list(normal)}", "normal")
            values += tuple(zip(("normal_x", "normal_y", "normal_z"), normal))
        values += (
            ("radius", reader.number("radius", low=0.0, low_open=True)),
            ("sigma", reader.number("sigma", low=0.0, low_open=True)),
            ("speed", reader.number("speed", 1.0, low=0.0, low_open=True)),
        )
        return values

    @classmethod
    def parameters_valid(cls, p):
        ok = super().parameters_valid(p)
        if "normal_x" in p:
            ok = ca.logic_and(ok, p["normal_x"] ** 2 + p["normal_y"] ** 2 + p["normal_z"] ** 2 > 1e-12)
        return ok

    @classmethod
    def tube(cls, x, p):
        if x.shape[0] == 2:
            return super().tube(x, p)
        # distance to a circle in space: d in its plane, h off it; u the in-plane outward direction
        normal = ca.vertcat(p["normal_x"], p["normal_y"], p["normal_z"])
        normal = normal / ca.sqrt(ca.sumsqr(normal))
        e = x - ca.vertcat(p["center_x"], p["center_y"], p["center_z"])
        h = ca.dot(e, normal)
        e_plane = e - h * normal
        rho = ca.sqrt(ca.sumsqr(e_plane) + _RHO_EPS2)
        u = e_plane / rho
        d = rho - p["radius"]
        sigma2 = p["sigma"] ** 2
        return (d * d + h * h) / sigma2, 2.0 * (d * u + h * normal) / sigma2, ca.cross(u, normal)

    @classmethod
    def geometry(cls, x, p):
        e = x - ca.vertcat(p["center_x"], p["center_y"])
        rho = ca.sqrt(e[0] ** 2 + e[1] ** 2 + _RHO_EPS2)
        return rho - p["radius"], e / rho

    @classmethod
    def path_points(cls, values, count):
        t = -2.0 * math.pi * np.arange(count) / count
        if "center_z" in values:
            centre, e1, e2 = plane_basis(values)
            return centre + values["radius"] * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
        return np.column_stack([values["center_x"] + values["radius"] * np.cos(t),
                                values["center_y"] + values["radius"] * np.sin(t)])

    @classmethod
    def path_offset(cls, values, point, offset):
        point = np.asarray(point, dtype=float)
        if "center_z" in values:
            centre, _, _ = plane_basis(values)
            normal = _unit_normal(values)
            e = point - centre
            e = e - np.dot(e, normal) * normal
        else:
            e = point - np.array([values["center_x"], values["center_y"]])
        return point + np.multiply.outer(offset, e) / np.linalg.norm(e)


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
    def read_params(cls, reader, space=2):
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
        return point + np.multiply.outer(offset, grad) / np.linalg.norm(grad)


_KINDS: dict[str, type[LevelSetField]] = {f.kind: f for f in (CircleField, EllipseField)}


def _unit_normal(values: dict[str, float]) -> np.ndarray:
    n = np.array([values["normal_x"], values["normal_y"], values["normal_z"]], dtype=float)
    return n / np.linalg.norm(n)


def plane_basis(values: dict[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre and an orthonormal basis (e1, e2) of the circle's plane with e1 x e2 = n; e1 is the x axis
    projected into the plane (the y axis where the normal is along x), so a circle in the xy plane starts at
    +x like the planar one and runs clockwise seen from the tip of n."""
    n = _unit_normal(values)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = a - np.dot(a, n) * n
    e1 /= np.linalg.norm(e1)
    centre = np.array([values["center_x"], values["center_y"], values["center_z"]], dtype=float)
    return centre, e1, np.cross(n, e1)


# --- the rest of a platform's configuration: its orientation, attracted to a constant target -------------
ORIENTATION_PARAMS = {
    "planar_platform": (FieldParam("theta_target", "rad", "target platform angle theta"),),
    "spatial_platform": (FieldParam("alpha_target", "rad", "target XYZ Euler angle alpha"),
                         FieldParam("beta_target", "rad", "target XYZ Euler angle beta"),
                         FieldParam("gamma_target", "rad", "target XYZ Euler angle gamma")),
}
SIGMA_ROT = FieldParam("sigma_rot", "rad", "width of the orientation attraction")
_SPEC_KEYS = {"center_x": "center", "center_y": "center", "center_z": "center", "normal_x": "normal",
              "normal_y": "normal", "normal_z": "normal", "theta_target": "orientation",
              "alpha_target": "orientation", "beta_target": "orientation", "gamma_target": "orientation",
              "sigma_rot": "orientation_sigma"}


def spec_key(name: str) -> str:
    """The [field] key of the spec a field parameter comes from."""
    return _SPEC_KEYS.get(name, name)


def read_orientation(reader: Reader, kind: str) -> tuple[tuple[str, float], ...]:
    """[field] orientation (the target) and orientation_sigma of a platform; nothing for the other kinds."""
    targets = ORIENTATION_PARAMS.get(kind, ())
    if not targets:
        return ()
    if len(targets) == 1:
        values: tuple[float, ...] = (reader.number("orientation", 0.0),)
    else:
        values = reader.vector("orientation", len(targets), [0.0] * len(targets))
    problem = euler_beta_problem(values[1]) if kind == "spatial_platform" else None
    if problem:
        reader.fail(problem, "orientation")
    sigma = reader.number("orientation_sigma", 0.5, low=0.0, low_open=True)
    return tuple((fp.name, v) for fp, v in zip(targets, values)) + ((SIGMA_ROT.name, sigma),)


def field_params(spec) -> tuple[FieldParam, ...]:
    """The field's run-time parameters of a robot, in the order of the parameter vector."""
    extra = ORIENTATION_PARAMS.get(spec.kind, ())
    return field_class(spec.field.kind).params_for(spec.space) + (extra + (SIGMA_ROT,) if extra else ())


def all_field_params() -> dict[str, FieldParam]:
    """Every field parameter of every kind, by name."""
    out: dict[str, FieldParam] = {}
    for cls in _KINDS.values():
        for space in cls.spaces:
            out.update({fp.name: fp for fp in cls.params_for(space)})
    for params in ORIENTATION_PARAMS.values():
        out.update({fp.name: fp for fp in params})
    out[SIGMA_ROT.name] = SIGMA_ROT
    return out


def configuration_velocity(spec, x: ca.SX, rest: ca.SX, p: dict[str, ca.SX]) -> ca.SX:
    """The field of a parallel robot in its generalised coordinates (docs/method.md): the level-set field of
    the closed curve {x on the path, orientation = target}, with the distance
    delta^2 = dist(x, path)^2 / sigma^2 + |rest - target|^2 / sigma_rot^2 and g = exp(-delta^2):
        V = speed g ( -d(delta^2)/d(x, rest) + (tangent, 0) ).
    Without orientation (a point mass) this is the serial arm's task-space field."""
    delta2, grad, tangent = field_class(spec.field.kind).tube(x, p)
    targets = ORIENTATION_PARAMS.get(spec.kind, ())
    if targets:
        err = rest - ca.vertcat(*[p[fp.name] for fp in targets])
        s2 = p[SIGMA_ROT.name] ** 2
        delta2 = delta2 + ca.sumsqr(err) / s2
        grad_rest, tangent_rest = 2.0 * err / s2, ca.SX.zeros(len(targets))
        grad, tangent = ca.vertcat(grad, grad_rest), ca.vertcat(tangent, tangent_rest)
    return p["speed"] * ca.exp(-delta2) * (tangent - grad)


def path_distance(spec, x: ca.SX, p: dict[str, ca.SX]) -> ca.SX:
    """Distance of the task point to the path (signed for planar paths: negative inside)."""
    fcls = field_class(spec.field.kind)
    if x.shape[0] == 2:
        return fcls.geometry(x, p)[0]
    delta2, _, _ = fcls.tube(x, p)
    return ca.sqrt(delta2) * p["sigma"]


def field_kinds() -> dict[str, type[LevelSetField]]:
    return dict(_KINDS)


def field_class(kind: str) -> type[LevelSetField]:
    try:
        return _KINDS[kind]
    except KeyError as exc:
        raise ValueError(f"unknown field kind {kind!r}; known: {', '.join(sorted(_KINDS))}") from exc


# The path size of the reference robot, the seed (a circle of 0.5 m): tolerances in m that scale with the path
# are written as their value for it times path_size / REFERENCE_PATH_SIZE.
REFERENCE_PATH_SIZE = 0.5  # m


def path_size(values) -> float:
    """The size of the path [m] from the field's parameter values (a mapping by name): its largest radius
    (a circle's radius, an ellipse's larger semi-axis)."""
    radii = [float(v) for k, v in dict(values).items() if k.startswith("radius")]
    return max(radii) if radii else REFERENCE_PATH_SIZE
