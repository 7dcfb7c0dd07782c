"""Robot specification: a TOML file, validated on load into frozen dataclasses.

Every error names the file, the TOML key (with its index for arrays of tables) and the value.
"""
from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .reader import EULER_BETA_MAX as EULER_BETA_MAX  # re-exported: the spec's names
from .reader import Reader as _Reader
from .reader import SpecError as SpecError
from .reader import euler_beta_problem as euler_beta_problem

GAMMA_MODES = ("fixed", "adaptive")
# Flywheel update between samples: "energy" books the cables' work exactly (the default), "euler" is the
# paper's explicit Euler step.
FLYWHEEL_UPDATES = ("energy", "euler")
# the paper's one point of the null space, or the whole null space (modeling.distribution)
TENSION_DISTRIBUTIONS = ("null_space", "paper", "paper_only")
ELBOW_SIGNS = ("positive", "negative")
# Robot kinds (docs/spec.md): the planar serial arm, and parallel robots whose end effector is one body.
ROBOT_KINDS = ("serial", "point_mass", "planar_platform", "spatial_platform")
PARALLEL_DOF = {"point_mass": 2, "planar_platform": 3, "spatial_platform": 6}
# Dimension of the space the robot moves in (positions, anchors, gravity).
KIND_SPACE = {"serial": 2, "point_mass": 2, "planar_platform": 2, "spatial_platform": 3}
# Orientation coordinates after the position ones: theta (planar), XYZ Euler angles alpha, beta, gamma (spatial).
ORIENTATION_DOF = {"serial": 0, "point_mass": 0, "planar_platform": 1, "spatial_platform": 3}
# Largest robot a spec may describe. The verification bench's C master and sensing model hold fixed-size
# arrays of that many cables and joints (runtime/c/pvfc_io.h), and the CasADi model, the generated C and the
# import's design check grow with the cable count (a 3,004-cable CASPR model ran for minutes in 0.5 GB).
MAX_CABLES = 64
MAX_LINKS = 8
# The generated step's exact tension interval has one support per (dof - 1)-subset of the cables; its code
# grows with their count (6 DOF, 12 cables: 792 supports, about 100,000 CasADi operations).
MAX_SUPPORTS = 5000


# Characters XML 1.0 cannot hold at all (not even as a character reference): C0 controls other than tab,
# newline and carriage return, UTF-16 surrogates, U+FFFE and U+FFFF. The description goes into every
# modelDescription.xml, the spec's file name into its comments.
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def printable_name(name: str) -> str:
    """A file name as it may go into generated text (C and XML comments, CSV headers): bytes that are not
    UTF-8 (os.fsdecode's lone surrogates), control characters and the characters XML cannot hold become
    U+FFFD, so that writing the text as UTF-8 never fails and the XML stays well-formed."""
    text = name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    return re.sub("[\x00-\x1f\x7f\ufffe\uffff]", "\ufffd", text)


@dataclass(frozen=True)
class Link:
    length: float
    mass: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Body:
    """The moving body of a parallel robot."""
    mass: float
    inertia: tuple[float, ...]  # (): point mass; (Izz,): planar; (Ixx, Iyy, Izz, Ixy, Ixz, Iyz): spatial, about the COM
    com: tuple[float, ...]      # COM in the body frame, relative to the reference point


@dataclass(frozen=True)
class Cable:
    anchor: tuple[float, ...]
    link: int = 0      # serial arm: 1-based link index, as in the TOML file
    attach: float = 0.0  # serial arm: distance along the link from its proximal joint
    point: tuple[float, ...] = ()  # platforms: attachment point in the body frame


@dataclass(frozen=True)
class FieldSpec:
    kind: str
    params: tuple[tuple[str, float], ...]  # flattened (name, value) in the field's own order

    def value(self, name: str) -> float:
        return dict(self.params)[name]


