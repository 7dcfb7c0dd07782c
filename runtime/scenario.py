"""Verification scenarios: TOML files next to the robot spec (robots/<robot>_scenarios.toml).

A scenario overrides controller parameters, picks a start, optionally adds a compliant wall, a sensing and
actuation model (encoder quantisation, noise, computation delay, tension noise and lag) and a plant whose
links differ from the controller's model, and lists the verdicts it is expected to reach. Errors name the
file and the key, like the robot spec's.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from pvfc.modeling.fields import REFERENCE_PATH_SIZE, path_size
from pvfc.modeling.plant import wall_vector
from pvfc.modeling.spec import (
    ELBOW_SIGNS,
    RobotSpec,
    SpecError,
    _Reader,
    check_limits,
    euler_beta_problem,
    parse_toml,
)
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import parameter_error, parameter_slices, parameter_variables, parameter_vector_default

from .sensing import MAX_DELAY, Actuation, Sensing
from .verdicts import VERDICTS


@dataclass(frozen=True)
class Wall:
    """Contact where n.x < offset: a line in x-y (planar robots; on a spatial one a vertical plane) or a plane
    (spatial robots). `normal` points into free space, 2 or 3 entries, not necessarily unit (the plant
    normalises it); offset [m] is along the unit normal; stiffness k [N/m], damping d [N s/m]."""
    normal: tuple[float, ...]
    offset: float
    k: float
    d: float

    @classmethod
    def from_line(cls, line: tuple[float, ...], k: float, d: float) -> "Wall":
        """The line a x + b y = c, contact where a x + b y < c."""
        a, b, c = line
        return cls(normal=(a, b), offset=c / math.hypot(a, b), k=k, d=d)

    @classmethod
    def from_point(cls, normal: tuple[float, ...], point: tuple[float, ...], k: float, d: float) -> "Wall":
        """The line or plane through `point` with this normal."""
        n = np.asarray(normal, dtype=float)
        return cls(normal=tuple(normal), offset=float(n @ np.asarray(point, dtype=float)) / float(np.linalg.norm(n)),
                   k=k, d=d)

    def vector(self) -> np.ndarray:
        """The plant's wall parameters (modeling.plant.WALL_PARAMS)."""
        return wall_vector(True, self.normal, self.offset, self.k, self.d)


NO_WALL = wall_vector(False, (0.0, 0.0), 0.0, 0.0, 0.0)
# switch parameters a scenario may give by name: the name's index is the C parameter's value
NAMED_SWITCHES = {"gamma_mode": ("fixed", "adaptive"), "tension_distribution": ("paper", "null_space")}


