"""Read a CASPR single-link model (its bodies and cables XML files) into frozen dataclasses (docs/caspr.md).

CASPR's conventions, kept as they are: the generalised coordinates q (PLANAR_XY: x, y, theta about z;
PLANAR_YZ: y, z, theta about x; PLANAR_XZ: x, z, theta about y; SPATIAL_EULER_XYZ: x, y, z, alpha, beta, gamma
with R = Rx(alpha) Ry(beta) Rz(gamma); P_XY: x, y), R mapping body-frame vectors to the base frame, a body
point r (relative to the joint frame) at r_parent + q_pos + R r. The dataclasses hold CASPR's numbers in
CASPR's base frame; CasprModel gives them in pvfc's, where a planar joint's plane is pvfc's xy plane (PLANES:
a fixed cyclic permutation of the axes). Every refusal is made here: what pvfc cannot represent raises a
CasprError that names the file, the element and the attribute.
"""
from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
import xml.parsers.expat as expat
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

from pvfc.modeling.spec import (
    KIND_SPACE,
    MAX_CABLES,
    PARALLEL_DOF,
    SpecError,
    euler_beta_problem,
    inertia_tensor,
    positive_definite,
)

# CASPR joint type -> pvfc kind
JOINT_KINDS = {"PLANAR_XY": "planar_platform", "PLANAR_YZ": "planar_platform", "PLANAR_XZ": "planar_platform",
               "SPATIAL_EULER_XYZ": "spatial_platform", "P_XY": "point_mass"}
# pvfc's axes (x, y, z) as CASPR's base axes (0 = x, 1 = y, 2 = z), by joint: the joint's plane becomes pvfc's
# xy plane and its rotation axis pvfc's z. Each is a cyclic permutation (a rotation of the frame, no mirror),
# so CASPR's rotation angle theta turns the same way about pvfc's z: theta is kept as it is.
PLANES = {"PLANAR_XY": (0, 1, 2), "P_XY": (0, 1, 2), "SPATIAL_EULER_XYZ": (0, 1, 2),
          "PLANAR_YZ": (1, 2, 0),   # pvfc (x, y, z) = CASPR (y, z, x); theta about CASPR's x
          "PLANAR_XZ": (2, 0, 1)}   # pvfc (x, y, z) = CASPR (z, x, y); theta about CASPR's y
# The position entries of CASPR's q, as CASPR's base axes (PLANAR_XZ's q = (x, z, theta))
_Q_AXES = {"PLANAR_XY": (0, 1), "P_XY": (0, 1), "PLANAR_YZ": (1, 2), "PLANAR_XZ": (0, 2),
           "SPATIAL_EULER_XYZ": (0, 1, 2)}
AXIS_NAMES = "xyz"
# Why the other CASPR joint types are refused.
_REFUSED_JOINTS = {
    "T_XYZ": "a point mass translating in space has no pvfc kind (point_mass is planar: use P_XY)",
    "S_EULER_XYZ": "a spherical (orientation-only) platform has no pvfc kind: pvfc's platforms translate, and "
                   "its fields are paths of a point",
}


def permuted(joint: str, point: tuple[float, ...]) -> tuple[float, float, float]:
    """A CASPR base-frame (or body-frame) vector in pvfc's axes."""
    a = PLANES[joint]
    return (point[a[0]], point[a[1]], point[a[2]])


def q_to_pvfc(joint: str, q: tuple[float, ...]) -> tuple[float, ...]:
    """CASPR's generalised coordinates in pvfc's order: the positions along pvfc's x, y (, z), then the
    orientation as it is."""
    axes = _Q_AXES[joint]
    n = len(axes)
    return tuple(q[axes.index(a)] for a in PLANES[joint][:n]) + tuple(q[n:])
