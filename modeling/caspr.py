"""Import a CASPR single-link cable robot (its bodies and cables XML files) as a pvfc spec (docs/caspr.md).

CASPR's conventions, kept as they are: the generalised coordinates q (PLANAR_XY: x, y, theta about z;
SPATIAL_EULER_XYZ: x, y, z, alpha, beta, gamma with R = Rx(alpha) Ry(beta) Rz(gamma); P_XY: x, y), R
mapping body-frame vectors to the base frame, a body point r (relative to the joint frame) at
r_parent + q_pos + R r, gravity 9.81 m/s^2 along -z of the base frame. What pvfc cannot represent is refused
with a CasprError that names the file, the element and the attribute.

Reading (read_model) is separate from rendering the TOML text (render_spec) and from writing it
(write_spec); convert() does all three steps short of writing, choosing Ebar from the field energy in a
tube around the path (tube_energy, choose_ebar) and checking the result with the design check.
"""
from __future__ import annotations

import json
import math
import re
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from .spec import EULER_BETA_MAX, KIND_SPACE, PARALLEL_DOF, RobotSpec, SpecError, parse_spec

if TYPE_CHECKING:
    from .checks import DesignReport

GRAVITY = 9.81  # m/s^2, CASPR's gravity constant, along -z of its base frame
# CASPR joint type -> pvfc kind
JOINT_KINDS = {"PLANAR_XY": "planar_platform", "SPATIAL_EULER_XYZ": "spatial_platform", "P_XY": "point_mass"}
# Why the other CASPR joint types are refused.
_REFUSED_JOINTS = {
    "T_XYZ": "a point mass translating in space has no pvfc kind (point_mass is planar: use P_XY)",
    "PLANAR_XZ": "pvfc's planar kinds move in the xy plane (rotate the model so the plane is xy: PLANAR_XY)",
    "PLANAR_YZ": "pvfc's planar kinds move in the xy plane (rotate the model so the plane is xy: PLANAR_XY)",
}
# Defaults of the [field] and [controller] sections (docs/caspr.md#the-defaults)
RADIUS_FRACTION = 0.05           # circle radius: this fraction of the anchors' bounding box ...
RADIUS_RANGE = (0.02, 0.5)       # ... clipped to this range, m
SPEED_PER_RADIUS = 0.5           # path speed, radii per second: one lap in 4 pi s
ORIENTATION_SIGMA = 0.3          # rad
EBAR_PROBE = 1.0                 # J, Ebar of the first design check (which only measures the field energy)
# Ebar (docs/caspr.md#the-defaults, tube_energy): the field energy's maximum over a tube around the path
EBAR_TUBE_FACTOR = 1.25          # Ebar = this x the largest field energy in the tube, ...
EBAR_FACTOR = 1.5                # ... and at least this x the largest on the path and at the start
TUBE_PATH_POINTS = 36            # path points the tube is sampled at
TUBE_REACH = 2.0                 # the tube reaches this many sigma out of the path (and off its plane) ...
TUBE_INNER = 0.9                 # ... and inwards at most this fraction of the radius (the centre is singular)
TUBE_OFFSETS = 25                # in-plane offsets sampled along the normal, from inside to outside
TUBE_HEIGHTS = 17                # offsets off the plane (spatial), -TUBE_REACH sigma .. +TUBE_REACH sigma
TUBE_ANGLES = 9                  # orientation deviations per coordinate, -sigma_rot .. +sigma_rot
CONTROLLER_DEFAULTS: tuple[tuple[str, float | str, str], ...] = (
    ("m_f", 1.0, "kg, flywheel inertia per axis"),
    ("gamma", 1.0, "nominal coupling gain"),
    ("gamma_mode", "adaptive", "clamped into the exact box interval"),
    ("period", 0.001, "s, control period"),
)
_COORDINATES = {"point_mass": "x, y [m]", "planar_platform": "x, y [m], theta [rad]",
                "spatial_platform": "x, y, z [m], alpha, beta, gamma [rad] (XYZ Euler angles)"}


class CasprError(SpecError):
    """A CASPR model pvfc cannot import; the message names the file, the element and the attribute."""