@dataclass(frozen=True)
class PlantMismatch:
    """The plant's links (or a parallel robot's body) differ from the controller's model: mass and inertia
    scaled per link (one factor each for the body)."""
    mass_scale: tuple[float, ...]
    inertia_scale: tuple[float, ...]

    def apply(self, spec: RobotSpec) -> RobotSpec:
        if spec.body is not None:
            body = spec.body
            return replace(spec, body=replace(body, mass=body.mass * self.mass_scale[0],
                                              inertia=tuple(v * self.inertia_scale[0] for v in body.inertia)))
        links = tuple(replace(link, mass=link.mass * ms, inertia=link.inertia * js)
                      for link, ms, js in zip(spec.links, self.mass_scale, self.inertia_scale))
        return replace(spec, links=links)


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration: float                     # s
    period: float                       # s, the control period h
    parameters: tuple[tuple[str, Any], ...]   # overrides of the controller parameters, by name
    start_position: tuple[float, float] | None
    start_q: tuple[float, ...] | None
    start_dq: tuple[float, ...] | None
    wall: Wall | None
    plant_substeps: int
    expect: tuple[str, ...]
    tolerances: tuple[tuple[str, float], ...] = field(default=())
    start_elbow: str | None = None      # IK branch of start_position (default: the spec's)
    sensing: Sensing = Sensing()
    actuation: Actuation = Actuation()
    mismatch: PlantMismatch | None = None
    seed: int = 0                       # of the sensing and actuation noise

    @property
    def ideal_io(self) -> bool:
        return self.sensing.ideal and self.actuation.ideal

    def plant_spec(self, spec: RobotSpec) -> RobotSpec:
        return self.mismatch.apply(spec) if self.mismatch else spec

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.period))

    def tolerance(self, name: str, values: Mapping[str, float] | None = None) -> float:
        """The scenario's tolerance `name`: its own [tolerances] entry, else the default rule at the scale of
        the run-time parameter `values` (by name: Ebar and the field's radius; None: the reference scale)."""
        own = dict(self.tolerances)
        return own[name] if name in own else default_tolerance(name, values)

    def tolerances_at(self, values: Mapping[str, float]) -> dict[str, float]:
        """Every tolerance of this scenario for a run with the parameter `values`."""
        return {name: self.tolerance(name, values) for name in DEFAULT_TOLERANCES}

    def wall_vector(self) -> np.ndarray:
        return self.wall.vector() if self.wall else NO_WALL.copy()

    def parameter_vector(self, spec: RobotSpec) -> np.ndarray:
        p = np.array(parameter_vector_default(spec), dtype=float)
        slices = parameter_slices(spec)
        for name, value in self.parameters:
            p[slices[name]] = value
        return p

    def initial_state(self, spec: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
        if self.start_q is not None:
            q = np.array(self.start_q, dtype=float)
        else:
            # a parallel robot starts at the orientation target this scenario's parameters set
            p = self.parameter_vector(spec)
            values = {name: float(p[sl][0]) for name, sl in parameter_slices(spec).items()}
            q = start_configuration(spec, self.start_position, self.start_elbow,
                                    where=f"scenario.{self.name}.start.position", field_values=values)
        if not np.all(np.isfinite(q)):
            raise SpecError(f"scenario.{self.name}.start: non-finite joint angles {list(q)}")
        dq = np.array(self.start_dq, dtype=float) if self.start_dq is not None else np.zeros(spec.nq)
        return q, dq

    def with_changes(self, **changes: Any) -> "Scenario":
        return replace(self, **changes)


# The verdicts' default tolerances, as rules that scale with the robot: energies [J] with the run's Ebar,
# distances [m] with its path size (a circle's radius, an ellipse's larger semi-axis). The numbers are the
# tolerances at the reference scale, Ebar = 1 J and a path of 0.5 m: the seed's, which they leave unchanged.
# - passivity: 1e-6 x Ebar. The stored energy (robot + flywheel + wall) is a double sum of terms of the order of
#   Ebar, whose round-off is ~1e-16 of Ebar per sample; the shipped guarded runs rise by at most 9e-16 J of 1 to
#   3 J. 1e-6 of Ebar is far above that, and what a run gains in error grows with the energy it holds, not in J.
# - energy_growth: 1e-3 x Ebar, and energy_drift: 1e-2 x Ebar: shares of the energy the run holds.
# - tracking: 1e-2 x the path size: 1 % of the radius (5 mm of the seed's 0.5 m): the error a field of a
#   given shape leaves scales with the path it draws.
# A scenario's own [tolerances] entry is taken as it is, in J or m.
DEFAULT_TOLERANCES = {
    "passivity": 1e-6,   # x Ebar / 1 J: largest allowed rise of the stored energy above its start, and above its
                         # running minimum after a wall contact ("passive")
    "energy_growth": 1e-3,  # x Ebar / 1 J: max over the last minute above the max over the first ("no energy growth")
    "tracking": 5e-3,    # x path size / 0.5 m: final distance to the path ("tracks the path")
    "energy_drift": 1e-2,  # x Ebar / 1 J: |E_final - E_initial| ("energy conserved")
    # rad, not scaled (an angle has no robot size): a platform's final orientation error and its RMS over the
    # last revolution ("tracks the path"). 0.01 rad (0.57 deg): the shipped platform runs that track leave at most
    # 3e-4 rad with ideal sensors and 2.4e-3 rad with noise, lag and delay (docs/verify.md)
    "orientation": 1e-2,
}
TOLERANCE_UNITS = {"passivity": "J", "energy_growth": "J", "tracking": "m", "energy_drift": "J", "orientation": "rad"}
REFERENCE_EBAR = 1.0        # J


def default_tolerance(name: str, values: Mapping[str, float] | None = None) -> float:
    """DEFAULT_TOLERANCES[name] at the scale of the parameter `values` (Ebar, the field's radius); None or a
    missing value: the reference scale."""
    base = DEFAULT_TOLERANCES[name]
    if values is None or TOLERANCE_UNITS[name] == "rad":  # an angle has no robot scale
        return base
    if TOLERANCE_UNITS[name] == "m":
        return base * path_size(values) / REFERENCE_PATH_SIZE
    return base * float(values.get("Ebar", REFERENCE_EBAR)) / REFERENCE_EBAR


MAX_SAMPLES = 1e8    # periods per scenario (the master holds ~ 100 bytes per sample in memory)
MAX_SUBSTEPS = 1000  # RK4 substeps of the plant per control period
# Encoder counts per revolution, when quantised: a resolution 2 pi / counts from 0.063 rad (3.6 degrees; 6.3 cm
# for a parallel robot's position, quantised the same way) down to 6.3e-12, still far above a double's spacing
# near a pose of a few rad or m (~1e-15). Coarser rounds the pose away (0.5: every sample is bad).
COUNTS_PER_REV = (100.0, 1e12)

_SCENARIO_KEYS = ("description", "duration", "period", "parameters", "start", "wall", "plant_substeps",
                  "expect", "tolerances", "sensing", "actuation", "plant", "seed")


def _parameters(r: _Reader, spec: RobotSpec) -> tuple[tuple[str, Any], ...]:
    table = r.raw("parameters", {})
    pr = _Reader(r.source, r.key("parameters"), table)
    out = []
    variables = {v.name: v for v in parameter_variables(spec)}
    for name in table:
        if name == "tension_distribution" and not spec.controller.null_space_search:
            pr.fail(f"{spec.name} is built without the search over the null space (its spec's "
                    f"controller.tension_distribution = \"paper_only\"): the paper's distribution only, no switch",
                    name)
        if name not in variables:
            pr.fail(f"unknown controller parameter; known: {', '.join(variables)}", name)
        v = variables[name]
        if name in NAMED_SWITCHES and isinstance(table[name], str):
            choices = NAMED_SWITCHES[name]
            out.append((name, float(choices.index(pr.string(name, choices=choices)))))
        elif v.size > 1 and isinstance(table[name], list):
            out.append((name, pr.vector(name, v.size)))
        else:
            value = pr.number(name)
            if v.integer and value != int(value):
                pr.fail(f"must be an integer, got {value:g}", name)
            out.append((name, value))
    pr.finish()
    _check_parameters(pr, spec, dict(out))
    return tuple(out)


def _check_parameters(pr: _Reader, spec: RobotSpec, over: dict[str, Any]) -> None:
    """The one valid range of every parameter (modeling.variables.parameter_range, the same the spec
    parser, the FMU and the C step check), on the overridden values: a scenario must not run a controller
    the spec would have refused."""
    from pvfc.modeling.fields import field_kinds

    for name, value in over.items():
        for v in (value if isinstance(value, (list, tuple)) else [value]):
            reason = parameter_error(name, v)
            if reason is not None:
                pr.fail(reason, name)
    for name in ("m_f", "Ebar", "sigma", "speed", *field_kinds()[spec.field.kind].positive):
        if name in over and not over[name] > 0.0:
            pr.fail(f"must be > 0, got {over[name]:g}", name)
    for switch in ("gamma_mode", "tension_distribution", "energy_guard", "flywheel_update"):
        if switch in over and over[switch] not in (0.0, 1.0):
            pr.fail(f"must be 0 or 1, got {over[switch]:g}", switch)
    n = spec.nt

    def per_cable(name: str, default: tuple[float, ...]) -> list[float]:
        value = over.get(name, default)
        return [float(v) for v in value] if isinstance(value, (list, tuple)) else [float(value)] * n

    check_limits(pr, per_cable("T_min", spec.T_min), per_cable("T_max", spec.T_max),
                 "T_max" if "T_max" in over else "T_min")


def _wall(r: _Reader, spec: RobotSpec) -> Wall | None:
    """[wall]: `line = [a, b, c]` (a x + b y = c), or `normal` with `point` or `offset` (a line in x-y on a
    planar robot, a plane on a spatial one); contact on the side the normal points away from."""
    table = r.raw("wall", None)
    if table is None:
        return None
    wr = _Reader(r.source, r.key("wall"), table)
    if ("line" in table) == ("normal" in table):
        wr.fail("give either line = [a, b, c] (a x + b y = c) or normal with point or offset")
    k, d = wr.number("k", low=0.0), wr.number("d", low=0.0)
    wall = _wall_line(wr, k, d) if "line" in table else _wall_plane(wr, spec, k, d)
    wr.finish()
    return wall


def _wall_line(wr: _Reader, k: float, d: float) -> Wall:
    line = wr.vector("line", 3)
    if math.hypot(line[0], line[1]) == 0.0:
        wr.fail(f"a x + b y = c needs (a, b) != (0, 0), got {list(line)}", "line")
    for key in ("point", "offset"):
        if key in wr.table:
            wr.fail("belongs with normal; line = [a, b, c] places the wall on its own", key)
    return Wall.from_line(line, k, d)


def _wall_plane(wr: _Reader, spec: RobotSpec, k: float, d: float) -> Wall:
    space = spec.space
    normal = wr.vector("normal", None)
    if len(normal) != space and not (space == 2 and len(normal) == 3):
        wr.fail(f"must have {space} entries (nx, ny{', nz' if space == 3 else ''}), got {len(normal)} "
                f"({list(normal)})", "normal")
    if space == 2 and len(normal) == 3:
        if normal[2] != 0.0:
            wr.fail(f"robot {spec.name!r} is planar, its wall a line in x-y: nz must be 0, got {list(normal)}",
                    "normal")
        normal = normal[:2]
    if math.sqrt(sum(v * v for v in normal)) == 0.0:
        wr.fail(f"must be a nonzero vector, got {list(normal)}", "normal")
    if ("point" in wr.table) == ("offset" in wr.table):
        wr.fail("with normal, give exactly one of point (on the wall, m) and offset (n.x = offset, n the unit "
                "normal, m)")
    if "offset" in wr.table:
        return Wall(normal=normal, offset=wr.number("offset"), k=k, d=d)
    point = wr.vector("point", None)
    if len(point) != space:
        wr.fail(f"must have {space} entries (x, y{', z' if space == 3 else ''} in m), got {len(point)} "
                f"({list(point)})", "point")
    return Wall.from_point(normal, point, k, d)


def _sensing(r: _Reader) -> Sensing:
    sr = _Reader(r.source, r.key("sensing"), r.raw("sensing", {}))
    delay = sr.raw("delay", 0)
    if isinstance(delay, bool) or not isinstance(delay, int) or not 0 <= delay <= MAX_DELAY:
        sr.fail(f"must be a whole number of periods from 0 to {MAX_DELAY}, got {delay!r}", "delay")
    counts = sr.number("counts_per_rev", 0.0, low=0.0)
    if counts != 0.0 and not COUNTS_PER_REV[0] <= counts <= COUNTS_PER_REV[1]:
        sr.fail(f"must be 0 (no quantisation) or in [{COUNTS_PER_REV[0]:g}, {COUNTS_PER_REV[1]:g}], got {counts:g}: "
                f"the resolution 2 pi / counts_per_rev = {2.0 * math.pi / counts:.3g} (rad, or m for a position) "
                + ("is coarser than any encoder's and rounds the measured pose so far that every sample is bad"
                   if counts < COUNTS_PER_REV[0] else "is below a double's resolution of a pose"), "counts_per_rev")
    out = Sensing(counts_per_rev=counts, sigma_q=sr.number("sigma_q", 0.0, low=0.0),
                  sigma_dq=sr.number("sigma_dq", 0.0, low=0.0),
                  velocity_bandwidth=sr.number("velocity_bandwidth", 50.0, low=0.0, low_open=True), delay=delay)
    sr.finish()
    return out


def _actuation(r: _Reader) -> Actuation:
    ar = _Reader(r.source, r.key("actuation"), r.raw("actuation", {}))
    out = Actuation(sigma_T=ar.number("sigma_T", 0.0, low=0.0), lag=ar.number("lag", 0.0, low=0.0))
    ar.finish()
    return out


def _mismatch(r: _Reader, spec: RobotSpec) -> PlantMismatch | None:
    table = r.raw("plant", None)
    if table is None:
        return None
    pr = _Reader(r.source, r.key("plant"), table)
    m = len(spec.links) if not spec.parallel else 1
    ones = [1.0] * m
    part = "link" if not spec.parallel else "body"

    def scales(key: str) -> tuple[float, ...]:
        values = pr.vector(key, m, ones)
        for i, v in enumerate(values):
            if not 0.1 <= v <= 10.0:
                pr.fail(f"entry {i + 1} must be in [0.1, 10] (a factor on the controller's {part}"
                        f"{f' {i + 1}' if part == 'link' else ''}), got {v:g}", key)
        return values

    out = PlantMismatch(mass_scale=scales("mass_scale"), inertia_scale=scales("inertia_scale"))
    pr.finish()
    return out


# [defaults] tables merged entry by entry with a scenario's own; the others (start, wall) are replaced
# whole, since their entries only make sense together.
_MERGED_TABLES = ("parameters", "tolerances", "sensing", "actuation")


# Scenario names become file names (<name>.csv, <name>_*.png): identifier-like only.
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]{0,99}")


