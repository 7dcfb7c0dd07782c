"""Import a CASPR single-link cable robot (its bodies and cables XML files) as a pvfc spec (docs/caspr.md).

Four steps, one module each: reading the XML into dataclasses, with every refusal (caspr_xml.read_model),
fitting the task to the robot (fit.fit_task: the circle, its speed and the period the design check accepts with
a margin), choosing Ebar (caspr_defaults) and, here, rendering the spec's TOML text (render_spec) and writing it
(write_spec). convert() reads, fits, renders with Ebar chosen from the field energy in a tube around the path
(tube_energy, choose_ebar) and checks the result with the design check; it writes nothing. CASPR's gravity is
9.81 m/s^2 along -z of its base frame (in pvfc's axes, caspr_xml.PLANES).

This module is the importer's interface: it re-exports what pvfc/importer.py and the tests use.
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pvfc.modeling.spec import RobotSpec, SpecError, parse_spec

from .caspr_defaults import (
    CONTROLLER_DEFAULTS,
    EBAR_FACTOR,
    EBAR_PROBE,
    EBAR_TUBE_FACTOR,
    ORIENTATION_SIGMA,
    RADIUS_FRACTION,
    RADIUS_RANGE,
    SPEED_PER_RADIUS,
    EbarChoice,
    FieldDefaults,
    TubeEnergy,
    choose_ebar,
    field_defaults,
    round_up,
    tube_energy,
)
from .caspr_xml import (
    AXIS_NAMES,
    JOINT_KINDS,
    CasprBody,
    CasprCable,
    CasprCableSet,
    CasprError,
    CasprModel,
    read_bodies,
    read_cables,
    read_model,
)
from .fit import Fit, NoPathFits, fit_task

if TYPE_CHECKING:
    from pvfc.modeling.checks import DesignReport

__all__ = [
    "EBAR_FACTOR", "EBAR_PROBE", "EBAR_TUBE_FACTOR", "GRAVITY", "JOINT_KINDS", "CasprBody", "CasprCable",
    "CasprCableSet", "CasprError", "CasprModel", "Conversion", "EbarChoice", "FieldDefaults", "Fit", "NoPathFits",
    "TubeEnergy", "choose_ebar", "convert", "default_gravity", "field_defaults", "fit_task", "parse_text",
    "read_bodies", "read_cables", "read_model", "render_spec", "round_up", "spec_name", "tube_energy", "write_spec",
]

GRAVITY = 9.81  # m/s^2, CASPR's gravity constant, along -z of its base frame
_COORDINATES = {"point_mass": "x, y [m]", "planar_platform": "x, y [m], theta [rad]",
                "spatial_platform": "x, y, z [m], alpha, beta, gamma [rad] (XYZ Euler angles)"}


# --- TOML values ---------------------------------------------------------------------------------------------

def _num(x: float) -> str:
    """repr: the shortest text that reads back as the same float."""
    return repr(float(x) + 0.0)


def _vec(v: Iterable[float]) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def _str(s: str) -> str:
    # a JSON string is a TOML basic string once DEL, which JSON leaves as it is and TOML refuses, is escaped
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _one_line(text: str) -> str:
    """Text for a comment or the description: control characters (a newline would end a TOML comment; the
    spec refuses them in the description) and unencodable file-name bytes (lone surrogates) become spaces."""
    return re.sub(r"[\x00-\x1f\x7f\ud800-\udfff]", " ", text)


def spec_name(bodies_file: str) -> str:
    """[a-z][a-z0-9_]{0,31} from the bodies file's stem (IPAnema_1_bodies.xml -> ipanema_1)."""
    stem = Path(bodies_file).name.split(".")[0]
    stem = re.sub(r"_bodies$", "", stem, flags=re.I)
    name = re.sub(r"[^a-z0-9]+", "_", stem.lower()).strip("_") or "model"
    if not name[0].isalpha():
        name = "caspr_" + name
    return name[:32].rstrip("_")


