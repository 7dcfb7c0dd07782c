"""Fit a task to a parallel robot: the circle, its speed and the control period the design check accepts with a
margin (docs/caspr.md#the-path-the-importer-chooses).

The search, in the order a user would try it by hand:

1. The start alone: a tiny circle through it (FIT_PROBE x the workspace size) must already pass every check the
   path needs (below); otherwise no path fits, and the error names the check and its margin at the start.
2. The radius: from a workspace-size guess (RADIUS_GUESS x the anchors' smallest extent in the path's plane)
   down by RADIUS_SHRINK per try, the first radius at which a circle through the start, its centre in one of the
   plane's four axis directions from it (the one towards the anchors' middle first), passes with the margin.
3. The speed: from SPEED_START radians per second of the circle's angular rate up by SPEED_GROW per try, to at
   most SPEED_MAX rad/s and SPEED_MAX_LINEAR m/s, while the checks still pass with the margin.
4. The period: the longest of 1, 2, 5 x 10^k s, at most PERIOD_MAX, with h x the fastest rate of the
   held-tension dynamics on the path (the design check's sampling figure) at most SAMPLING_TARGET.

The checks (modeling.checks, sampled at FIT_SAMPLES points of the path): the structure matrix of full rank; wrench
closure where nothing but the cables holds the robot (no gravity along the motion); a tension inside the box that
delivers gravity plus the field's load (wrench feasibility); the law's own tension inside the box; a finite field
energy. The margin a tension must keep from its limits: FIT_MARGIN x the narrowest box (T_max - T_min), or
FIT_KEEP x the margin the start itself has, whichever is smaller (a suspended robot's start may sit close to its
limits: the path must not come closer than about half of that). The full design check then runs on the result
(caspr.convert); an override (--radius, --speed, --period) replaces its step.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pvfc.modeling.spec import FieldSpec, RobotSpec

if TYPE_CHECKING:
    from pvfc.modeling.controller import Controller

RADIUS_GUESS = 0.25        # first radius: this x the anchors' smallest extent in the path's plane
RADIUS_SHRINK = 0.8        # each further try
RADIUS_MIN = 0.005         # the last try: this x that extent (below it, no path fits)
FIT_PROBE = 0.002          # the start's own check: a circle of this x the extent
SPEED_START = 0.5          # rad/s of the circle's angular rate (0.5: one lap in 4 pi s)
SPEED_GROW = 1.25
SPEED_MAX = 1.0            # rad/s: one lap in 2 pi s at most
SPEED_MAX_LINEAR = 1.0     # m/s at most
FIT_MARGIN = 0.05          # of the narrowest tension box
FIT_KEEP = 0.5             # of the start's own margin
FIT_SAMPLES = 24           # path points each try checks ...
VERIFY_SAMPLES = (90, 360)  # ... and a circle that passes, at the design check's own points, before it is chosen
PERIOD_MAX = 0.001         # s: the shipped robots' 1 kHz
# The field's width sigma, per radius. The closed loop's steady distance to the path grows about as sigma^2
# (measured on MACARM's fitted 0.374 m circle: sigma = R 4.5 mm, R/2 1.13 mm, 0.27 R 0.32 mm; "tracks the path"
# allows 1 % of the radius): a third of the radius tracks, and keeps the field's energy in the tube moderate.
SIGMA_PER_RADIUS = 1.0 / 3.0
SAMPLING_TARGET = 0.05     # h x the fastest held-tension rate (the design check warns above it)


class NoPathFits(ValueError):
    """No circle passes the checks; the message names the check, where, and by how much."""


@dataclass(frozen=True)
class Check:
    """One try's figures: the smallest tension margins on the path [N], and what failed (check names)."""
    wrench_margin: float
    law_margin: float
    sampling: float                 # h x the fastest held-tension rate at the spec's period
    failed: tuple[str, ...]         # names of the checks that failed, with their figures
    closure_required: bool

    def passes(self, margin: float) -> bool:
        return not self.failed and self.wrench_margin >= margin and self.law_margin >= margin

    def why(self, margin: float) -> str:
        if self.failed:
            return "; ".join(self.failed)
        out = []
        if self.wrench_margin < margin:
            out.append(f"wrench feasibility: the best tension keeps {self.wrench_margin:.3g} N from its limits "
                       f"(the margin asked: {margin:.3g} N)")
        if self.law_margin < margin:
            out.append(f"the law's tension distribution keeps {self.law_margin:.3g} N from the limits "
                       f"(the margin asked: {margin:.3g} N)" if self.law_margin >= 0.0 else
                       f"the law's tension distribution leaves [T_min, T_max] by {-self.law_margin:.3g} N")
        return "; ".join(out)


