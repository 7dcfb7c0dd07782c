"""The defaults of a converted CASPR model's [field] and [controller] (docs/caspr.md#the-defaults).

The first guess of the field is a small circle through the start (field_defaults): the probe the importer
builds the robot's model with before fit.fit_task chooses the circle that fits; Ebar comes from the field energy
V^T M V / 2 on the path and over a tube around it (tube_energy, choose_ebar), which works for any parallel
robot's circle, not only a converted one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pvfc.modeling.spec import RobotSpec

from .caspr_xml import CasprModel

if TYPE_CHECKING:
    from pvfc.modeling.controller import Controller

RADIUS_FRACTION = 0.05           # circle radius: this fraction of the anchors' bounding box ...
RADIUS_RANGE = (0.02, 0.5)       # ... clipped to this range, m
SPEED_PER_RADIUS = 0.5           # path speed, radii per second: one lap in 4 pi s
ORIENTATION_SIGMA = 0.3          # rad
EBAR_PROBE = 1.0                 # J, Ebar of the first design check (which only measures the field energy)
# Ebar (tube_energy): the field energy's maximum over a tube around the path
EBAR_TUBE_FACTOR = 1.25          # Ebar = this x the largest field energy in the tube, ...
EBAR_FACTOR = 1.5                # ... and at least this x the largest on the path and at the start
TUBE_PATH_POINTS = 36            # path points the tube is sampled at
TUBE_REACH = 2.0                 # the tube reaches this many sigma out of the path (and off its plane) ...
TUBE_INNER = 0.9                 # ... and inwards at most this fraction of the radius (the centre is singular)
TUBE_OFFSETS = 25                # in-plane offsets sampled along the normal, from inside to outside
TUBE_HEIGHTS = 17                # offsets off the plane (spatial), -TUBE_REACH sigma .. +TUBE_REACH sigma
TUBE_ANGLES = 9                  # orientation deviations per coordinate, -sigma_rot .. +sigma_rot
# [controller] apart from Ebar: (key, value, comment), the settings of the shipped parallel robots
CONTROLLER_DEFAULTS: tuple[tuple[str, float | str, str], ...] = (
    ("m_f", 1.0, "kg, flywheel inertia per axis"),
    ("gamma", 1.0, "nominal coupling gain"),
    ("gamma_mode", "adaptive", "clamped into the exact box interval"),
    ("period", 0.001, "s, control period"),
)


# --- the circle through the start ---------------------------------------------------------------------------

@dataclass(frozen=True)
class FieldDefaults:
    radius: float
    extent: float                   # the anchors' bounding-box size the radius comes from
    center: tuple[float, ...]
    sigma: float
    speed: float
    orientation: tuple[float, ...]  # () point mass, (theta,) planar, (alpha, beta, gamma) spatial


def field_defaults(model: CasprModel) -> FieldDefaults:
    """A small circle through the start: radius a fraction of the anchors' bounding box, centre the start
    minus the radius along x, sigma = radius, speed SPEED_PER_RADIUS radii per second, the start orientation
    as the target."""
    anchors = model.anchors()
    extent = max(max(a[i] for a in anchors) - min(a[i] for a in anchors) for i in range(model.space))
    low, high = RADIUS_RANGE
    radius = float(f"{min(max(RADIUS_FRACTION * extent, low), high):.3g}")  # 3 digits: a default, not data
    q = model.q_start
    center = (q[0] - radius,) + tuple(q[1:model.space])
    return FieldDefaults(radius=radius, extent=extent, center=center, sigma=radius,
                         speed=float(f"{SPEED_PER_RADIUS * radius:.3g}"), orientation=tuple(q[model.space:]))


# --- the field energy over a tube around the path -----------------------------------------------------------

@dataclass(frozen=True)
class TubeEnergy:
    """The largest field energy V^T M V / 2 that tube_energy found, and where."""
    energy: float               # J (inf if the energy is not finite somewhere in the tube)
    q: tuple[float, ...]        # the configuration (point, orientation) it was found at
    samples: int                # configurations evaluated


def tube_offsets(values: dict[str, float], space: int, offsets: int = TUBE_OFFSETS,
                 heights: int = TUBE_HEIGHTS) -> tuple[np.ndarray, np.ndarray]:
    """The tube's offsets from a point of the circle: d along the in-plane outward normal, in
    [-min(TUBE_INNER R, TUBE_REACH sigma), TUBE_REACH sigma], and (spatial) h along the plane's normal, in
    [-TUBE_REACH sigma, TUBE_REACH sigma]; each includes 0 (the path itself). A planar path has h = 0 only."""
    sigma, radius = values["sigma"], values["radius"]
    d = np.linspace(-min(TUBE_INNER * radius, TUBE_REACH * sigma), TUBE_REACH * sigma, offsets)
    h = np.linspace(-TUBE_REACH * sigma, TUBE_REACH * sigma, heights) if space == 3 else np.zeros(1)
    return np.unique(np.append(d, 0.0)), np.unique(np.append(h, 0.0))


def _field_energies(controller: Controller, p: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """V^T M V / 2 at each row of qs, one mapped call; inf where it is not finite."""
    n = len(qs)
    e = np.array(controller.field_function.map(n)(qs.T, np.repeat(p[:, None], n, axis=1))[2]).ravel()
    return np.where(np.isfinite(e), e, np.inf)


def tube_energy(spec: RobotSpec, controller: Controller | None = None, *, path_points: int = TUBE_PATH_POINTS,
                offsets: int = TUBE_OFFSETS, heights: int = TUBE_HEIGHTS, angles: int = TUBE_ANGLES) -> TubeEnergy:
    """The largest field energy V^T M V / 2 (Controller.field_function) over a tube around the circle of a
    parallel robot's spec, whose configuration is its coordinates, q = (point, orientation):

    1. at `path_points` points of the circle, every offset of tube_offsets (d in the plane, spatial: with
       every height h off it), at the orientation target;
    2. a platform, at each of those points on the path and at its worst offset of step 1: every combination
       of orientation deviations in [-sigma_rot, +sigma_rot], `angles` values per coordinate (both ends in).

    The field (docs/method.md) decays as exp(-delta^2) away from the path while its pull grows with delta, so
    its energy has a maximum, at about 0.7 sigma (and 0.7 sigma_rot) from the path: the tube holds it."""
    from pvfc.modeling.controller import Controller  # local imports: they need casadi, reading does not
    from pvfc.modeling.fields import ORIENTATION_PARAMS, SIGMA_ROT, field_class
    from pvfc.modeling.variables import parameter_vector_default

    if not spec.parallel or spec.field.kind != "circle":
        raise ValueError(f"tube_energy: a parallel robot's circle, got a {spec.kind} with a {spec.field.kind}")
    if controller is None:
        controller = Controller(spec)
    p = np.array(parameter_vector_default(spec), dtype=float)
    values = dict(spec.field.params)
    fcls = field_class("circle")
    points = fcls.path_points(values, path_points)                                     # (k, space)
    outward = np.array([fcls.path_offset(values, x, 1.0) - x for x in points])          # in-plane unit normals
    normal = np.zeros(spec.space)
    if spec.space == 3:
        normal = np.array([values["normal_x"], values["normal_y"], values["normal_z"]], dtype=float)
        normal /= np.linalg.norm(normal)
    d, h = tube_offsets(values, spec.space, offsets, heights)
    offset = d[:, None, None, None] * outward + h[None, :, None, None] * normal        # (d, h, k, space)
    positions = points + offset.reshape(-1, *outward.shape)                             # (d x h, k, space)
    target = np.array([values[fp.name] for fp in ORIENTATION_PARAMS.get(spec.kind, ())], dtype=float)
    qs = np.concatenate([positions, np.broadcast_to(target, positions.shape[:2] + target.shape)], axis=2)
    energies = _field_energies(controller, p, qs.reshape(-1, spec.nq)).reshape(qs.shape[:2])
    best, samples = (energies.max(), qs.reshape(-1, spec.nq)[int(np.argmax(energies))]), energies.size
    if target.size:
        # on the path and at each point's worst offset, every combination of orientation deviations
        worst = positions[np.argmax(energies, axis=0), np.arange(len(points))]
        bases = np.concatenate([points, worst])                                         # (2k, space)
        grid = np.linspace(-values[SIGMA_ROT.name], values[SIGMA_ROT.name], angles)
        turns = np.stack(np.meshgrid(*[grid] * target.size, indexing="ij"), axis=-1).reshape(-1, target.size)
        q_rot = np.concatenate([np.repeat(bases, len(turns), axis=0), np.tile(target + turns, (len(bases), 1))],
                               axis=1)
        e_rot = _field_energies(controller, p, q_rot)
        samples += e_rot.size
        if e_rot.max() > best[0]:
            best = (e_rot.max(), q_rot[int(np.argmax(e_rot))])
    return TubeEnergy(energy=float(best[0]), q=tuple(float(v) for v in best[1]), samples=samples)


# --- Ebar ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EbarChoice:
    """Ebar = EBAR_TUBE_FACTOR x the tube's field energy, at least EBAR_FACTOR x the path's, rounded up."""
    ebar: float
    path_energy: float  # the largest field energy on the path and at the start (the design check's), J
    tube: TubeEnergy

    @property
    def governed_by(self) -> str:
        return "tube" if EBAR_TUBE_FACTOR * self.tube.energy >= EBAR_FACTOR * self.path_energy else "path"


def choose_ebar(path_energy: float, tube: TubeEnergy) -> EbarChoice:
    """Ebar from the field energy: EBAR_TUBE_FACTOR x its largest value in the tube (tube_energy), never below
    EBAR_FACTOR x its largest on the path and at the start, rounded up to 3 significant digits."""
    energy = max(EBAR_TUBE_FACTOR * tube.energy, EBAR_FACTOR * path_energy)
    return EbarChoice(ebar=round_up(energy) if energy > 0.0 else EBAR_PROBE, path_energy=path_energy, tube=tube)


def round_up(x: float, digits: int = 3) -> float:
    """The smallest number of `digits` significant digits that is >= x (x > 0)."""
    value = float(f"{x:.{digits}g}")
    if value >= x:
        return value
    step = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    value = float(f"{math.ceil(x / step) * step:.{digits}g}")
    return value if value >= x else float(f"{(math.ceil(x / step) + 1) * step:.{digits}g}")