# --- the spec's sections -------------------------------------------------------------------------------------

def _description(model: CasprModel) -> str:
    text = (f"{model.body.name or model.bodies_file} (CASPR {model.body.joint}, cable set {model.cable_set.id}), "
            f"{model.kind.replace('_', ' ')}, {model.nt} cables")
    return _one_line(text).replace("*/", "* /")  # it goes into C comments


def _header(model: CasprModel, version: str) -> list[str]:
    b, s = model.body, model.shift
    lines = [_one_line(f"# converted by pvfc {version} from {model.bodies_file} and {model.cables_file} "
                       f"(cable set {model.cable_set.id}) - edit the [field] and [controller] sections"),
             f"# CASPR joint {b.joint}: q = ({_COORDINATES[model.kind]}), as CASPR's q_initial"
             + (", R = Rx(alpha) Ry(beta) Rz(gamma)" if model.kind == "spatial_platform" else "")
             + ("; R = rot_z(theta)" if model.kind == "planar_platform" else "")]
    if model.permuted:
        caspr_axes = ", ".join(AXIS_NAMES[a] for a in model.axes)
        lines.append(f"# axes: pvfc's (x, y, z) are CASPR's ({caspr_axes}) (a fixed cyclic permutation: the {b.joint} "
                     f"plane is pvfc's xy, its rotation axis pvfc's z, theta unchanged); every point, the COM, "
                     f"gravity and q below are in pvfc's axes")
    if any(s):
        lines.append(f"# pvfc's origin is CASPR's point {list(s)} (the joint frame at q = 0"
                     + (" and the cables' common point" if model.kind == "point_mass" else "")
                     + "): the anchors below are CASPR's minus that point")
    return lines


def default_gravity(model: CasprModel) -> tuple[float, ...]:
    """CASPR's gravity, GRAVITY along -z of its base frame, in pvfc's axes: (0, 0) for a model in the horizontal
    plane (PLANAR_XY, P_XY), in the plane for PLANAR_YZ and PLANAR_XZ."""
    return tuple(v + 0.0 for v in model.vector((0.0, 0.0, -GRAVITY)))


def _gravity_why(model: CasprModel, gravity: tuple[float, ...]) -> str:
    if gravity != default_gravity(model):
        return "--gravity"
    if model.space == 3:
        return f"CASPR's gravity, {GRAVITY:g} along -z"
    if not any(gravity):
        return (f"CASPR's gravity, {GRAVITY:g} along -z, is normal to the {model.body.joint} plane (CASPR's planar "
                f"files carry no other direction; --gravity sets one)")
    return f"CASPR's gravity, {GRAVITY:g} along its -z, which is pvfc's " + \
        ("-y" if model.axes[1] == 2 else "-x")


def _top(model: CasprModel, gravity: tuple[float, ...]) -> list[str]:
    return [f"name = {_str(spec_name(model.bodies_file))}", f"description = {_str(_description(model))}",
            f"kind = {_str(model.kind)}", f"gravity = {_vec(gravity)}  # m/s^2: {_gravity_why(model, gravity)}"]


def _body(model: CasprModel) -> list[str]:
    b = model.body
    lines = ["", "[body]", f"mass = {_num(b.mass)}  # kg, <mass>"]
    if model.kind == "point_mass":
        return lines
    how = "as given (ref=\"com\")" if b.inertia_ref == "com" else "from ref=\"joint\" by the parallel-axis theorem"
    if model.kind == "planar_platform":
        key = ("Ixx", "Iyy", "Izz")[model.axes[2]]
        lines.append(f"inertia = {_num(model.inertia[0])}  # kg m^2, {key} about the COM, {how}")
    else:
        lines.append(f"inertia = {_vec(b.inertia)}  # kg m^2 about the COM, body axes: Ixx, Iyy, Izz, Ixy, Ixz, "
                     f"Iyz, {how}")
    lines.append(f"com = {_vec(model.com)}  # m, <com_location>: relative to the joint frame")
    return lines