@dataclass(frozen=True)
class Fit:
    """The task chosen (field values of the spec's circle, and the period) and how."""
    radius: float
    center: tuple[float, ...]
    normal: tuple[float, ...]       # (0, 0, 1)-like for a spatial robot, () planar
    speed: float
    period: float
    margin: float                   # the tension margin the search asked for [N]
    check: Check                    # the chosen path's figures (FIT_SAMPLES points)
    start: Check                    # the start's own
    extent: float                   # the workspace size the first radius came from [m]
    tries: int                      # circles checked
    margin_why: str                 # why each choice: for the spec's comments and the import's printout
    radius_why: str
    speed_why: str
    period_why: str

    @property
    def sigma(self) -> float:
        """The field's width [m] (SIGMA_PER_RADIUS of the radius, to 3 digits as the spec writes it)."""
        return _digits(SIGMA_PER_RADIUS * self.radius)

    @property
    def how(self) -> tuple[str, ...]:
        return (f"tension margin {self.margin:.4g} N: {self.margin_why}",
                f"radius {self.radius:g} m: {self.radius_why}",
                f"speed {self.speed:g} m/s ({self.speed / self.radius:.3g} rad/s): {self.speed_why}",
                f"period {self.period:g} s: {self.period_why}")


def nice_floor(x: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above x (x > 0)."""
    k = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0 ** k <= x * (1.0 + 1e-12):
            return float(f"{m * 10.0 ** k:.1g}")
    return float(f"{10.0 ** (k - 1) * 5.0:.1g}")


# Ebar of the tries: the field's load (Controller.load_function) does not depend on Ebar once Ebar exceeds the
# field energy (the flywheel's share cancels on the field), and Ebar is chosen for the path afterwards.
EBAR_TRY = 1e6  # J


def _with(spec: RobotSpec, values: dict[str, float]) -> RobotSpec:
    """The spec with some field values replaced and Ebar = EBAR_TRY: the same robot, so the same Controller."""
    params = tuple((k, float(values.get(k, v))) for k, v in spec.field.params)
    return dataclasses.replace(spec, field=FieldSpec(kind=spec.field.kind, params=params),
                               controller=dataclasses.replace(spec.controller, Ebar=EBAR_TRY))


def evaluate(spec: RobotSpec, controller: Controller, samples: int = FIT_SAMPLES,
             path_samples: int | None = None) -> Check:
    """The design check's path checks that a radius or a speed can fail, at `samples` points of a path of
    `path_samples` (default: `samples`). With 90 of 360 they are the design check's own points
    (design_report's closure_samples and path_samples)."""
    from pvfc.modeling import checks

    path_samples = path_samples or samples
    ctx = checks._walk_path(spec, controller, path_samples)
    failed: list[str] = []
    energies = np.array([float(ctx.field(q, ctx.p)[2]) for q in ctx.qs])
    if not np.all(np.isfinite(energies)):
        failed.append("field energy: V^T M V/2 is not finite on the path (a singular M or field centre)")
    cl = checks._closure(ctx, path_samples, samples)
    closure_required = not checks._gravity_acts(ctx)
    if cl.rank_fails:
        failed.append(f"rank: the structure matrix A loses full row rank (or a cable has zero length) at "
                      f"{len(cl.rank_fails)} of {samples} points")
    elif closure_required and cl.fails:
        failed.append(f"wrench closure (required: no gravity along the motion) is lost at {len(cl.fails)} of "
                      f"{samples} points")
    wr = checks._wrench(ctx, controller, samples)
    return Check(wrench_margin=float(wr.margin), law_margin=float(wr.law_margin), sampling=float(wr.sampling),
                 failed=tuple(failed), closure_required=closure_required)


def _plane(spec: RobotSpec) -> tuple[np.ndarray, list[np.ndarray]]:
    """The circle's normal (spatial: along gravity, else z) and the plane's two axis directions."""
    if spec.space == 2:
        return np.zeros(0), [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    g = np.array(spec.gravity, dtype=float)
    normal = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0.0 else np.array([0.0, 0.0, 1.0])
    normal = np.where(np.abs(normal) < 1e-15, 0.0, normal) + 0.0
    # the base axis most perpendicular to the normal, projected into the plane, and the one across it
    axis = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = axis - (axis @ normal) * normal
    u /= np.linalg.norm(u)
    return normal, [u, np.cross(normal, u)]


def _extent(spec: RobotSpec, directions: list[np.ndarray]) -> float:
    """The anchors' smallest extent along the plane's two axis directions [m]."""
    anchors = np.array([c.anchor for c in spec.cables], dtype=float)
    return float(min(np.ptp(anchors @ d) for d in directions))


def _circle(spec: RobotSpec, start: np.ndarray, direction: np.ndarray, radius: float, speed: float,
            normal: np.ndarray) -> dict[str, float]:
    center = start + radius * direction
    values = {"radius": radius, "sigma": _digits(SIGMA_PER_RADIUS * radius), "speed": speed}
    for name, v in zip(("center_x", "center_y", "center_z"), center):
        values[name] = float(v)
    for name, v in zip(("normal_x", "normal_y", "normal_z"), normal):
        values[name] = float(v)
    return values


def _digits(x: float) -> float:
    return float(f"{x:.3g}")


def fit_task(spec: RobotSpec, controller: Controller, *, radius: float | None = None, speed: float | None = None,
             period: float | None = None) -> Fit:
    """Choose the circle through the start, its speed and the period (module docstring); NoPathFits naming the
    check if none passes. The overrides fix their step."""
    from pvfc.modeling.start import start_configuration

    if not spec.parallel or spec.field.kind != "circle":
        raise ValueError(f"fit_task: a parallel robot's circle, got a {spec.kind} with a {spec.field.kind}")
    start = np.array(start_configuration(spec)[: spec.space], dtype=float)
    normal, axes = _plane(spec)
    extent = _extent(spec, axes)
    box = float(min(hi - lo for lo, hi in zip(spec.T_min, spec.T_max)))
    middle = np.mean(np.array([c.anchor for c in spec.cables], dtype=float), axis=0)
    towards = middle - start
    if spec.space == 3:
        towards -= (towards @ normal) * normal
    directions = [d * s for d in axes for s in (-1.0, 1.0)]
    if np.linalg.norm(towards) > 0.01 * extent:
        directions.sort(key=lambda d: -float(d @ towards))
    tries = 0

    def check(r: float, v: float, d: np.ndarray, fine: bool = False) -> Check:
        nonlocal tries
        tries += 1
        candidate = _with(spec, _circle(spec, start, d, r, v, normal))
        return evaluate(candidate, controller, *VERIFY_SAMPLES) if fine else evaluate(candidate, controller)

    def rate(r: float) -> float:
        return speed if speed is not None else _digits(min(SPEED_START * r, SPEED_MAX_LINEAR))

    # 1. the start alone
    r_probe = radius if radius is not None else _digits(FIT_PROBE * extent)
    at_start = check(r_probe, rate(r_probe), directions[0])
    start_margin = min(at_start.wrench_margin, at_start.law_margin)
    if at_start.failed or not start_margin > 0.0:
        raise NoPathFits(f"no path fits: even a circle of {r_probe:g} m through the start fails "
                         f"{at_start.why(0.0)}")
    margin = min(FIT_MARGIN * box, FIT_KEEP * start_margin)
    margin_why = (f"the smaller of {FIT_MARGIN:g} x the narrowest tension box ({box:.4g} N) and {FIT_KEEP:g} x the "
                  f"start's own (wrench feasibility {at_start.wrench_margin:.4g} N, the law's tension "
                  f"{at_start.law_margin:.4g} N)")

    # 2. the radius
    radii = ([radius] if radius is not None else
             [_digits(RADIUS_GUESS * extent * RADIUS_SHRINK ** k)
              for k in range(int(math.log(RADIUS_MIN / RADIUS_GUESS) / math.log(RADIUS_SHRINK)) + 1)])
    chosen: tuple[float, np.ndarray, Check] | None = None
    last = ""
    for r in radii:
        passing = []
        for d in directions:
            c = check(r, rate(r), d)
            if c.passes(margin):
                passing.append((min(c.wrench_margin, c.law_margin), d, c))
            else:
                last = c.why(margin)
        for _, d, _ in sorted(passing, key=lambda t: -t[0]):  # the best first, then at the design check's points
            c = check(r, rate(r), d, fine=True)
            if c.passes(margin):
                chosen = (r, d, c)
                break
            last = c.why(margin) + f" (at {VERIFY_SAMPLES[0]} points)"
        if chosen is not None:
            break
    if chosen is None:
        what = f"the circle of --radius {radius:g} m" if radius is not None else (
            f"no circle through the start from {radii[0]:g} m down to {radii[-1]:g} m ({len(radii)} radii, 4 "
            f"directions each)")
        raise NoPathFits(f"no path fits: {what} passes with a tension margin of {margin:.3g} N; the last one "
                         f"tried: {last}")
    r, d, c = chosen
    radius_why = ("--radius" if radius is not None else
                  f"the largest of {radii[0]:g} m ({RADIUS_GUESS:g} x the anchors' smallest extent in the plane, "
                  f"{extent:.4g} m) x {RADIUS_SHRINK:g}^k that passes with the margin")

    # 3. the speed
    v = rate(r)
    if speed is None:
        top = min(SPEED_MAX * r, SPEED_MAX_LINEAR)
        while v * SPEED_GROW <= top * (1.0 + 1e-9):
            faster = _digits(v * SPEED_GROW)
            cf = check(r, faster, d, fine=True)
            if not cf.passes(margin):
                break
            v, c = faster, cf
        speed_why = (f"from {rate(r):g} m/s ({SPEED_START:g} rad/s) x {SPEED_GROW:g} per try while the checks pass "
                     f"with the margin, at most {SPEED_MAX:g} rad/s and {SPEED_MAX_LINEAR:g} m/s")
    else:
        speed_why = "--speed"

    # 4. the period
    h0 = spec.controller.period
    values = _circle(spec, start, d, r, v, normal)
    fastest = c.sampling / h0 if h0 > 0 else 0.0
    if period is None:
        h = PERIOD_MAX if fastest <= 0 else min(PERIOD_MAX, nice_floor(SAMPLING_TARGET / fastest))
        period_why = (f"h x the fastest rate of the held-tension dynamics on the path ({fastest:.4g} 1/s) = "
                      f"{h * fastest:.3g}, at most {SAMPLING_TARGET:g}"
                      + (f", and at most {PERIOD_MAX:g} s" if h == PERIOD_MAX else ""))
    else:
        h = period
        period_why = f"--period (h x the fastest held-tension rate {h * fastest:.3g})"
    c = dataclasses.replace(c, sampling=h * fastest)
    center = tuple(float(values[k]) for k in ("center_x", "center_y", "center_z")[: spec.space])
    return Fit(radius=r, center=center, normal=tuple(float(x) for x in normal), speed=v, period=h, margin=margin,
               check=c, start=at_start, extent=extent, tries=tries, margin_why=margin_why, radius_why=radius_why,
               speed_why=speed_why, period_why=period_why)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(x) + 0.0:.3g}" for x in v) + ")"