# --- XML access that knows where it is ---------------------------------------------------------------------

@dataclass(frozen=True)
class _Node:
    file: str  # file name, for messages
    path: str  # e.g. <link_rigid num="1" name="Link 1">/<physical>/<mass>
    el: ET.Element

    def fail(self, message: str, attribute: str | None = None) -> NoReturn:
        where = f"{self.path} attribute {attribute}" if attribute else self.path
        raise CasprError(f"{self.file}: {where}: {message}")

    def sub(self, el: ET.Element, label: str | None = None) -> _Node:
        return _Node(self.file, f"{self.path}/{label or '<' + el.tag + '>'}", el)

    def find(self, tag: str) -> _Node | None:
        el = self.el.find(tag)
        return None if el is None else self.sub(el)

    def child(self, tag: str) -> _Node:
        node = self.find(tag)
        if node is None:
            self.fail(f"missing <{tag}>")
        return node

    def children(self) -> list[ET.Element]:
        return list(self.el)

    def text(self) -> str:
        text = (self.el.text or "").strip()
        if not text:
            self.fail("empty: a value is needed here")
        return text

    def number(self) -> float:
        return _numbers(self, self.text(), None, None)[0]

    def vector(self, size: int) -> tuple[float, ...]:
        return _numbers(self, self.text(), size, None)

    def attr(self, name: str) -> str | None:
        return self.el.get(name)

    def attr_vector(self, name: str, size: int) -> tuple[float, ...]:
        value = self.attr(name)
        if value is None or not value.strip():
            self.fail("missing: CASPR needs it, and pvfc's start is read from it", name)
        return _numbers(self, value, size, name)


def _label(el: ET.Element, *attributes: str, suffix: str = "") -> str:
    """<tag a="..." b="..."> for messages."""
    attrs = "".join(f" {a}={json.dumps(el.get(a) or '', ensure_ascii=False)}" for a in attributes)
    return f"<{el.tag}{attrs}>{suffix}"


def _in_plane(node: _Node, point: tuple[float, ...], joint: str, what: str = "") -> None:
    """A planar model lives in the plane z = 0."""
    if point[2] != 0.0:
        node.fail(f"{what}{list(point)}: a {joint} model moves in the plane z = 0, so z must be 0, got {point[2]!r}")


def _numbers(node: _Node, text: str, size: int | None, attribute: str | None) -> tuple[float, ...]:
    """Whitespace-separated finite numbers (CASPR's StringToVector), `size` of them unless None (then one)."""
    tokens = text.split()
    want = 1 if size is None else size
    if len(tokens) != want:
        node.fail(f"needs {want} number{'s' if want > 1 else ''}, got {len(tokens)} ({text.strip()!r})", attribute)
    values = []
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            node.fail(f"{token!r} is not a number ({text.strip()!r})", attribute)
        if not math.isfinite(value):
            node.fail(f"must be finite, got {token!r} ({text.strip()!r})", attribute)
        values.append(value + 0.0)  # + 0.0: -0.0 becomes 0.0, nothing else changes
    return tuple(values)


def _root(path: Path) -> _Node:
    try:
        tree = ET.parse(path)
    except OSError as exc:
        raise CasprError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except ET.ParseError as exc:
        raise CasprError(f"{path.name}: not well-formed XML: {exc}") from exc
    root = tree.getroot()
    return _Node(path.name, f"<{root.tag}>", root)


# --- the body --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CasprBody:
    """The one link of a CASPR single-link model, in CASPR's terms."""
    name: str                       # <link_rigid name=...>
    joint: str                      # <joint type=...>
    q_initial: tuple[float, ...]    # <joint q_initial=...>
    mass: float                     # kg
    com: tuple[float, float, float]  # <com_location>: COM relative to the joint frame, in the body frame
    inertia: tuple[float, ...]      # about the COM, body axes: Ixx, Iyy, Izz, Ixy, Ixz, Iyz (point mass: ())
    inertia_ref: str                # "com" or "joint": what <inertia ref=...> said
    parent_location: tuple[float, float, float]  # <parent><location>: joint frame origin at q = 0, base frame

    @property
    def kind(self) -> str:
        return JOINT_KINDS[self.joint]