def _cables(model: CasprModel) -> list[str]:
    lines = ["", "# anchor: the base (link 0) <location>" + ("" if not any(model.shift) else " minus pvfc's origin")
             + ("; attach: the link 1 <location>, relative to the joint frame (+ <com_location> where "
                "attachment_reference = \"com\")" if model.kind != "point_mass" else "")]
    for c, anchor, attach in zip(model.cable_set.cables, model.anchors(), model.attachments()):
        lines += ["", f"[[cable]]  # {_str(c.name)}, attachment_reference = {_str(c.reference)}",
                  f"anchor = {_vec(anchor)}"]
        if model.kind != "point_mass":
            lines.append(f"attach = {_vec(attach)}"
                         + (f"  # <location> {_vec(model.vector(c.location))} + com" if c.reference == "com" else ""))
    return lines


def _limits(model: CasprModel) -> list[str]:
    lines = ["", "[limits]"]
    for key, tag, values in (("T_min", "force_min", [c.force_min for c in model.cable_set.cables]),
                             ("T_max", "force_max", [c.force_max for c in model.cable_set.cables])):
        if len(set(values)) == 1:
            lines.append(f"{key} = {_num(values[0])}  # N, <{tag}> of every cable")
        else:
            lines.append(f"{key} = {_vec(values)}  # N, <{tag}> cable by cable")
    return lines


def _field(model: CasprModel, f: FieldDefaults, fit: Fit | None, orientation: tuple[float, ...] | None) -> list[str]:
    target = orientation if orientation is not None else f.orientation
    why_target = "--orientation" if orientation is not None else "the start"
    if fit is None:  # the first guess (the probe the robot's model is built from)
        lines = ["", "# a small circle through the start: a first guess; move, resize or replace it (docs/spec.md)",
                 "[field]", 'kind = "circle"',
                 f"center = {_vec(f.center)}  # m: the start position minus the radius along x"]
        if model.space == 3:
            lines.append("normal = [0.0, 0.0, 1.0]  # the circle lies in the horizontal plane of the start")
        lines += [f"radius = {_num(f.radius)}  # m: {RADIUS_FRACTION:g} x the anchors' bounding box "
                  f"({_num(f.extent)} m), clipped to [{RADIUS_RANGE[0]:g}, {RADIUS_RANGE[1]:g}]",
                  f"sigma = {_num(f.radius)}  # m: the radius",
                  f"speed = {_num(f.speed)}  # m/s on the path: {SPEED_PER_RADIUS:g} radius per second"]
    else:
        lines = ["", "# the circle through the start that the import fitted to the robot (docs/caspr.md#the-path); "
                 "move, resize or replace it (docs/spec.md)", "[field]", 'kind = "circle"',
                 f"center = {_vec(fit.center)}  # m: the start plus the radius along {_direction(model, fit)}"]
        if model.space == 3:
            lines.append(f"normal = {_vec(fit.normal)}  # the plane through the start normal to gravity")
        lines += [f"radius = {_num(fit.radius)}  # m: {fit.radius_why}",
                  f"sigma = {_num(fit.sigma)}  # m: a third of the radius (the closer, the tighter it tracks)",
                  f"speed = {_num(fit.speed)}  # m/s on the path ({fit.speed / fit.radius:.3g} rad/s)"]
    if model.kind == "planar_platform":
        lines.append(f"orientation = {_num(target[0])}  # rad: {why_target}'s angle theta")
    elif model.kind == "spatial_platform":
        lines.append(f"orientation = {_vec(target)}  # rad: {why_target}'s XYZ Euler angles")
    if f.orientation:
        lines.append(f"orientation_sigma = {_num(ORIENTATION_SIGMA)}  # rad")
    return lines


def _direction(model: CasprModel, fit: Fit) -> str:
    d = np.subtract(fit.center, model.q_start[: model.space]) / fit.radius
    return "(" + ", ".join(f"{v + 0.0:.3g}" for v in d) + ")"