_INERTIA_KEYS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
# A decimal number in ASCII, or a NaN or an infinity (refused as not finite, by name). Python's float() also
# takes "1_000" and non-ASCII digits, which CASPR (MATLAB) does not read as those numbers.
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?|nan|inf|infinity)", re.ASCII | re.IGNORECASE)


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

    def attr(self, name: str) -> str | None:
        return self.el.get(name)

    def number(self) -> float:
        return self.numbers(self.text(), 1)[0]

    def vector(self, size: int) -> tuple[float, ...]:
        return self.numbers(self.text(), size)

    def attr_vector(self, name: str, size: int) -> tuple[float, ...]:
        value = self.attr(name)
        if value is None or not value.strip():
            self.fail("missing: CASPR needs it, and pvfc's start is read from it", name)
        return self.numbers(value, size, name)

    def numbers(self, text: str, size: int, attribute: str | None = None) -> tuple[float, ...]:
        """`size` whitespace-separated finite numbers (CASPR's StringToVector)."""
        tokens = text.split()
        if len(tokens) != size:
            self.fail(f"needs {size} number{'s' if size > 1 else ''}, got {len(tokens)} ({text.strip()!r})",
                      attribute)
        values = []
        for token in tokens:
            if not _NUMBER.fullmatch(token):
                self.fail(f"{token!r} is not a number ({text.strip()!r})", attribute)
            value = float(token)
            if not math.isfinite(value):
                self.fail(f"must be finite, got {token!r} ({text.strip()!r})", attribute)
            values.append(value + 0.0)  # + 0.0: -0.0 becomes 0.0, nothing else changes
        return tuple(values)


def _label(el: ET.Element, *attributes: str, suffix: str = "") -> str:
    """<tag a="..." b="..."> for messages."""
    attrs = "".join(f" {a}={json.dumps(el.get(a) or '', ensure_ascii=False)}" for a in attributes)
    return f"<{el.tag}{attrs}>{suffix}"


def _in_plane(node: _Node, point: tuple[float, ...], joint: str, what: str = "") -> None:
    """A planar model lives in its plane through the origin (PLANAR_XY and P_XY: z = 0; PLANAR_YZ: x = 0;
    PLANAR_XZ: y = 0)."""
    axis = PLANES[joint][2]
    name = AXIS_NAMES[axis]
    if point[axis] != 0.0:
        node.fail(f"{what}{list(point)}: a {joint} model moves in the plane {name} = 0, so {name} must be 0, "
                  f"got {point[axis]!r}")


_PREDEFINED_ENTITIES = frozenset(("amp", "lt", "gt", "quot", "apos"))
_ATTRIBUTE = re.compile(r"""([^\s=<>/"']+)\s*=\s*("[^"]*"|'[^']*')""")
_ENTITY_REF = re.compile(r"&([^#;&\s][^;&\s]*);")


def _undefined_entity_in_attribute(data: bytes) -> tuple[int, str, str, str] | None:
    """(line, element, attribute, entity) of the first reference to an entity that is neither predefined nor
    declared in the document, inside an attribute value, else None. With an external DTD (CASPR's files name
    one, which is never read) expat refuses such a reference in element text but drops it silently from an
    attribute: "0.1 &x; -0.05 0.1" would read as three numbers."""
    parser = expat.ParserCreate()
    declared: dict[str, str | None] = {}
    found: list[tuple[int, str, str, str]] = []

    def known(name: str, seen: frozenset[str]) -> bool:
        if name in _PREDEFINED_ENTITIES:
            return True
        value = declared.get(name)
        if value is None or name in seen:  # undeclared, external (not read) or recursive
            return False
        return all(known(ref, seen | {name}) for ref in _ENTITY_REF.findall(value))

    def entity_decl(name, is_parameter, value, base, system_id, public_id, notation) -> None:
        if not is_parameter:
            declared.setdefault(name, value)

    def markup(text: str) -> None:  # the default handler sees each start tag as written
        if found or not text.startswith("<") or text.startswith(("<!", "<?", "</")):
            return
        tag = re.match(r"<([^\s/>]+)", text)
        for attribute, quoted in _ATTRIBUTE.findall(text):
            for ref in _ENTITY_REF.findall(quoted):
                if not known(ref, frozenset()):
                    found.append((parser.CurrentLineNumber, tag.group(1) if tag else "?", attribute, ref))
                    return

    parser.EntityDeclHandler = entity_decl
    parser.DefaultHandler = markup
    parser.Parse(data, True)
    return found[0] if found else None