@dataclass(frozen=True)
class ControllerSpec:
    m_f: float
    Ebar: float
    gamma: float
    gamma_mode: str
    period: float
    energy_guard: bool = True        # cap the augmented energy at Ebar at every sample
    flywheel_update: str = "energy"  # one of FLYWHEEL_UPDATES
    energy_refill: float = 0.0       # W: bounded refill of the flywheel below Ebar (0: strictly passive)
    tension_distribution: str = "null_space"  # one of TENSION_DISTRIBUTIONS

    @property
    def null_space_search(self) -> bool:
        """The generated code holds the search over the whole null space (the interval and distribution
        kernels, a run-time tension_distribution switch); "paper_only" leaves it out for a smaller image."""
        return self.tension_distribution != "paper_only"

    @property
    def paper_distribution(self) -> bool:
        """The controller starts with the paper's distribution (tension_distribution = 0, or no switch)."""
        return self.tension_distribution != "null_space"


@dataclass(frozen=True)
class StartSpec:
    q: tuple[float, ...] | None
    position: tuple[float, ...] | None  # serial: end effector (x, y); parallel: the reference point
    elbow: str


@dataclass(frozen=True)
class RobotSpec:
    name: str
    description: str
    links: tuple[Link, ...]
    cables: tuple[Cable, ...]
    T_min: tuple[float, ...]
    T_max: tuple[float, ...]
    field: FieldSpec
    controller: ControllerSpec
    start: StartSpec
    source: str  # file name the spec came from, used in provenance headers
    kind: str = "serial"  # one of ROBOT_KINDS
    gravity: tuple[float, ...] = (0.0, 0.0)  # m/s^2, in the robot's space (KIND_SPACE entries)
    body: Body | None = None  # parallel kinds

    @property
    def nq(self) -> int:
        return len(self.links) if self.kind == "serial" else PARALLEL_DOF[self.kind]

    @property
    def space(self) -> int:
        """Dimension of the robot's space: 2 (planar kinds) or 3."""
        return KIND_SPACE[self.kind]

    @property
    def parallel(self) -> bool:
        return self.kind != "serial"

    @property
    def has_gravity(self) -> bool:
        return any(g != 0.0 for g in self.gravity)

    @property
    def nt(self) -> int:
        return len(self.cables)

    @property
    def nf(self) -> int:
        return self.nt - self.nq


_PARALLEL_COORDINATES = {
    "point_mass": (("x", "m"), ("y", "m")),
    "planar_platform": (("x", "m"), ("y", "m"), ("platform angle theta", "rad")),
    "spatial_platform": (("x", "m"), ("y", "m"), ("z", "m"), ("XYZ Euler angle alpha", "rad"),
                         ("XYZ Euler angle beta", "rad"), ("XYZ Euler angle gamma", "rad")),
}


def spec_digest(spec: RobotSpec) -> str:
    """SHA-256 (hex) of the parsed spec, not of its file's comments: what everything built from it depends on."""
    return hashlib.sha256(repr(spec).encode()).hexdigest()


def coordinates(spec: RobotSpec) -> tuple[tuple[str, str], ...]:
    """(description, unit) of each generalised coordinate q_i."""
    if spec.kind == "serial":
        return tuple((f"joint angle {i + 1} (relative)", "rad") for i in range(spec.nq))
    return tuple((f"{text} of the reference point" if unit == "m" else text, unit)
                 for text, unit in _PARALLEL_COORDINATES[spec.kind])


_TABLE_LIMITS = {"cable": (MAX_CABLES, "cables"), "link": (MAX_LINKS, "links")}


def _tables(reader: _Reader, name: str) -> list[_Reader]:
    value = reader.raw(name)
    if not isinstance(value, list) or not value:
        reader.fail(f"must be a non-empty array of tables ([[{name}]])", name)
    limit, what = _TABLE_LIMITS.get(name, (None, ""))
    if limit is not None and len(value) > limit:
        reader.fail(f"{len(value)} {what}: pvfc handles at most {limit} (the bench's C master and sensing model "
                    f"hold that many; code generation and the design check grow with the count)", name)
    return [_Reader(reader.source, f"{name}[{i + 1}]", t) for i, t in enumerate(value)]