def _controller(ebar: float, choice: EbarChoice | None, fit: Fit | None) -> list[str]:
    entries = CONTROLLER_DEFAULTS[:1] + (("Ebar", ebar, f"J: {_ebar_why(choice)}"),) + CONTROLLER_DEFAULTS[1:]
    if fit is not None:
        why = fit.period_why
        entries = tuple((k, fit.period, f"s, control period: {why}") if k == "period" else (k, v, note)
                        for k, v, note in entries)
    return ["", "[controller]"] + [f"{key} = {_str(v) if isinstance(v, str) else _num(v)}  # {note}"
                                   for key, v, note in entries]


def _ebar_why(choice: EbarChoice | None) -> str:
    """Where Ebar comes from, for its comment."""
    if choice is None:
        return "a first guess"
    tube = f"{EBAR_TUBE_FACTOR:g} x the largest {{}} in the tube around the path ({choice.tube.energy:.6g} J)"
    path = f"{EBAR_FACTOR:g} x the largest {{}} on the path and at the start ({choice.path_energy:.6g} J)"
    energy = "field energy V^T M V/2"
    if choice.governed_by == "tube":
        return f"{tube.format(energy)}, rounded up to 3 digits; at least {path.format('one')}"
    return f"{path.format(energy)}, rounded up to 3 digits; more than {tube.format('one')}"


def _version() -> str:
    from pvfc import __version__

    return __version__


def render_spec(model: CasprModel, ebar: float, choice: EbarChoice | None = None,
                version: str | None = None, *, fit: Fit | None = None, gravity: tuple[float, ...] | None = None,
                orientation: tuple[float, ...] | None = None) -> str:
    """The spec's TOML text; `choice` is how Ebar was chosen (its comment), None for a first guess; `fit` the
    task fitted to the robot (None: the first guess, a small circle through the start); `gravity` and
    `orientation` the overrides (None: CASPR's gravity, the start's orientation)."""
    f = field_defaults(model)
    g = default_gravity(model) if gravity is None else tuple(float(v) + 0.0 for v in gravity)
    lines = _header(model, version or _version()) + _top(model, g) + _body(model) + _cables(model) + _limits(model)
    lines += _field(model, f, fit, orientation) + _controller(ebar, choice, fit)
    q_note = (f"CASPR's q_initial ({', '.join(_num(v) for v in model.body.q_initial)}) in pvfc's axes"
              if model.permuted else "CASPR's q_initial")
    lines += ["", "[start]", f"q = {_vec(model.q_start)}  # {q_note}: {_COORDINATES[model.kind]}"]
    return "\n".join(lines) + "\n"


# --- conversion ------------------------------------------------------------------------------------------

def parse_text(text: str, source: str) -> RobotSpec:
    """The rendered text as a spec; an error here is a converter bug or a value out of pvfc's ranges."""
    try:
        return parse_spec(tomllib.loads(text), source)
    except CasprError:
        raise
    except tomllib.TOMLDecodeError as exc:
        raise CasprError(f"{source}: the converted text is not valid TOML (a converter bug): {exc}") from exc
    except SpecError as exc:
        raise CasprError(f"the converted spec is not valid: {exc}") from exc


@dataclass(frozen=True)
class Conversion:
    """What convert() made: the model read, the spec's text and its parsed spec, the design check that passed,
    the task fitted to the robot and how Ebar was chosen."""
    model: CasprModel
    text: str
    spec: RobotSpec
    report: DesignReport
    choice: EbarChoice
    fit: Fit

    @property
    def ebar(self) -> float:
        return self.choice.ebar

    @property
    def field_energy(self) -> float:
        """The largest field energy on the path and at the start, J."""
        return self.choice.path_energy


def _field_energy(report: DesignReport) -> float:
    energies = [report.path_energy_max] + [e for _, _, e, _ in report.start_energies]
    if not all(math.isfinite(e) for e in energies):
        raise CasprError(f"{report.spec.source}: the field energy is not finite on the path:\n  "
                         + "\n  ".join(report.errors or ["(no detail)"]))
    return max(energies)