def _link(root: _Node) -> _Node:
    """The one <link_rigid> under <links> (root <links>, or <bodies_system><links>)."""
    links = root if root.el.tag == "links" else root.find("links")
    if links is None:
        root.fail("no <links> element: not a CASPR bodies file")
    found = [el for el in links.children() if el.tag.startswith("link")]
    if not found:
        links.fail("no <link_rigid>: a CASPR model needs one link")
    if len(found) > 1:
        names = ", ".join(_label(el, "num", "name") for el in found)
        links.fail(f"{len(found)} links ({names}): a multi-link (MCDM) model; pvfc imports single-link (SCDM) "
                   f"models only, one rigid body moved by the cables")
    el = found[0]
    node = links.sub(el, _label(el, "num", "name"))
    if el.tag != "link_rigid":
        node.fail(f"<{el.tag}> is not a CASPR link type pvfc knows (<link_rigid>)")
    if el.get("num") != "1":
        node.fail(f"the only link must be num=\"1\", got {el.get('num')!r}", "num")
    return node


def _joint(link: _Node) -> tuple[str, tuple[float, ...]]:
    joint = link.find("joint")
    if joint is None:
        if link.find("joint_type") is not None:
            link.child("joint_type").fail("the old CASPR format; write <joint type=\"...\" q_initial=\"...\"/> "
                                          "(the initial pose is pvfc's start)")
        link.fail("missing <joint>")
    jtype = joint.attr("type")
    if jtype is None:
        joint.fail("missing", "type")
    if jtype not in JOINT_KINDS:
        reason = _REFUSED_JOINTS.get(jtype, "pvfc has no robot kind for it")
        joint.fail(f"joint type {jtype!r}: {reason}; pvfc imports "
                   + ", ".join(f"{j} ({k})" for j, k in JOINT_KINDS.items()), "type")
    if (joint.attr("actuated") or "").strip().lower() == "true":
        joint.fail("an actuated joint: pvfc's robots are driven by their cables only", "actuated")
    return jtype, joint.attr_vector("q_initial", PARALLEL_DOF[JOINT_KINDS[jtype]])


_INERTIA_KEYS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")


def _tensor(v: tuple[float, ...]) -> list[list[float]]:
    """CASPR's inertia matrix from (Ixx, Iyy, Izz, Ixy, Ixz, Iyz): the entries as written, no sign change."""
    return [[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]]


def _about_com(values: tuple[float, ...], mass: float, com: tuple[float, ...]) -> tuple[float, ...]:
    """Parallel-axis theorem, as CASPR applies it to ref="joint": I_G = I_O - m (|r|^2 E - r r^T), r the COM."""
    r2 = sum(c * c for c in com)
    t = _tensor(values)
    g = [[t[i][j] - mass * ((r2 if i == j else 0.0) - com[i] * com[j]) for j in range(3)] for i in range(3)]
    return (g[0][0], g[1][1], g[2][2], g[0][1], g[0][2], g[1][2])


def _positive_definite(t: list[list[float]]) -> bool:
    (a, b, c), (_, d, e), (_, _, f) = t
    return a > 0.0 and a * d - b * b > 0.0 and a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d) > 0.0