def _limits(reader: _Reader, name: str, n: int) -> tuple[float, ...]:
    value = reader.raw(name)
    if isinstance(value, list):
        return reader.vector(name, n)
    return (reader.number(name),) * n


def check_limits(reader: _Reader, T_min, T_max, order_key: str = "T_max") -> None:
    """Per cable: 0 <= T_min < T_max. `order_key` is the key blamed when the two are in the wrong order."""
    for i, (lo, hi) in enumerate(zip(T_min, T_max)):
        if lo < 0.0:
            reader.fail(f"cable {i + 1}: a cable cannot push, T_min must be >= 0, got {lo:g}", "T_min")
        if not lo < hi:
            reader.fail(f"cable {i + 1}: T_max = {hi:g} must exceed T_min = {lo:g}", order_key)


def _check_ranges(lim: _Reader, fr: _Reader, cr: _Reader, T_min, T_max, field: FieldSpec,
                  controller: ControllerSpec) -> None:
    """Every value that becomes a controller parameter must be in that parameter's range
    (modeling.variables.parameter_range): the table the FMU and the C step check too."""
    from .ranges import H_MAX_FACTOR, parameter_error  # below spec: no import cycle

    def check(reader: _Reader, key: str, name: str, value: float, what: str = "") -> None:
        problem = parameter_error(name, value)
        if problem is not None:
            reader.fail(f"{what}{problem}", key)

    for name, values in (("T_min", T_min), ("T_max", T_max)):
        for i, value in enumerate(values):
            check(lim, name, name, value, f"cable {i + 1}: " if len(set(values)) > 1 else "")
    from .fields import spec_key

    for name, value in field.params:
        key = spec_key(name)
        check(fr, key, name, value, f"{name}: " if key != name else "")
    check(cr, "gamma", "gamma_nominal", controller.gamma)
    check(cr, "Ebar", "Ebar", controller.Ebar)
    check(cr, "m_f", "m_f", controller.m_f)
    check(cr, "energy_refill", "energy_refill", controller.energy_refill)
    check(cr, "period", "h_max", H_MAX_FACTOR * controller.period,
          f"{H_MAX_FACTOR:g} x period (the default h_max) ")


def _identity(top: _Reader) -> tuple[str, str]:
    name = top.string("name")
    if not re.fullmatch(r"[a-z][a-z0-9_]{0,31}", name):
        top.fail(f"must be a lowercase C identifier (it prefixes the generated C symbols), got {name!r}", "name")
    description = top.string("description", "")
    if "*/" in description or any(ord(ch) < 32 for ch in description):
        top.fail(f"must be one line without '*/' (it goes into C comments), got {description!r}", "description")
    bad = _NOT_XML.search(description)
    if bad:
        top.fail(f"character U+{ord(bad.group()):04X} at position {bad.start()} cannot be written in XML (the "
                 f"description goes into the FMUs' modelDescription.xml), got {description!r}", "description")
    return name, description


def _links(top: _Reader) -> list[Link]:
    links = []
    for r in _tables(top, "link"):
        # physical ranges: a cable robot's links, from millimetres and grams to a hundred metres and tonnes
        length = r.number("length", low=1e-3, high=1e2)
        link = Link(length=length, mass=r.number("mass", low=1e-3, high=1e4),
                    com=r.number("com", low=0.0, high=length),
                    inertia=r.number("inertia", low=0.0, high=1e5))
        if link.inertia + link.mass * link.com ** 2 <= 0.0:
            # the link would add no inertia about its own joint: M(q) singular
            r.fail("a point mass at the joint (com = 0) needs inertia > 0, else M(q) is singular", "inertia")
        r.finish()
        links.append(link)
    if len(links) < 2:
        top.fail(f"needs at least 2 links for a planar end-effector task, got {len(links)}", "link")
    return links