def _overrides(model: CasprModel, gravity: Iterable[float] | None, orientation: Iterable[float] | None,
               radius: float | None, speed: float | None,
               period: float | None) -> tuple[tuple[float, ...] | None, tuple[float, ...] | None]:
    """The overrides, checked against the model: gravity in pvfc's space, an orientation per rotation
    coordinate, positive radius, speed and period."""
    g = None if gravity is None else tuple(float(v) for v in gravity)
    if g is not None and len(g) != model.space:
        raise CasprError(f"--gravity: a {model.kind} moves in {model.space} dimensions: give {model.space} numbers "
                         f"(m/s^2, pvfc's axes), got {len(g)}")
    o = None if orientation is None else tuple(float(v) for v in orientation)
    dof = model.nq - model.space
    if o is not None and len(o) != dof:
        raise CasprError(f"--orientation: a {model.kind} has {dof} orientation coordinate{'s' if dof != 1 else ''} "
                         f"(rad), got {len(o)} number{'s' if len(o) != 1 else ''}")
    for name, value in (("--radius", radius), ("--speed", speed), ("--period", period)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise CasprError(f"{name}: must be a positive number, got {value!r}")
    return g, o


def convert(bodies: str | Path, cables: str | Path, cable_set: str | None = None, *,
            source: str = "converted.toml", radius: float | None = None, speed: float | None = None,
            period: float | None = None, gravity: Iterable[float] | None = None,
            orientation: Iterable[float] | None = None) -> Conversion:
    """Read a CASPR model, fit the task to it (fit_task: the circle through the start, its speed and the period
    that pass the design check's path checks with a margin; the overrides fix theirs), choose Ebar from the field
    energy on the path (a first design check) and in the tube around it (choose_ebar), and check the result;
    CasprError (a SpecError) if the model cannot be imported, no path fits (naming the check) or the converted
    spec fails its design check. Writes nothing."""
    from pvfc.modeling.checks import design_report  # local imports: they need casadi, reading does not
    from pvfc.modeling.controller import Controller

    model = read_model(bodies, cables, cable_set)
    g, o = _overrides(model, gravity, orientation, radius, speed, period)
    probe = parse_text(render_spec(model, EBAR_PROBE, gravity=g, orientation=o), source)
    controller = Controller(probe)  # the robot's model: every spec below differs from the probe in parameters only
    try:
        fit = fit_task(probe, controller, radius=radius, speed=speed, period=period)
    except NoPathFits as exc:
        raise CasprError(f"{source}: {exc}; nothing written") from exc
    fitted = parse_text(render_spec(model, EBAR_PROBE, fit=fit, gravity=g, orientation=o), source)
    path_energy = _field_energy(design_report(fitted, controller))
    tube = tube_energy(fitted, controller)
    if not math.isfinite(tube.energy):
        raise CasprError(f"{source}: the field energy V^T M V/2 is not finite in the tube around the path, "
                         f"e.g. at q = {list(tube.q)}")
    choice = choose_ebar(path_energy, tube)
    text = render_spec(model, choice.ebar, choice, fit=fit, gravity=g, orientation=o)
    spec = parse_text(text, source)
    report = design_report(spec, controller)
    if report.errors:
        raise CasprError(f"{source}: the converted spec fails its design check, nothing written:\n  "
                         + "\n  ".join(report.errors))
    return Conversion(model=model, text=text, spec=spec, report=report, choice=choice, fit=fit)


def write_spec(text: str, path: str | Path) -> Path:
    """Write the spec text (UTF-8); CasprError (a SpecError) if the path cannot be written."""
    path = Path(path)
    if path.is_dir():
        raise CasprError(f"--out {path}: is a directory; give the spec file to write")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CasprError(f"--out {path}: cannot write: {exc.strerror or exc}") from exc
    return path