def _root(path: Path) -> _Node:
    try:
        data = path.read_bytes()
        root = ET.fromstring(data)
        undefined = _undefined_entity_in_attribute(data)
    except OSError as exc:
        raise CasprError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except (ET.ParseError, expat.ExpatError) as exc:
        raise CasprError(f"{path.name}: not well-formed XML: {exc}") from exc
    except (LookupError, ValueError) as exc:  # the XML declaration's encoding: unknown, or multi-byte (expat)
        raise CasprError(f"{path.name}: the encoding of its XML declaration cannot be read: {exc}") from exc
    if undefined is not None:
        line, tag, attribute, entity = undefined
        raise CasprError(f"{path.name}: line {line}: <{tag}> attribute {attribute}: undefined entity &{entity}; "
                         f"(pvfc reads no external DTD, and the value would silently lose it): write the value "
                         f"itself")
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
    inertia_ref: str                # "com" or "joint": what <inertia ref=...> said ("" for a point mass)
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
    q_initial = joint.attr_vector("q_initial", PARALLEL_DOF[JOINT_KINDS[jtype]])
    problem = euler_beta_problem(q_initial[4]) if JOINT_KINDS[jtype] == "spatial_platform" else None
    if problem:
        joint.fail(f"{problem} at the start", "q_initial")
    return jtype, q_initial


def _about_com(values: tuple[float, ...], mass: float, com: tuple[float, ...]) -> tuple[float, ...]:
    """Parallel-axis theorem, as CASPR applies it to ref="joint": I_G = I_O - m (|r|^2 E - r r^T), r the COM."""
    r2 = sum(c * c for c in com)
    t = inertia_tensor(values)
    g = [[t[i][j] - mass * ((r2 if i == j else 0.0) - com[i] * com[j]) for j in range(3)] for i in range(3)]
    return (g[0][0], g[1][1], g[2][2], g[0][1], g[0][2], g[1][2])