def _inertia(physical: _Node, kind: str, mass: float, com: tuple[float, ...]) -> tuple[tuple[float, ...], str]:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the COM, and the reference as written; () for a point mass."""
    if kind == "point_mass":
        return (), ""
    node = physical.child("inertia")
    ref = (node.attr("ref") or "").strip()
    if ref.lower() not in ("com", "joint"):
        node.fail(f"must be \"com\" or \"joint\" (the point the inertia is given about), got {ref!r}", "ref")
    values = tuple(node.child(key).number() for key in _INERTIA_KEYS)
    about_com = values if ref.lower() == "com" else _about_com(values, mass, com)
    if kind == "planar_platform" and not about_com[2] > 0.0:
        node.fail(f"Izz about the COM must be > 0 for a rotating platform, got {about_com[2]!r}"
                  + (" (after the parallel-axis theorem)" if ref.lower() == "joint" else ""))
    if kind == "spatial_platform" and not _positive_definite(_tensor(about_com)):
        node.fail(f"the inertia tensor about the COM (Ixx, Iyy, Izz, Ixy, Ixz, Iyz = {list(about_com)}) is not "
                  f"positive definite" + (" (after the parallel-axis theorem)" if ref.lower() == "joint" else ""))
    return about_com, ref.lower()


def _parent(link: _Node) -> tuple[float, float, float]:
    parent = link.child("parent")
    num = parent.child("num")
    if num.text() != "0":
        num.fail(f"the only link's parent must be the base (0), got {num.text()!r}")
    location = parent.child("location")
    x, y, z = location.vector(3)
    return (x, y, z)


def read_bodies(path: str | Path) -> CasprBody:
    """The single link of a CASPR bodies file; CasprError for anything pvfc cannot represent."""
    link = _link(_root(Path(path)))
    jtype, q_initial = _joint(link)
    kind = JOINT_KINDS[jtype]
    if kind == "spatial_platform" and abs(q_initial[4]) > EULER_BETA_MAX:
        link.child("joint").fail(f"beta = {q_initial[4]!r} rad is within {math.pi / 2 - EULER_BETA_MAX:.2f} rad of "
                                 f"the XYZ Euler singularity at +-pi/2; pvfc needs |beta| <= {EULER_BETA_MAX:g} rad "
                                 f"at the start", "q_initial")
    physical = link.child("physical")
    mass_node = physical.child("mass")
    mass = mass_node.number()
    if not mass > 0.0:
        mass_node.fail(f"must be > 0 kg, got {mass!r}")
    com_node = physical.child("com_location")
    cx, cy, cz = com_node.vector(3)
    inertia, ref = _inertia(physical, kind, mass, (cx, cy, cz))
    parent = _parent(link)
    if KIND_SPACE[kind] == 2:
        _in_plane(com_node, (cx, cy, cz), jtype)
        _in_plane(link.child("parent").child("location"), parent, jtype)
    return CasprBody(name=link.el.get("name") or "", joint=jtype, q_initial=q_initial, mass=mass, com=(cx, cy, cz),
                     inertia=inertia, inertia_ref=ref, parent_location=parent)


# --- the cables ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CasprCable:
    name: str
    reference: str                           # attachment_reference: "joint" or "com"
    anchor: tuple[float, float, float]       # the link 0 <location>, base frame
    location: tuple[float, float, float]     # the link 1 <location> as written
    attach: tuple[float, float, float]       # the link 1 point relative to the joint frame (+ com if "com")
    force_min: float
    force_max: float


@dataclass(frozen=True)
class CasprCableSet:
    id: str
    how: str                        # how it was chosen, for the printed line
    available: tuple[str, ...]      # every cable set of the file
    cables: tuple[CasprCable, ...]


def _cable_sets(root: _Node) -> list[ET.Element]:
    if root.el.tag != "cables":
        root.fail("the root element must be <cables>: not a CASPR cables file")
    sets = [el for el in root.children() if el.tag == "cable_set"]
    if not sets:
        root.fail("no <cable_set>")
    return sets


def _choose_set(root: _Node, sets: list[ET.Element], wanted: str | None) -> tuple[ET.Element, str]:
    ids = [el.get("id") or "" for el in sets]
    listing = ", ".join(repr(i) for i in ids)
    if wanted is not None:
        if wanted not in ids:
            root.fail(f"no <cable_set id={json.dumps(wanted)}> (--cable-set); the file has {listing}")
        return sets[ids.index(wanted)], "chosen with --cable-set"
    default = root.attr("default_cable_set")
    if default:
        if default not in ids:
            root.fail(f"names {default!r}, which is not a <cable_set> of the file ({listing})", "default_cable_set")
        return sets[ids.index(default)], "the file's default_cable_set"
    if len(sets) == 1:
        return sets[0], "the only cable set of the file"
    return sets[0], f"the first of {len(sets)} cable sets ({listing}; the file names no default_cable_set)"


def _attachments(cable: _Node) -> tuple[_Node, _Node]:
    """(base attachment, link attachment), in either order."""
    att = cable.child("attachments")
    items = att.children()
    for i, el in enumerate(items):
        if el.tag != "attachment":
            att.sub(el, f"<{el.tag}> {i + 1}").fail(f"<{el.tag}>: pvfc knows point attachments (<attachment>) "
                                                    f"only, no pulleys")
    if len(items) != 2:
        att.fail(f"{len(items)} attachments: pvfc's cables run straight from one base point to one point of the "
                 f"link (2 attachments, one segment)")
    nodes = [att.sub(el, f"<attachment> {i + 1}") for i, el in enumerate(items)]
    links = [n.child("link").text() for n in nodes]
    if sorted(links) != ["0", "1"]:
        att.fail(f"the attachments are on links {' and '.join(links)}: one must be on the base (0), the other on "
                 f"the link (1)")
    return (nodes[0], nodes[1]) if links[0] == "0" else (nodes[1], nodes[0])


def _force(props: _Node, tag: str, cable: _Node) -> float:
    node = props.find(tag)
    if node is None:
        cable.fail(f"no <properties>/<{tag}>: pvfc's [limits] need the tension limits of every cable")
    value = node.number()
    if value < 0.0:
        node.fail(f"a cable cannot push: must be >= 0 N, got {value!r}")
    return value


def _cable(cable: _Node, body: CasprBody) -> CasprCable:
    ref = (cable.attr("attachment_reference") or "").strip()
    if ref not in ("joint", "com"):
        cable.fail(f"must be \"joint\" or \"com\", got {ref!r}", "attachment_reference")
    props = cable.child("properties")
    t_min, t_max = _force(props, "force_min", cable), _force(props, "force_max", cable)
    if not t_min < t_max:
        props.fail(f"<force_max> = {t_max!r} must exceed <force_min> = {t_min!r}")
    base, moving = _attachments(cable)
    base_loc, moving_loc = base.child("location"), moving.child("location")
    ax, ay, az = base_loc.vector(3)
    lx, ly, lz = moving_loc.vector(3)
    c = body.com
    attach = (lx + c[0], ly + c[1], lz + c[2]) if ref == "com" else (lx, ly, lz)
    if KIND_SPACE[body.kind] == 2:
        _in_plane(base_loc, (ax, ay, az), body.joint)
        _in_plane(moving_loc, attach, body.joint, "" if ref == "joint" else "with <com_location> added, ")
    return CasprCable(name=cable.el.get("name") or "", reference=ref, anchor=(ax, ay, az), location=(lx, ly, lz),
                      attach=attach, force_min=t_min, force_max=t_max)


def read_cables(path: str | Path, body: CasprBody, cable_set: str | None = None) -> CasprCableSet:
    """One cable set of a CASPR cables file: `cable_set`, else the file's default, else the first."""
    root = _root(Path(path))
    sets = _cable_sets(root)
    chosen, how = _choose_set(root, sets, cable_set)
    set_node = root.sub(chosen, _label(chosen, "id"))
    cables = []
    for i, el in enumerate(set_node.children()):
        node = set_node.sub(el, _label(el, "name", suffix=f" (cable {i + 1})"))
        if el.tag != "cable_ideal":
            node.fail(f"cable model <{el.tag}>: pvfc's cables are ideal (massless, inextensible): <cable_ideal> only")
        cables.append(_cable(node, body))
    nq = PARALLEL_DOF[body.kind]
    if len(cables) <= nq:
        set_node.fail(f"{len(cables)} cables for the {nq} degrees of freedom of a {body.joint} joint: pvfc needs "
                      f"more cables than degrees of freedom (redundant actuation)")
    return CasprCableSet(id=chosen.get("id") or "", how=how, available=tuple(el.get("id") or "" for el in sets),
                         cables=tuple(cables))