def check_name(name: str, source: str) -> None:
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise SpecError(f"{source}: scenario name {shown}: use 1 to 100 letters, digits, '_', '-' or '.', "
                        f"starting with a letter or '_' (it names the output files)")


def parse_scenario(name: str, table: Any, spec: RobotSpec, source: str, defaults: dict[str, Any]) -> Scenario:
    check_name(name, source)
    r = _Reader(source, f"scenario.{name}", table)
    unknown = [key for key in r.table if key not in _SCENARIO_KEYS]
    if unknown:  # before any missing key: a misspelt `durration` is reported as such
        r.fail(f"unknown key(s) {', '.join(map(repr, unknown))}; known: {', '.join(_SCENARIO_KEYS)}")
    merged = {**defaults, **r.table}
    for key in _MERGED_TABLES:  # key by key, so a scenario can change one parameter of the defaults
        if isinstance(defaults.get(key), dict) and isinstance(r.table.get(key), dict):
            merged[key] = {**defaults[key], **r.table[key]}
    r.table = merged
    duration = r.number("duration", low=0.0, low_open=True)
    period = r.number("period", spec.controller.period, low=0.0, low_open=True, high=1.0)
    if not duration / period <= MAX_SAMPLES:  # also catches an overflow to inf (duration = 1e306)
        r.fail(f"duration {duration:g} s is {duration / period:.3g} periods of {period:g} s; at most "
               f"{MAX_SAMPLES:.0e} are allowed", "duration")
    if abs(duration / period - round(duration / period)) > 1e-9 * duration / period:
        r.fail(f"duration {duration:g} s is not a whole number of periods of {period:g} s", "duration")
    if duration / period > MAX_SAMPLES:
        # the master preallocates every sample's state and outputs
        r.fail(f"duration {duration:g} s is {duration / period:.3g} periods of {period:g} s; at most "
               f"{MAX_SAMPLES:.0e} are allowed", "duration")
    sr = _Reader(source, r.key("start"), r.raw("start", {}))
    position = sr.vector("position", spec.space, None)
    q = sr.vector("q", spec.nq, None)
    dq = sr.vector("dq", spec.nq, None)
    elbow = sr.string("elbow", None, ELBOW_SIGNS) if sr.table.get("elbow") is not None else None
    if position is not None and q is not None:
        sr.fail("give at most one of position and q")
    if elbow is not None and q is not None:
        sr.fail("elbow chooses the inverse-kinematics branch of a start position; with q it means nothing")
    if elbow is not None and spec.parallel:
        sr.fail(f"elbow is the serial arm's inverse-kinematics branch; a {spec.kind} has none", "elbow")
    problem = euler_beta_problem(q[4], "beta = q[5]") if q is not None and spec.kind == "spatial_platform" else None
    if problem:
        sr.fail(problem, "q")
    sr.finish()
    substeps = r.raw("plant_substeps", 1)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= MAX_SUBSTEPS:
        # the plant's CasADi RK4 step is unrolled substeps times: 10^5 takes CasADi many minutes
        r.fail(f"must be an integer from 1 to {MAX_SUBSTEPS}, got {substeps!r}", "plant_substeps")
    expect = r.raw("expect", [])  # empty: an exploratory run, metrics and plots only
    if not isinstance(expect, list) or not all(isinstance(e, str) for e in expect):
        r.fail(f"must be a list of verdict names, got {expect!r}", "expect")
    for e in expect:
        if e not in VERDICTS:
            r.fail(f"unknown verdict {e!r}; known: {', '.join(repr(v) for v in VERDICTS)}", "expect")
    tr = _Reader(source, r.key("tolerances"), r.raw("tolerances", {}))
    tolerances = tuple((t, tr.number(t, low=0.0)) for t in tr.table if t in DEFAULT_TOLERANCES)
    unknown = [t for t in tr.table if t not in DEFAULT_TOLERANCES]
    if unknown:
        tr.fail(f"unknown tolerance(s) {', '.join(unknown)}; known: {', '.join(DEFAULT_TOLERANCES)}")
    parameters = _parameters(r, spec)
    seed = r.raw("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        r.fail(f"must be a non-negative integer, got {seed!r}", "seed")
    defaults_p = parameter_vector_default(spec)
    h_max = float(dict(parameters).get("h_max", defaults_p[parameter_slices(spec)["h_max"].start]))
    if period > h_max:
        r.fail(f"period {period:g} s is above the controller's largest valid step h_max = {h_max:g} s: every "
               f"sample would be refused; set parameters.h_max", "period")
    scenario = Scenario(
        name=name, description=r.string("description", ""), duration=duration, period=period,
        parameters=parameters, start_position=position, start_q=q, start_dq=dq, start_elbow=elbow,
        wall=_wall(r, spec),
        plant_substeps=substeps, expect=tuple(expect), tolerances=tolerances, sensing=_sensing(r),
        actuation=_actuation(r), mismatch=_mismatch(r, spec), seed=seed)
    r.finish()
    try:
        scenario.initial_state(spec)  # IK errors surface at load time, naming the file and the key
    except SpecError as exc:
        text = str(exc).removeprefix(f"{spec.source}: ")
        raise SpecError(f"{source}: {text}") from exc
    return scenario


@dataclass(frozen=True)
class SweepSpec:
    """Monte-Carlo ranges (uniform) around a base scenario; see sweep.py."""
    base: str
    gamma: tuple[float, float]
    wall_k: tuple[float, float]
    wall_d: tuple[float, float]
    start_jitter: float  # m: start drawn uniformly in a disc of this radius around the base start


def _sweep(table: Any, source: str, names: list[str]) -> SweepSpec | None:
    if table is None:
        return None
    r = _Reader(source, "sweep", table)
    base = r.string("base", names[0])
    if base not in names:
        r.fail(f"no scenario {base!r} in this file; scenarios: {', '.join(names)}", "base")

    def pair(key: str, default: tuple[float, float]) -> tuple[float, float]:
        lo, hi = r.vector(key, 2, list(default))
        if not 0.0 <= lo <= hi:
            r.fail(f"must be [low, high] with 0 <= low <= high, got {[lo, hi]}", key)
        return lo, hi

    gamma = pair("gamma", (0.5, 1.5))
    for end, value in zip(("low", "high"), gamma):
        problem = parameter_error("gamma_nominal", value)
        if problem is not None:  # every sample of the sweep would be refused by the controller
            r.fail(f"the {end} end is a gamma_nominal, which {problem}", "gamma")
    out = SweepSpec(base=base, gamma=gamma, wall_k=pair("wall_k", (50.0, 200.0)),
                    wall_d=pair("wall_d", (5.0, 40.0)), start_jitter=r.number("start_jitter", 0.03, low=0.0))
    r.finish()
    return out


@dataclass(frozen=True)
class ScenarioFile:
    source: str
    scenarios: tuple[Scenario, ...]
    sweep: SweepSpec | None

    def names(self) -> list[str]:
        return [s.name for s in self.scenarios]

    def select(self, names: list[str] | None) -> list[Scenario]:
        if not names:
            return list(self.scenarios)
        names = list(dict.fromkeys(names))  # --scenario X --scenario X: run X once (one summary entry)
        by_name = {s.name: s for s in self.scenarios}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise SpecError(f"{self.source}: no scenario {', '.join(map(repr, missing))}; "
                            f"available: {', '.join(self.names())}")
        return [by_name[n] for n in names]


def parse_scenarios(data: dict[str, Any], spec: RobotSpec, source: str) -> ScenarioFile:
    top = _Reader(source, "", data)
    robot = top.string("robot")
    if robot != spec.name:
        top.fail(f"this file is for robot {robot!r}, the spec is {spec.name!r}", "robot")
    defaults = top.raw("defaults", {})
    dr = _Reader(source, "defaults", defaults)
    for key in defaults:
        if key not in _SCENARIO_KEYS:
            dr.fail(f"unknown key; known: {', '.join(_SCENARIO_KEYS)}", key)
    for key in (*_MERGED_TABLES, "start", "wall", "plant"):
        if key in defaults and not isinstance(defaults[key], dict):
            dr.fail(f"must be a table, got {defaults[key]!r}", key)
    table = top.raw("scenario")
    if not isinstance(table, dict) or not table:
        top.fail("must hold at least one [scenario.<name>] table", "scenario")
    scenarios = tuple(parse_scenario(name, t, spec, source, defaults) for name, t in table.items())
    sweep = _sweep(top.raw("sweep", None), source, [s.name for s in scenarios])
    top.finish()
    return ScenarioFile(source=source, scenarios=scenarios, sweep=sweep)


def default_scenario_path(spec: RobotSpec, robot_arg: str | None) -> Path | None:
    """<robot>_scenarios.toml next to the spec file, or shipped with pvfc for a built-in robot."""
    if robot_arg is None or not str(robot_arg).endswith(".toml"):
        ref = resources.files("pvfc.robots").joinpath(f"{spec.name}_scenarios.toml")
        path = Path(str(ref))
    else:
        spec_path = Path(robot_arg)
        path = spec_path.with_name(f"{spec_path.stem}_scenarios.toml")
    return path if path.is_file() else None


def lap_time(spec: RobotSpec) -> float:
    """Seconds for one lap of the path at the field's speed on it (|V| = speed m/s there)."""
    from pvfc.modeling.fields import field_class

    points = field_class(spec.field.kind).path_points(dict(spec.field.params), 2000)
    perimeter = float(np.sum(np.linalg.norm(np.diff(np.vstack([points, points[:1]]), axis=0), axis=1)))
    return perimeter / spec.field.value("speed")


def load_scenarios(spec: RobotSpec, path: Path | None) -> ScenarioFile:
    if path is None:
        # No scenario file: one run of the spec as written, expected to keep the tensions inside without
        # falling back to the safe tensions of a bad sample, to stay passive and to track the path, over at
        # least 10 s and two laps of the path.
        h = spec.controller.period
        duration = h * math.ceil(max(10.0, 2.0 * lap_time(spec)) / h - 1e-9)
        s = Scenario(name=f"{spec.name}_default", description="the spec's own parameters and start",
                     duration=duration, period=h, parameters=(), start_position=None,
                     start_q=None, start_dq=None, wall=None, plant_substeps=1,
                     expect=("tensions inside limits", "passive", "tracks the path", "no bad samples"))
        return ScenarioFile(source="<spec defaults>", scenarios=(s,), sweep=None)
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a UTF-8 byte-order mark is fine
    except OSError as exc:
        raise SpecError(f"{path}: cannot read scenarios: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from exc
    return parse_scenarios(parse_toml(text, path.name), spec, path.name)