def _cables(top: _Reader, links: list[Link]) -> list[Cable]:
    cables = []
    for r in _tables(top, "cable"):
        anchor = r.vector("anchor", 2)
        link_index = r.raw("link")
        if isinstance(link_index, bool) or not isinstance(link_index, int) or not 1 <= link_index <= len(links):
            r.fail(f"must be an integer between 1 and {len(links)} (the number of links), got {link_index!r}", "link")
        attach = r.number("attach", low=0.0, high=links[link_index - 1].length)
        if max(abs(anchor[0]), abs(anchor[1])) > 1e3:
            r.fail(f"must be within 1000 m of the base joint, got {list(anchor)}", "anchor")
        if link_index == 1 and attach == 0.0:
            r.fail("a cable attached at the base joint has no moment arm about any joint: it can pull but never "
                   "move the arm; attach it further along the link", "attach")
        if link_index == 1 and anchor == (0.0, 0.0):
            r.fail("a cable on link 1 anchored at the base joint pulls along the link: it has no moment arm "
                   "about any joint; move the anchor", "anchor")
        r.finish()
        cables.append(Cable(anchor=(anchor[0], anchor[1]), link=link_index, attach=attach))
    if len(cables) <= len(links):
        top.fail(f"needs more cables than links (redundant actuation), got {len(cables)} cables "
                 f"for {len(links)} links", "cable")
    _check_supports(top, len(cables), len(links))
    return cables


def _check_supports(top: _Reader, n_cables: int, dof: int) -> None:
    supports = math.comb(n_cables, dof - 1)
    if supports > MAX_SUPPORTS:
        top.fail(f"{n_cables} cables on {dof} degrees of freedom: the exact tension interval of the generated "
                 f"step has C({n_cables}, {dof - 1}) = {supports:,} supports, and pvfc generates at most "
                 f"{MAX_SUPPORTS:,} (its code grows with them); use fewer cables", "cable")


def _field(fr: _Reader, kind: str = "serial") -> FieldSpec:
    # below spec (fields reads with modeling.reader), imported here only because it needs casadi
    from .fields import field_kinds, read_orientation

    kinds = field_kinds()
    name = fr.string("kind", choices=tuple(sorted(kinds)))
    space = KIND_SPACE[kind]
    if space not in kinds[name].spaces:
        article = "an" if name[0] in "aeiou" else "a"
        fr.fail(f"{article} {name} is a planar path; a {kind} moves in space: use kind = \"circle\" (with a normal)",
                "kind")
    params = kinds[name].read_params(fr, space) + read_orientation(fr, kind)
    field = FieldSpec(kind=name, params=params)
    fr.finish()
    return field


def _controller(cr: _Reader) -> ControllerSpec:
    controller = ControllerSpec(
        m_f=cr.number("m_f", low=0.0, low_open=True),
        Ebar=cr.number("Ebar", low=0.0, low_open=True),
        gamma=cr.number("gamma", low=0.0),
        gamma_mode=cr.string("gamma_mode", "fixed", GAMMA_MODES),
        # sampled-data PVFC: the error the energy books and guard remove grows with h; a cable robot's
        # control loop runs from 10 kHz to 10 Hz
        period=cr.number("period", low=0.0, low_open=True, high=0.1),
        energy_guard=cr.boolean("energy_guard", True),
        flywheel_update=cr.string("flywheel_update", "energy", FLYWHEEL_UPDATES),
        energy_refill=cr.number("energy_refill", 0.0, low=0.0),
        tension_distribution=cr.string("tension_distribution", "null_space", TENSION_DISTRIBUTIONS),
    )
    cr.finish()
    return controller


def _start(sr: _Reader, nq: int, space: int, kind: str) -> StartSpec:
    q = sr.vector("q", nq, None)
    position = sr.vector("position", space, None)
    elbow = sr.string("elbow", "positive", ELBOW_SIGNS) if kind == "serial" else "positive"
    if (q is None) == (position is None):
        what = "joint angles" if kind == "serial" else "generalised coordinates"
        point = "end effector" if kind == "serial" else "reference point"
        sr.fail(f"give exactly one of q ({what}) or position (of the {point})")
    problem = euler_beta_problem(q[4], "beta = q[5]") if kind == "spatial_platform" and q is not None else None
    if problem:
        sr.fail(problem, "q")
    sr.finish()
    return StartSpec(q=q, position=position, elbow=elbow)