# --- the model in pvfc's frame ---------------------------------------------------------------------------

@dataclass(frozen=True)
class CasprModel:
    bodies_file: str
    cables_file: str
    body: CasprBody
    cable_set: CasprCableSet

    @property
    def kind(self) -> str:
        return self.body.kind

    @property
    def space(self) -> int:
        return KIND_SPACE[self.kind]

    @property
    def nq(self) -> int:
        return PARALLEL_DOF[self.kind]

    @property
    def nt(self) -> int:
        return len(self.cable_set.cables)

    @property
    def shift(self) -> tuple[float, ...]:
        """pvfc's origin in CASPR's base frame: the joint frame's origin at q = 0 (<parent><location>), for a
        point mass plus the point of the body the cables meet at."""
        p = self.body.parent_location
        c = self.cable_set.cables[0].attach if self.kind == "point_mass" else (0.0, 0.0, 0.0)
        return tuple(a + b for a, b in zip(p, c))

    def anchors(self) -> list[tuple[float, ...]]:
        s = self.shift
        return [tuple(a - b for a, b in zip(c.anchor, s))[: self.space] for c in self.cable_set.cables]

    def attachments(self) -> list[tuple[float, ...]]:
        return [c.attach[: self.space] for c in self.cable_set.cables]


def _check_point_mass(model: CasprModel) -> None:
    """pvfc's point mass: every cable pulls at the same point of the (translating) body."""
    cables = model.cable_set.cables
    first = cables[0].attach
    for i, c in enumerate(cables[1:], 2):
        if c.attach != first:
            raise CasprError(f"{model.cables_file}: <cables>/<cable_set id=\"{model.cable_set.id}\">/<cable_ideal name="
                             f"\"{c.name}\"> (cable {i}): attached at {list(c.attach)} of the link, cable 1 at "
                             f"{list(first)}: a P_XY body is a pvfc point_mass only if all its cables meet at one "
                             f"point")


