"""Workspace map of a spec: where in the task plane the cables can hold the arm, and which gamma keeps the
tensions in their box along the path. What a designer needs in order to move anchors when the design check
fails (`pvfc workspace`).

- Over a grid of end-effector positions (2 links: the spec's elbow branch in closed form; more links:
  damped least squares from the neighbouring point): the zero-wrench tension margin, i.e. the largest s
  with a tension T in [T_min + s, T_max - s] and A(q) T = 0 (> 0: wrench closure with room to spare; the
  design check's figure), and the smallest singular value of A.
- Along the path, starting at rest (q' = 0, all of Ebar in the flywheel: the state of a start, where the
  coupling term is largest; once converged, q' = V(q) makes R qbar' = 0 and every gamma gives the same
  tensions): the exact box interval of gamma, whose intersection over the path is the fixed gain that keeps
  the box from a start anywhere on it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import ik_track, wrench_lp
from .controller import Controller
from .fields import field_class
from .spec import RobotSpec
from .start import orientation_target, start_configuration, two_link_ik
from .variables import parameter_slices, parameter_vector_default


@dataclass(frozen=True)
class WorkspaceMap:
    xs: np.ndarray          # grid columns [m]
    ys: np.ndarray          # grid rows [m]
    margin: np.ndarray      # (len(ys), len(xs)) zero-wrench tension margin [N]; NaN out of reach
    sigma_min: np.ndarray   # smallest singular value of A, same shape
    path: np.ndarray        # (k, 2) path points, (k, 3) for a spatial robot (plotted in x, y)
    path_margin: np.ndarray  # margin along the path [N]
    gamma_lo: np.ndarray    # box interval of gamma along the path (converged state)
    gamma_hi: np.ndarray
    anchors: np.ndarray     # (n, 2)
    attachments: np.ndarray  # (n, 2) attachment points at the start
    links: np.ndarray       # (nq + 1, 2) joint positions and the end effector at the start

    @property
    def gamma_range(self) -> tuple[float, float]:
        """The fixed gains inside the box at every path sample (lo > hi: none)."""
        return float(np.max(self.gamma_lo)), float(np.min(self.gamma_hi))


def _margins(structure, q: np.ndarray, T_min: np.ndarray, T_max: np.ndarray, gravity=None) -> tuple[float, float]:
    """(tension margin of holding the robot at rest, smallest singular value of A): at rest the cables deliver
    nothing (zero wrench) or, under gravity, the weight."""
    A = np.array(structure(q))
    if not np.all(np.isfinite(A)):
        return np.nan, np.nan
    load = np.zeros(A.shape[0]) if gravity is None else np.array(gravity(q)).ravel()
    margin = wrench_lp(A, load, T_min, T_max)
    return float(margin), float(np.linalg.svd(A, compute_uv=False)[-1])


def _solve(spec: RobotSpec, fk, jac, q_guess: np.ndarray, x: float, y: float) -> np.ndarray | None:
    """Joint angles reaching (x, y): the spec's elbow branch in closed form for 2 links, else damped
    least squares from the neighbouring solution. A parallel robot: its start configuration moved to (x, y)
    (height and orientation kept)."""
    if spec.parallel:
        q = q_guess.copy()
        q[:2] = (x, y)
        return q
    if spec.nq == 2:
        try:
            return two_link_ik(spec.links[0].length, spec.links[1].length, x, y, spec.start.elbow)
        except ValueError:
            return None
    q = ik_track(fk, jac, q_guess, np.array([[x, y]]), iters=40)[-1]
    return q if np.linalg.norm(np.array(fk(q)).ravel() - [x, y]) <= 1e-6 else None


def workspace_map(spec: RobotSpec, controller: Controller | None = None, grid: int = 41,
                  path_samples: int = 120) -> WorkspaceMap:
    if grid < 3:
        raise ValueError(f"grid must be at least 3 points per side, got {grid}")
    controller = controller or Controller(spec)
    fns = controller.model.functions()
    fk, jac, structure = fns["fk"], fns["jacobian"], fns["structure"]
    gravity = fns["gravity"] if spec.has_gravity else None
    T_min, T_max = np.array(spec.T_min), np.array(spec.T_max)
    q0 = start_configuration(spec)
    anchors = np.array([c.anchor for c in spec.cables], dtype=float)
    values = dict(spec.field.params)
    path = field_class(spec.field.kind).path_points(values, path_samples)

    # the grid covers the path, the anchors and the arm's reach
    reach = sum(link.length for link in spec.links)
    pts = np.vstack([path[:, :2], anchors[:, :2], [[-reach, -reach], [reach, reach]]])
    lo, hi = pts.min(axis=0) - 0.1, pts.max(axis=0) + 0.1
    xs, ys = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
    margin = np.full((grid, grid), np.nan)
    sigma = np.full((grid, grid), np.nan)
    x_start = np.array(fk(q0)).ravel()
    for i, y in enumerate(ys):
        q = q0.copy()
        for j, x in enumerate(xs):
            solved = _solve(spec, fk, jac, q, x, y)
            if solved is None:
                q = q0.copy()
                continue  # out of reach: left blank
            q = solved
            margin[i, j], sigma[i, j] = _margins(structure, q, T_min, T_max, gravity)

    if spec.parallel:  # the path in the coordinates themselves, at the orientation target
        qs = np.array([np.concatenate([x, orientation_target(spec)]) for x in path])
    else:
        qs = ik_track(fk, jac, q0, np.vstack([np.linspace(x_start, path[0], 20), path]))[20:]
    path_margin = np.array([_margins(structure, q, T_min, T_max, gravity)[0] for q in qs])
    gamma_lo, gamma_hi = _gamma_along(spec, controller, qs)

    attach = np.array(fns["attachments"](q0)).T
    # the arm's joints and tip, or a platform's outline through its attachment points (x, y)
    P = np.array(fns["points"](q0)).T if not spec.parallel else np.vstack([attach, attach[:1]])
    return WorkspaceMap(xs=xs, ys=ys, margin=margin, sigma_min=sigma, path=path, path_margin=path_margin,
                        gamma_lo=gamma_lo, gamma_hi=gamma_hi, anchors=anchors[:, :2], attachments=attach[:, :2],
                        links=P[:, :2])


def _gamma_along(spec: RobotSpec, controller: Controller, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box interval of gamma at each path configuration, at rest with all of Ebar in the flywheel."""
    p = np.array(parameter_vector_default(spec))
    sl = parameter_slices(spec)
    p[sl["energy_guard"]] = 0.0  # the state is exactly at Ebar: no correction wanted
    p[sl["flywheel_update"]] = 0.0
    m_f, Ebar, k = spec.controller.m_f, spec.controller.Ebar, spec.nf
    qf = np.full(k, np.sqrt(2.0 * Ebar / (m_f * k)))
    lo, hi = [], []
    for q in qs:
        out = controller.step(q=q, dq=np.zeros(spec.nq), qf=qf, Ef=-1.0, l_prev=np.zeros(spec.nt),
                              T_hold=np.zeros(spec.nt), h=spec.controller.period, p=p)
        lo.append(float(out["gamma_min"]))
        hi.append(float(out["gamma_max"]))
    return np.array(lo), np.array(hi)