def _kind(top: _Reader) -> tuple[str, tuple[float, ...]]:
    kind = top.string("kind", "serial", ROBOT_KINDS)
    space = KIND_SPACE[kind]
    gravity = top.vector("gravity", space, [0.0] * space)
    if math.sqrt(sum(g * g for g in gravity)) > 1e3:
        top.fail(f"must be at most 1000 m/s^2 in magnitude, got {list(gravity)}", "gravity")
    return kind, tuple(gravity)


def inertia_tensor(values: tuple[float, ...]) -> list[list[float]]:
    """[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] from (Ixx, Iyy, Izz[, Ixy, Ixz, Iyz])."""
    ixx, iyy, izz = values[:3]
    ixy, ixz, iyz = values[3:] if len(values) == 6 else (0.0, 0.0, 0.0)
    return [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]


def positive_definite(matrix: list[list[float]]) -> bool:
    """Sylvester's criterion on a symmetric 3 x 3 matrix."""
    (a, b, c), (_, d, e), (_, _, f) = matrix
    return a > 0.0 and a * d - b * b > 0.0 and (a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d)) > 0.0


def _not_physical(tensor: list[list[float]]) -> str:
    """Why a positive definite tensor is no rigid body's (its principal moments break the triangle
    inequality, I1 <= I2 + I3), or ""."""
    import numpy as np  # local: the spec module stays light for the common path

    moments = sorted(float(v) for v in np.linalg.eigvalsh(np.array(tensor)))
    if moments[2] > (moments[0] + moments[1]) * (1.0 + 1e-12):
        return (f"its principal moments {[round(m, 12) for m in moments]} break the triangle inequality "
                f"(the largest must not exceed the sum of the other two)")
    return ""


def _body(top: _Reader, kind: str) -> Body:
    br = _Reader(top.source, "body", top.raw("body"))
    mass = br.number("mass", low=1e-3, high=1e5)
    space = KIND_SPACE[kind]
    inertia: tuple[float, ...] = ()
    com: tuple[float, ...] = ()
    if kind == "planar_platform":
        inertia = (br.number("inertia", low=0.0, low_open=True, high=1e5),)
    elif kind == "spatial_platform":
        value = br.raw("inertia")
        if not isinstance(value, list) or len(value) not in (3, 6):
            br.fail(f"must be 3 numbers (Ixx, Iyy, Izz) or 6 (Ixx, Iyy, Izz, Ixy, Ixz, Iyz), got {value!r}", "inertia")
        inertia = br.vector("inertia", len(value))
        if not positive_definite(inertia_tensor(inertia)) or max(abs(v) for v in inertia) > 1e5:
            br.fail(f"must be a positive definite inertia tensor about the COM (Ixx, Iyy, Izz[, Ixy, Ixz, Iyz], "
                    f"entries at most 1e5 kg m^2), got {list(inertia)}", "inertia")
        problem = _not_physical(inertia_tensor(inertia))
        if problem:
            br.fail(f"{problem}: no rigid body has the inertia {list(inertia)}", "inertia")
    if kind != "point_mass":
        com = br.vector("com", space, [0.0] * space)
        if math.sqrt(sum(c * c for c in com)) > 1e2:
            br.fail(f"must be within 100 m of the reference point, got {list(com)}", "com")
    br.finish()
    return Body(mass=mass, inertia=tuple(inertia), com=tuple(com))


def _parallel_cables(top: _Reader, kind: str) -> list[Cable]:
    space, nq = KIND_SPACE[kind], PARALLEL_DOF[kind]
    cables = []
    for r in _tables(top, "cable"):
        anchor = r.vector("anchor", space)
        if max(abs(a) for a in anchor) > 1e3:
            r.fail(f"must be within 1000 m of the origin, got {list(anchor)}", "anchor")
        point: tuple[float, ...] = ()
        if kind != "point_mass":
            point = r.vector("attach", space)
            if math.sqrt(sum(c * c for c in point)) > 1e2:
                r.fail(f"must be within 100 m of the platform's reference point, got {list(point)}", "attach")
        r.finish()
        cables.append(Cable(anchor=tuple(anchor), point=tuple(point)))
    if len(cables) <= nq:
        top.fail(f"a {kind} has {nq} degrees of freedom and needs more cables than that (redundant actuation), "
                 f"got {len(cables)}", "cable")
    _check_supports(top, len(cables), nq)
    return cables