def read_model(bodies: str | Path, cables: str | Path, cable_set: str | None = None) -> CasprModel:
    """Both files, checked for what pvfc can represent."""
    body = read_bodies(bodies)
    model = CasprModel(bodies_file=Path(bodies).name, cables_file=Path(cables).name, body=body,
                       cable_set=read_cables(cables, body, cable_set))
    if model.kind == "point_mass":
        _check_point_mass(model)
    return model


# --- the defaults ----------------------------------------------------------------------------------------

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
    q = model.body.q_initial
    center = (q[0] - radius,) + tuple(q[1:model.space])
    return FieldDefaults(radius=radius, extent=extent, center=center, sigma=radius,
                         speed=float(f"{SPEED_PER_RADIUS * radius:.3g}"), orientation=tuple(q[model.space:]))


# --- the TOML text ---------------------------------------------------------------------------------------

def _num(x: float) -> str:
    """repr: the shortest text that reads back as the same float."""
    return repr(float(x) + 0.0)


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def _str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)  # a JSON string is a TOML basic string


def spec_name(bodies_file: str) -> str:
    """[a-z][a-z0-9_]{0,31} from the bodies file's stem (IPAnema_1_bodies.xml -> ipanema_1)."""
    stem = Path(bodies_file).name.split(".")[0]
    stem = re.sub(r"_bodies$", "", stem, flags=re.I)
    name = re.sub(r"[^a-z0-9]+", "_", stem.lower()).strip("_") or "model"
    if not name[0].isalpha():
        name = "caspr_" + name
    return name[:32].rstrip("_")


def _description(model: CasprModel) -> str:
    text = (f"{model.body.name or model.bodies_file} (CASPR {model.body.joint}, cable set {model.cable_set.id}), "
            f"{model.kind.replace('_', ' ')}, {model.nt} cables")
    return re.sub(r"[\x00-\x1f\x7f]", " ", text).replace("*/", "* /")


def _header(model: CasprModel, version: str) -> list[str]:
    b, s = model.body, model.shift
    lines = [f"# converted by pvfc {version} from {model.bodies_file} and {model.cables_file} "
             f"(cable set {model.cable_set.id}) - edit the [field] and [controller] sections",
             f"# CASPR joint {b.joint}: q = ({_COORDINATES[model.kind]}), as CASPR's q_initial"
             + (", R = Rx(alpha) Ry(beta) Rz(gamma)" if model.kind == "spatial_platform" else "")
             + ("; R = rot_z(theta)" if model.kind == "planar_platform" else "")]
    if any(s):
        lines.append(f"# pvfc's origin is CASPR's point {list(s)} (the joint frame at q = 0"
                     + (" and the cables' common point" if model.kind == "point_mass" else "")
                     + "): the anchors below are CASPR's minus that point")
    return lines