def _inertia(physical: _Node, joint: str, mass: float,
             com: tuple[float, ...]) -> tuple[tuple[float, ...], str]:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the COM in CASPR's body axes, and the reference as written; () for
    a point mass."""
    kind = JOINT_KINDS[joint]
    if kind == "point_mass":
        return (), ""  # a point mass has no rotational inertia: <inertia> is not read
    node = physical.child("inertia")
    written = (node.attr("ref") or "").strip()
    ref = written.lower()
    if ref not in ("com", "joint"):
        node.fail(f"must be \"com\" or \"joint\" (the point the inertia is given about), got {written!r}", "ref")
    values = tuple(node.child(key).number() for key in _INERTIA_KEYS)
    about_com = values if ref == "com" else _about_com(values, mass, com)
    moved = " (after the parallel-axis theorem)" if ref == "joint" else ""
    axis = PLANES[joint][2]  # the planar joint's rotation axis
    if kind == "planar_platform" and not about_com[axis] > 0.0:
        key = _INERTIA_KEYS[axis]
        node.fail(f"{key} about the COM must be > 0 for a platform rotating about {AXIS_NAMES[axis]} ({joint}), got "
                  f"{about_com[axis]!r}{moved}")
    if kind == "spatial_platform" and not positive_definite(inertia_tensor(about_com)):
        node.fail(f"the inertia tensor about the COM (Ixx, Iyy, Izz, Ixy, Ixz, Iyz = {list(about_com)}) is not "
                  f"positive definite{moved}")
    return about_com, ref


def _parent(link: _Node) -> tuple[float, float, float]:
    parent = link.child("parent")
    num = parent.child("num")
    if num.text() != "0":
        num.fail(f"the only link's parent must be the base (0), got {num.text()!r}")
    x, y, z = parent.child("location").vector(3)
    return (x, y, z)


def read_bodies(path: str | Path) -> CasprBody:
    """The single link of a CASPR bodies file; CasprError for anything pvfc cannot represent."""
    link = _link(_root(Path(path)))
    jtype, q_initial = _joint(link)
    kind = JOINT_KINDS[jtype]
    physical = link.child("physical")
    mass_node = physical.child("mass")
    mass = mass_node.number()
    if not mass > 0.0:
        mass_node.fail(f"must be > 0 kg, got {mass!r}")
    com_node = physical.child("com_location")
    cx, cy, cz = com_node.vector(3)
    inertia, ref = _inertia(physical, jtype, mass, (cx, cy, cz))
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
    """The <cable_set>s, each with an id of its own (CASPR's DTD: ID #REQUIRED); the ids pick one."""
    if root.el.tag != "cables":
        root.fail("the root element must be <cables>: not a CASPR cables file")
    sets = [el for el in root.children() if el.tag == "cable_set"]
    if not sets:
        root.fail("no <cable_set>")
    seen: dict[str, int] = {}
    for i, el in enumerate(sets, 1):
        set_id = el.get("id")
        if set_id is None or not set_id.strip():
            root.sub(el, f"<cable_set> {i}").fail("missing: every cable set needs an id of its own", "id")
        if set_id in seen:
            root.sub(el, _label(el, "id", suffix=f" (cable set {i})")).fail(
                f"cable set {seen[set_id]} has the same id: the ids must differ, they choose the set", "id")
        seen[set_id] = i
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


def _check_point_mass(nodes: list[_Node], cables: list[CasprCable]) -> None:
    """pvfc's point mass: every cable pulls at the same point of the (translating) body."""
    first = cables[0].attach
    for node, c in zip(nodes[1:], cables[1:]):
        if c.attach != first:
            node.fail(f"attached at {list(c.attach)} of the link, cable 1 at {list(first)}: a P_XY body is a pvfc "
                      f"point_mass only if all its cables meet at one point")


def read_cables(path: str | Path, body: CasprBody, cable_set: str | None = None) -> CasprCableSet:
    """One cable set of a CASPR cables file: `cable_set`, else the file's default, else the first."""
    root = _root(Path(path))
    sets = _cable_sets(root)
    chosen, how = _choose_set(root, sets, cable_set)
    set_node = root.sub(chosen, _label(chosen, "id"))
    if len(set_node.children()) > MAX_CABLES:  # before reading them: the conversion grows with the count
        set_node.fail(f"{len(set_node.children())} cables: pvfc handles at most {MAX_CABLES} (docs/spec.md)")
    nodes, cables = [], []
    for i, el in enumerate(set_node.children()):
        node = set_node.sub(el, _label(el, "name", suffix=f" (cable {i + 1})"))
        if el.tag != "cable_ideal":
            node.fail(f"cable model <{el.tag}>: pvfc's cables are ideal (massless, inextensible): <cable_ideal> only")
        nodes.append(node)
        cables.append(_cable(node, body))
    nq = PARALLEL_DOF[body.kind]
    if len(cables) <= nq:
        set_node.fail(f"{len(cables)} cables for the {nq} degrees of freedom of a {body.joint} joint: pvfc needs "
                      f"more cables than degrees of freedom (redundant actuation)")
    if body.kind == "point_mass":
        _check_point_mass(nodes, cables)
    return CasprCableSet(id=chosen.get("id") or "", how=how, available=tuple(el.get("id") or "" for el in sets),
                         cables=tuple(cables))


# --- the model in pvfc's frame ---------------------------------------------------------------------------

@dataclass(frozen=True)
class CasprModel:
    """Both files as read, and the model in pvfc's frame: its kind, its origin (shift) and the cables' points
    there."""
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

    @property
    def axes(self) -> tuple[int, int, int]:
        """pvfc's axes (x, y, z) as CASPR's base axes (PLANES)."""
        return PLANES[self.body.joint]

    @property
    def permuted(self) -> bool:
        return self.axes != (0, 1, 2)

    @property
    def q_start(self) -> tuple[float, ...]:
        """CASPR's q_initial in pvfc's coordinates (q_to_pvfc)."""
        return q_to_pvfc(self.body.joint, self.body.q_initial)

    @property
    def com(self) -> tuple[float, ...]:
        """<com_location> in pvfc's body axes."""
        return permuted(self.body.joint, self.body.com)[: self.space]

    @property
    def inertia(self) -> tuple[float, ...]:
        """pvfc's [body] inertia: planar, the moment about the joint's rotation axis; spatial, all six."""
        if self.kind == "planar_platform":
            return (self.body.inertia[self.axes[2]],)
        return self.body.inertia

    def vector(self, v: tuple[float, ...]) -> tuple[float, ...]:
        """A CASPR base-frame vector (a gravity, a point) in pvfc's space."""
        return permuted(self.body.joint, v)[: self.space]

    def anchors(self) -> list[tuple[float, ...]]:
        s = self.shift
        return [self.vector(tuple(a - b for a, b in zip(c.anchor, s))) for c in self.cable_set.cables]

    def attachments(self) -> list[tuple[float, ...]]:
        return [self.vector(c.attach) for c in self.cable_set.cables]


def read_model(bodies: str | Path, cables: str | Path, cable_set: str | None = None) -> CasprModel:
    """Both files, checked for what pvfc can represent."""
    body = read_bodies(bodies)
    return CasprModel(bodies_file=Path(bodies).name, cables_file=Path(cables).name, body=body,
                      cable_set=read_cables(cables, body, cable_set))