def parse_spec(data: dict[str, Any], source: str = "<spec>") -> RobotSpec:
    """Validate a parsed TOML document and return the robot it describes: its name, links, cables, limits,
    field, controller and start, each table checked where it is read, then every parameter against its
    one valid range."""
    top = _Reader(source, "", data)
    name, description = _identity(top)
    kind, gravity = _kind(top)
    body = None
    if kind == "serial":
        links = _links(top)
        cables = _cables(top, links)
    else:
        links, body = [], _body(top, kind)
        cables = _parallel_cables(top, kind)
    lim = _Reader(source, "limits", top.raw("limits"))
    T_min, T_max = _limits(lim, "T_min", len(cables)), _limits(lim, "T_max", len(cables))
    lim.finish()
    check_limits(lim, T_min, T_max)
    fr = _Reader(source, "field", top.raw("field"))
    field = _field(fr, kind)
    cr = _Reader(source, "controller", top.raw("controller"))
    controller = _controller(cr)
    _check_ranges(lim, fr, cr, T_min, T_max, field, controller)
    nq = len(links) if kind == "serial" else PARALLEL_DOF[kind]
    start = _start(_Reader(source, "start", top.raw("start")), nq, KIND_SPACE[kind], kind)
    top.finish()
    return RobotSpec(name=name, description=description, links=tuple(links), cables=tuple(cables),
                     T_min=T_min, T_max=T_max, field=field, controller=controller, start=start, source=source,
                     kind=kind, gravity=gravity, body=body)


BUILTIN_ROBOTS = ("seed", "arm3c8", "pointmass4", "planar4", "spatial8")


def load_spec(path: str | Path | None = None) -> RobotSpec:
    """Load a robot spec from a TOML file, or a built-in robot by name; None means the seed robot."""
    if path is None or str(path) in BUILTIN_ROBOTS:
        fname = f"{path or 'seed'}.toml"
        ref = resources.files("pvfc.robots").joinpath(fname)
        text, source = ref.read_text(encoding="utf-8"), fname
    else:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8-sig")  # a UTF-8 byte-order mark is fine
        except OSError as exc:
            raise SpecError(f"{p}: cannot read robot spec: {exc.strerror}") from exc
        except UnicodeDecodeError as exc:
            raise SpecError(f"{p}: not UTF-8 text (byte {exc.start}: {exc.reason})") from exc
        source = printable_name(p.name)
    return parse_spec(parse_toml(text, source), source)


# Python refuses to convert integers of more digits than this (sys.get_int_max_str_digits(), 4300 by default)
_LONG_INTEGER = re.compile(r"(?<![\w.])[+-]?\d(?:_?\d){4300,}")


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """The TOML document of a spec or scenario file; SpecError naming `source` (and where it can, the line)
    for anything tomllib refuses, including what it raises besides TOMLDecodeError."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{source}: not valid TOML: {exc}") from exc
    except RecursionError as exc:
        raise SpecError(f"{source}: not valid TOML: nested too deeply") from exc
    except ValueError as exc:  # int() of an integer literal with more than 4300 digits
        found = _LONG_INTEGER.search(text)
        where = f" (line {text.count(chr(10), 0, found.start()) + 1})" if found else ""
        raise SpecError(f"{source}: not valid TOML: an integer of more than 4300 digits{where}: {exc}") from exc


def builtin_spec_path(name: str) -> Path:
    """Path of a robot spec shipped with pvfc (seed, arm3c8, ...)."""
    ref = resources.files("pvfc.robots").joinpath(f"{name}.toml")
    return Path(str(ref))