def _top(model: CasprModel) -> list[str]:
    gravity = f"[0.0, 0.0, {_num(-GRAVITY)}]" if model.space == 3 else "[0.0, 0.0]"
    why = f"CASPR's gravity, {GRAVITY:g} along -z" + ("" if model.space == 3 else ", normal to the xy plane")
    return [f"name = {_str(spec_name(model.bodies_file))}", f"description = {_str(_description(model))}",
            f"kind = {_str(model.kind)}", f"gravity = {gravity}  # m/s^2: {why}"]


def _body(model: CasprModel) -> list[str]:
    b = model.body
    lines = ["", "[body]", f"mass = {_num(b.mass)}  # kg, <mass>"]
    if model.kind == "point_mass":
        return lines
    how = "as given (ref=\"com\")" if b.inertia_ref == "com" else "from ref=\"joint\" by the parallel-axis theorem"
    if model.kind == "planar_platform":
        lines.append(f"inertia = {_num(b.inertia[2])}  # kg m^2, Izz about the COM, {how}")
    else:
        lines.append(f"inertia = {_vec(b.inertia)}  # kg m^2 about the COM, body axes: Ixx, Iyy, Izz, Ixy, Ixz, "
                     f"Iyz, {how}")
    lines.append(f"com = {_vec(b.com[:model.space])}  # m, <com_location>: relative to the joint frame")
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
                         + (f"  # <location> {_vec(c.location[:model.space])} + com" if c.reference == "com" else ""))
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


def _field(model: CasprModel, f: FieldDefaults) -> list[str]:
    lines = ["", "# a small circle through the start; move, resize or replace it (docs/spec.md)", "[field]",
             'kind = "circle"',
             f"center = {_vec(f.center)}  # m: the start position minus the radius along x"]
    if model.space == 3:
        lines.append("normal = [0.0, 0.0, 1.0]  # the circle lies in the horizontal plane of the start")
    lines += [f"radius = {_num(f.radius)}  # m: {RADIUS_FRACTION:g} x the anchors' bounding box ({_num(f.extent)} m), "
              f"clipped to [{RADIUS_RANGE[0]:g}, {RADIUS_RANGE[1]:g}]",
              f"sigma = {_num(f.sigma)}  # m: the radius",
              f"speed = {_num(f.speed)}  # m/s on the path: {SPEED_PER_RADIUS:g} radius per second"]
    if model.kind == "planar_platform":
        lines.append(f"orientation = {_num(f.orientation[0])}  # rad: the start angle theta")
    elif model.kind == "spatial_platform":
        lines.append(f"orientation = {_vec(f.orientation)}  # rad: the start's XYZ Euler angles")
    if f.orientation:
        lines.append(f"orientation_sigma = {_num(ORIENTATION_SIGMA)}  # rad")
    return lines


def _controller(ebar: float, choice: EbarChoice | None) -> list[str]:
    entries = CONTROLLER_DEFAULTS[:1] + (("Ebar", ebar, f"J: {_ebar_why(choice)}"),) + CONTROLLER_DEFAULTS[1:]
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
                version: str | None = None) -> str:
    """The spec's TOML text; `choice` is how Ebar was chosen (its comment), None for a first guess."""
    f = field_defaults(model)
    lines = _header(model, version or _version()) + _top(model) + _body(model) + _cables(model) + _limits(model)
    lines += _field(model, f) + _controller(ebar, choice)
    lines += ["", "[start]", f"q = {_vec(model.body.q_initial)}  # CASPR's q_initial: {_COORDINATES[model.kind]}"]
    return "\n".join(lines) + "\n"


# --- Ebar: the field energy over a tube around the path -----------------------------------------------------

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


def _field_energies(controller, p: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """V^T M V / 2 at each row of qs, one mapped call; inf where it is not finite."""
    n = len(qs)
    e = np.array(controller.field_function.map(n)(qs.T, np.repeat(p[:, None], n, axis=1))[2]).ravel()
    return np.where(np.isfinite(e), e, np.inf)


def tube_energy(spec: RobotSpec, controller=None, *, path_points: int = TUBE_PATH_POINTS,
                offsets: int = TUBE_OFFSETS, heights: int = TUBE_HEIGHTS, angles: int = TUBE_ANGLES) -> TubeEnergy:
    """The largest field energy V^T M V / 2 (Controller.field_function) over a tube around the circle of a
    parallel robot's spec, whose configuration is its coordinates, q = (point, orientation):

    1. at `path_points` points of the circle, every offset of tube_offsets (d in the plane, spatial: with
       every height h off it), at the orientation target;
    2. a platform, at each of those points on the path and at its worst offset of step 1: every combination
       of orientation deviations in [-sigma_rot, +sigma_rot], `angles` values per coordinate (both ends in).

    The field (docs/method.md) decays as exp(-delta^2) away from the path while its pull grows with delta, so
    its energy has a maximum, at about 0.7 sigma (and 0.7 sigma_rot) from the path: the tube holds it."""
    from .controller import Controller  # local imports: they need casadi, reading does not
    from .fields import ORIENTATION_PARAMS, SIGMA_ROT, field_class
    from .variables import parameter_vector_default

    if not spec.parallel or spec.field.kind != "circle":
        raise ValueError(f"tube_energy: a parallel robot's circle, got a {spec.kind} with a {spec.field.kind}")
    controller = controller or Controller(spec)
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


# --- conversion ------------------------------------------------------------------------------------------

def round_up(x: float, digits: int = 3) -> float:
    """The smallest number of `digits` significant digits that is >= x (x > 0)."""
    value = float(f"{x:.{digits}g}")
    if value >= x:
        return value
    step = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    value = float(f"{math.ceil(x / step) * step:.{digits}g}")
    return value if value >= x else float(f"{(math.ceil(x / step) + 1) * step:.{digits}g}")


def parse_text(text: str, source: str) -> RobotSpec:
    """The rendered text as a spec; a SpecError here is a converter bug or a value out of pvfc's ranges."""
    try:
        return parse_spec(tomllib.loads(text), source)
    except CasprError:
        raise
    except SpecError as exc:
        raise CasprError(f"the converted spec is not valid: {exc}") from exc


@dataclass(frozen=True)
class Conversion:
    model: CasprModel
    text: str
    spec: RobotSpec
    report: DesignReport
    choice: EbarChoice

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
        raise CasprError(f"{report.spec.source}: the field energy is not finite on the default path:\n  "
                         + "\n  ".join(report.errors or ["(no detail)"]))
    return max(energies)


def convert(bodies: str | Path, cables: str | Path, cable_set: str | None = None, *,
            source: str = "converted.toml") -> Conversion:
    """Read a CASPR model, choose Ebar from the field energy on the path (a first design check) and in the
    tube around it (choose_ebar), and check the result; CasprError (a SpecError) if the model cannot be
    imported or the converted spec fails its design check. Writes nothing."""
    from .checks import design_report  # local imports: they need casadi, reading does not
    from .controller import Controller

    model = read_model(bodies, cables, cable_set)
    probe = parse_text(render_spec(model, EBAR_PROBE), source)
    controller = Controller(probe)
    path_energy = _field_energy(design_report(probe, controller))
    tube = tube_energy(probe, controller)
    if not math.isfinite(tube.energy):
        raise CasprError(f"{source}: the field energy V^T M V/2 is not finite in the tube around the default path, "
                         f"e.g. at q = {list(tube.q)}")
    choice = choose_ebar(path_energy, tube)
    text = render_spec(model, choice.ebar, choice)
    spec = parse_text(text, source)
    report = design_report(spec)
    if report.errors:
        raise CasprError(f"{source}: the converted spec fails its design check, nothing written:\n  "
                         + "\n  ".join(report.errors))
    return Conversion(model=model, text=text, spec=spec, report=report, choice=choice)


def write_spec(text: str, path: str | Path) -> Path:
    """Write the spec text (UTF-8); SpecError if the path cannot be written."""
    path = Path(path)
    if path.is_dir():
        raise CasprError(f"--out {path}: is a directory; give the spec file to write")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CasprError(f"--out {path}: cannot write: {exc.strerror or exc}") from exc
    return path
