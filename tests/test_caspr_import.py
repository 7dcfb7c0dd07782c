"""`pvfc import caspr`: CASPR single-link models (tests/data/caspr, written in CASPR's XML format) become specs
whose geometry, inertia, limits and start are the XML's, whose structure matrix is CASPR's, and whose defaults
pass the design check; what pvfc cannot represent is refused naming the element."""
from __future__ import annotations

import dataclasses
import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from pvfc.cli import main
from pvfc.importers.caspr import (
    CasprError,
    EbarChoice,
    TubeEnergy,
    choose_ebar,
    convert,
    parse_text,
    read_model,
    render_spec,
    round_up,
    spec_name,
    tube_energy,
    write_spec,
)
from pvfc.modeling.spec import SpecError, load_spec

DATA = Path(__file__).resolve().parent / "data" / "caspr"
MODELS = {  # name: (bodies, cables)
    "planar": (DATA / "planar4_bodies.xml", DATA / "planar4_cables.xml"),
    "spatial": (DATA / "spatial8_bodies.xml", DATA / "spatial8_cables.xml"),
    "point": (DATA / "pointmass4_bodies.xml", DATA / "pointmass4_cables.xml"),
}


# --- an independent reading of the XML, with CASPR's conventions -------------------------------------------

def _floats(text: str) -> np.ndarray:
    return np.array([float(t) for t in text.split()])


def xml_body(path: Path) -> dict:
    link = ET.parse(path).getroot().find("links/link_rigid")
    joint, phys = link.find("joint"), link.find("physical")
    inertia = phys.find("inertia")
    entries = {k: float(inertia.find(k).text) for k in ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")}
    return {"joint": joint.get("type"), "q": _floats(joint.get("q_initial")), "mass": float(phys.find("mass").text),
            "com": _floats(phys.find("com_location").text), "ref": inertia.get("ref"), "I": entries,
            "parent": _floats(link.find("parent/location").text)}


def xml_cables(path: Path, set_id: str) -> list[dict]:
    root = ET.parse(path).getroot()
    cs = next(s for s in root.findall("cable_set") if s.get("id") == set_id)
    out = []
    for c in cs:
        points = {a.find("link").text: _floats(a.find("location").text) for a in c.find("attachments")}
        out.append({"ref": c.get("attachment_reference"), "base": points["0"], "link": points["1"],
                    "fmin": float(c.find("properties/force_min").text),
                    "fmax": float(c.find("properties/force_max").text)})
    return out


def joint_frame_point(cable: dict, body: dict) -> np.ndarray:
    """CASPR: a "com" attachment is relative to the COM, a "joint" one to the joint frame."""
    return cable["link"] + body["com"] if cable["ref"] == "com" else cable["link"]


def rot(joint: str, q: np.ndarray) -> np.ndarray:
    """CASPR's R_0k: PLANAR_XY rotates by q[2] about z, SPATIAL_EULER_XYZ is Rx(a) Ry(b) Rz(g), P_XY none."""
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(b):
        return np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])

    def rz(g):
        return np.array([[math.cos(g), -math.sin(g), 0], [math.sin(g), math.cos(g), 0], [0, 0, 1]])

    if joint == "SPATIAL_EULER_XYZ":
        return rx(q[3]) @ ry(q[4]) @ rz(q[5])
    if joint == "PLANAR_XY":
        return rz(q[2])
    return np.eye(3)


def caspr_lengths(body: dict, cables: list[dict], q: np.ndarray) -> np.ndarray:
    """Cable lengths in CASPR's base frame: |r_parent + q_pos + R r_PA - anchor|."""
    pos = np.zeros(3)
    n = 3 if body["joint"] == "SPATIAL_EULER_XYZ" else 2
    pos[:n] = q[:n]
    R = rot(body["joint"], q)
    return np.array([np.linalg.norm(body["parent"] + pos + R @ joint_frame_point(c, body) - c["base"])
                     for c in cables])


def caspr_structure(body: dict, cables: list[dict], q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """A = -(dl/dq)^T by central differences."""
    cols = []
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = h
        cols.append((caspr_lengths(body, cables, q + dq) - caspr_lengths(body, cables, q - dq)) / (2 * h))
    return -np.array(cols)


def probe_spec(name: str, cable_set: str | None = None):
    """The converted spec with the first-guess Ebar: needs no design check."""
    model = read_model(*MODELS[name], cable_set)
    return model, parse_text(render_spec(model, 1.0), f"{name}.toml")


# --- what the XML says is what the spec says ---------------------------------------------------------------

def test_planar_model_geometry_mass_inertia_limits_start():
    model, spec = probe_spec("planar")
    body, cables = xml_body(MODELS["planar"][0]), xml_cables(MODELS["planar"][1], "original")
    assert (spec.kind, spec.nq, spec.nt, spec.gravity) == ("planar_platform", 3, 4, (0.0, 0.0))
    assert model.cable_set.id == "original" and "default_cable_set" in model.cable_set.how
    for c, xc in zip(spec.cables, cables):
        assert c.anchor == tuple(xc["base"][:2])
        assert c.point == tuple(joint_frame_point(xc, body)[:2])  # "com" reference: the COM added
    assert spec.body.mass == body["mass"]
    assert spec.body.com == tuple(body["com"][:2])
    # <inertia ref="joint">: about the COM by the parallel-axis theorem (z plays no part in Izz)
    assert body["ref"] == "joint"
    izz = body["I"]["Izz"] - body["mass"] * (body["com"][0] ** 2 + body["com"][1] ** 2)
    assert spec.body.inertia == (pytest.approx(izz, rel=1e-12, abs=1e-15),)
    assert spec.T_min == (0.5,) * 4 and spec.T_max == (60.0,) * 4
    assert spec.start.q == tuple(body["q"])
    assert spec.field.value("theta_target") == body["q"][2]


@pytest.mark.parametrize("cable_set", ["com_ref", "joint_ref"])
def test_spatial_model_both_cable_sets(cable_set):
    model, spec = probe_spec("spatial", None if cable_set == "com_ref" else cable_set)
    assert model.cable_set.id == cable_set and model.cable_set.available == ("com_ref", "joint_ref")
    body, cables = xml_body(MODELS["spatial"][0]), xml_cables(MODELS["spatial"][1], cable_set)
    assert (spec.kind, spec.nq, spec.nt, spec.gravity) == ("spatial_platform", 6, 8, (0.0, 0.0, -9.81))
    for c, xc in zip(spec.cables, cables):
        assert c.anchor == tuple(xc["base"])
        assert c.point == tuple(joint_frame_point(xc, body))
    assert spec.body.mass == body["mass"] and spec.body.com == tuple(body["com"])
    assert body["ref"] == "com"
    assert spec.body.inertia == tuple(body["I"][k] for k in ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"))
    fmin, fmax = [c["fmin"] for c in cables], [c["fmax"] for c in cables]
    assert spec.T_min == tuple(fmin) and spec.T_max == tuple(fmax)
    if cable_set == "joint_ref":  # one cable with its own limit: a list in the TOML
        assert len(set(fmax)) == 2
        assert isinstance(tomllib.loads(render_spec(model, 1.0))["limits"]["T_max"], list)
    assert spec.start.q == tuple(body["q"])
    assert tuple(spec.field.value(k) for k in ("alpha_target", "beta_target", "gamma_target")) == tuple(body["q"][3:])


def test_point_mass_anchors_move_with_the_joint_frame_and_the_common_point():
    model, spec = probe_spec("point")
    body, cables = xml_body(MODELS["point"][0]), xml_cables(MODELS["point"][1], "only")
    assert (spec.kind, spec.nq, spec.nt) == ("point_mass", 2, 4)
    assert "only cable set" in model.cable_set.how
    common = joint_frame_point(cables[0], body)
    assert np.any(body["parent"] != 0) and np.any(common != 0)  # the test data exercises the shift
    for c, xc in zip(spec.cables, cables):
        assert c.anchor == pytest.approx(tuple((xc["base"] - body["parent"] - common)[:2]), abs=1e-15)
    assert spec.start.q == tuple(body["q"]) and spec.body.mass == body["mass"]


def test_the_text_has_the_header_comments_and_no_lossy_numbers():
    model = read_model(*MODELS["spatial"])
    choice = EbarChoice(ebar=0.301, path_energy=0.1, tube=TubeEnergy(energy=0.2408, q=(0.0,) * 6, samples=1))
    text = render_spec(model, 0.301, choice, version="9.9.9")
    assert text.splitlines()[0] == ("# converted by pvfc 9.9.9 from spatial8_bodies.xml and spatial8_cables.xml "
                                    "(cable set com_ref) - edit the [field] and [controller] sections")
    assert "R = Rx(alpha) Ry(beta) Rz(gamma)" in text
    assert text == render_spec(model, 0.301, choice, version="9.9.9")  # deterministic: no time stamps
    data = tomllib.loads(text)
    # the com-referenced attachments carry every bit of location + com (repr, not rounded)
    body, cables = xml_body(MODELS["spatial"][0]), xml_cables(MODELS["spatial"][1], "com_ref")
    assert [c["attach"] for c in data["cable"]] == [list(joint_frame_point(c, body)) for c in cables]
    assert data["controller"]["Ebar"] == 0.301
    assert ("Ebar = 0.301  # J: 1.25 x the largest field energy V^T M V/2 in the tube around the path (0.2408 J), "
            "rounded up to 3 digits; at least 1.5 x the largest one on the path and at the start (0.1 J)") in text
    path_governs = choose_ebar(0.2, TubeEnergy(energy=0.1, q=(0.0,) * 6, samples=1))
    assert ("Ebar = 0.301  # J: 1.5 x the largest field energy V^T M V/2 on the path and at the start (0.2 J), "
            "rounded up to 3 digits; more than 1.25 x the largest one in the tube around the path (0.1 J)"
            ) in render_spec(model, path_governs.ebar, path_governs)


@pytest.mark.parametrize(("stem", "name"), [
    ("IPAnema_1_bodies.xml", "ipanema_1"), ("2_DoF_VSD_bodies.xml", "caspr_2_dof_vsd"),
    ("The Cable-Robot  Simulator_bodies.xml", "the_cable_robot_simulator"), ("___.xml", "model"),
    ("a" * 40 + "_bodies.xml", "a" * 32),
])
def test_spec_names_are_c_identifiers(stem, name):
    assert spec_name(stem) == name


@pytest.mark.parametrize(("x", "up"), [(0.2000000000000001, 0.201), (0.3, 0.3), (1234.5, 1240.0), (0.0099951, 0.01),
                                       (9.999, 10.0), (1.5e-7, 1.5e-7)])
def test_round_up_to_three_digits(x, up):
    assert round_up(x) == up and round_up(x) >= x


# --- refusals name the element ------------------------------------------------------------------------------

def _variant(tmp_path: Path, source: Path, changes: list[tuple[str, str]]) -> Path:
    """A copy of `source` with the first occurrence of each old text replaced."""
    text = source.read_text()
    for old, new in changes:
        assert old in text
        text = text.replace(old, new, 1)
    out = tmp_path / source.name
    out.write_text(text)
    return out


REFUSALS = {
    "two links": (DATA / "two_links_bodies.xml", MODELS["planar"][1], None,
                  ["two_links_bodies.xml", "2 links", '<link_rigid num="2" name="Link 2">', "single-link"]),
    "spring cable": (MODELS["planar"][0], DATA / "spring_cables.xml", None,
                     ["spring_cables.xml", '<cable_linear_spring name="cable 2"> (cable 2)', "cable_ideal"]),
    "revolute joint": (DATA / "revolute_bodies.xml", MODELS["planar"][1], None,
                       ["revolute_bodies.xml", "<joint> attribute type", "'R_Z'"]),
    "missing mass": (DATA / "no_mass_bodies.xml", MODELS["planar"][1], None,
                     ["no_mass_bodies.xml", '<link_rigid num="1" name="Massless">/<physical>', "missing <mass>"]),
    "unknown cable set": (*MODELS["spatial"], "nope", ["spatial8_cables.xml: <cables>", '<cable_set id="nope">',
                                                        "'com_ref', 'joint_ref'"]),
    "bodies for cables": (MODELS["planar"][0], MODELS["planar"][0], None,
                          ["planar4_bodies.xml: <bodies_system>", "must be <cables>"]),
    "cables for bodies": (MODELS["planar"][1], MODELS["planar"][1], None,
                          ["planar4_cables.xml: <cables>", "no <links> element"]),
    "bad default set": (MODELS["planar"][0], DATA / "bad_default_cables.xml", None,
                        ["<cables> attribute default_cable_set", "'missing'", "'original', 'other'"]),
    "planar z": (MODELS["planar"][0], DATA / "planar_z_cables.xml", None,
                 ['<cable_ideal name="cable 4"> (cable 4)/<attachments>/<attachment> 1/<location>',
                  "z must be 0, got 0.2"]),
}


@pytest.mark.parametrize("case", REFUSALS)
def test_refusals_name_the_element(case):
    bodies, cables, cable_set, words = REFUSALS[case]
    with pytest.raises(CasprError) as info:
        read_model(bodies, cables, cable_set)
    assert isinstance(info.value, SpecError)  # the CLI exits 2
    for word in words:
        assert word in str(info.value)


VARIANTS = {  # (model, file index, old, new, words); old and new may be tuples of several changes
    "NaN q_initial": ("planar", 0, 'q_initial="0.1 -0.05 0.1"', 'q_initial="0.1 NaN 0.1"',
                      ["<joint> attribute q_initial", "must be finite", "'NaN'"]),
    "short q_initial": ("spatial", 0, 'q_initial="0.2 -0.1 2.5 0.05 -0.1 0.2"', 'q_initial="0.2 -0.1 2.5"',
                        ["attribute q_initial", "needs 6 numbers, got 3"]),
    "Euler singularity": ("spatial", 0, 'q_initial="0.2 -0.1 2.5 0.05 -0.1 0.2"',
                          'q_initial="0.2 -0.1 2.5 0.05 1.5 0.2"', ["attribute q_initial", "singularity"]),
    "T_XYZ": ("spatial", 0, 'type="SPATIAL_EULER_XYZ"', 'type="T_XYZ"', ["'T_XYZ'", "point_mass is planar"]),
    "S_EULER_XYZ": ("spatial", 0, 'type="SPATIAL_EULER_XYZ"', 'type="S_EULER_XYZ"',
                    ["<joint> attribute type", "'S_EULER_XYZ'", "spherical (orientation-only) platform"]),
    "PLANAR_YZ off its plane": ("planar", 0, 'type="PLANAR_XY"', 'type="PLANAR_YZ"',
                                ["<inertia>", "Ixx about the COM must be > 0", "rotating about x (PLANAR_YZ)"]),
    "actuated joint": ("planar", 0, 'q_initial="0.1 -0.05 0.1"', 'q_initial="0.1 -0.05 0.1" actuated="true"',
                       ["attribute actuated"]),
    "old format": ("planar", 0, '<joint type="PLANAR_XY" q_initial="0.1 -0.05 0.1"',
                   '<joint_type>PLANAR_XY</joint_type><notjoint q_initial="0"', ["<joint_type>", "old CASPR format"]),
    "inertia ref": ("planar", 0, 'ref="joint"', 'ref="tip"', ["<inertia> attribute ref", "'tip'"]),
    "inertia entry": ("spatial", 0, "<Ixz>-0.02</Ixz>", "<Ixz>abc</Ixz>", ["<inertia>/<Ixz>", "'abc' is not a number"]),
    "not positive definite": ("spatial", 0, "<Ixx>1.2</Ixx>", "<Ixx>-1.2</Ixx>", ["<inertia>", "positive definite"]),
    "zero mass": ("planar", 0, "<mass>5.0</mass>", "<mass>0</mass>", ["<physical>/<mass>", "must be > 0 kg"]),
    "planar com z": ("planar", 0, "<com_location>0.02 -0.01 0.0</com_location>",
                     "<com_location>0.02 -0.01 0.3</com_location>", ["<com_location>", "z must be 0"]),
    "parent link": ("planar", 0, "<num>0</num>", "<num>2</num>", ["<parent>/<num>", "must be the base (0)"]),
    "no force_max": ("planar", 1, "<force_max>60</force_max>", "", ['<cable_ideal name="cable 1"> (cable 1)',
                                                                   "<force_max>", "[limits]"]),
    "pushing cable": ("planar", 1, "<force_min>0.5</force_min>", "<force_min>-1</force_min>",
                      ["(cable 1)/<properties>/<force_min>", "cannot push"]),
    "limits in the wrong order": ("planar", 1, "<force_max>60</force_max>", "<force_max>0.1</force_max>",
                                  ["(cable 1)/<properties>", "must exceed <force_min>"]),
    "attachment reference": ("planar", 1, 'attachment_reference="com"', 'attachment_reference="tip"',
                             ['<cable_ideal name="cable 1"> (cable 1) attribute attachment_reference', "'tip'"]),
    "three attachments": ("planar", 1, "</attachments>",
                          "<attachment><link>1</link><location>0 0 0</location></attachment></attachments>",
                          ["(cable 1)/<attachments>", "3 attachments"]),
    "a pulley": ("planar", 1, ("<attachment>", "</attachment>"),
                 ("<attachment_base_pulley>", "</attachment_base_pulley>"),
                 ["(cable 1)/<attachments>/<attachment_base_pulley> 1", "pulleys"]),
    "both on the base": ("planar", 1, "<link>1</link>", "<link>0</link>", ["(cable 1)/<attachments>",
                                                                           "links 0 and 0"]),
    "bad location": ("planar", 1, "<location>-1.1 -1.05 0.0</location>", "<location>-1.1 -1.05</location>",
                     ["(cable 1)/<attachments>/<attachment> 1/<location>", "needs 3 numbers, got 2"]),
    "point mass apart": ("point", 1, "<location>0.05 0.0 0.0</location>", "<location>0.0 0.0 0.0</location>",
                         ['<cable_ideal name="cable 2"> (cable 2)', "cable 1 at [0.0, 0.0, 0.0]", "meet at one point"]),
    "not XML": ("planar", 1, "</cables>", "</cable>", ["planar4_cables.xml", "not well-formed XML"]),
    # float() reads these, CASPR (MATLAB) does not
    "underscore in a number": ("planar", 0, "<mass>5.0</mass>", "<mass>5_0</mass>",
                               ["<physical>/<mass>", "'5_0' is not a number"]),
    "non-ASCII digits": ("planar", 0, "<mass>5.0</mass>", "<mass>\u0665</mass>", ["<mass>", "is not a number"]),
    "NaN inertia": ("spatial", 0, "<Ixx>1.2</Ixx>", "<Ixx>nan</Ixx>", ["<inertia>/<Ixx>", "must be finite", "'nan'"]),
    "com but no inertia": ("planar", 0, ('<inertia ref="joint">', "</inertia>"), ("<inertia_x>", "</inertia_x>"),
                           ['<link_rigid num="1" name="Planar test platform">/<physical>', "missing <inertia>"]),
    "cable set id twice": ("spatial", 1, 'id="joint_ref"', 'id="com_ref"',
                           ['<cables>/<cable_set id="com_ref"> (cable set 2) attribute id',
                            "cable set 1 has the same id"]),
    "cable set without an id": ("spatial", 1, '<cable_set id="joint_ref">', "<cable_set>",
                                ["<cables>/<cable_set> 2 attribute id", "missing"]),
    "empty cable set": ("spatial", 1, ('default_cable_set="com_ref"', '<cable_set id="joint_ref">'),
                        ('default_cable_set="none"', '<cable_set id="none"/><cable_set id="joint_ref">'),
                        ['<cables>/<cable_set id="none">: 0 cables for the 6 degrees of freedom']),
}


@pytest.mark.parametrize("case", VARIANTS)
def test_broken_variants_name_the_element(case, tmp_path):
    name, index, old, new, words = VARIANTS[case]
    files = list(MODELS[name])
    olds, news = (old, new) if isinstance(old, tuple) else ((old,), (new,))
    files[index] = _variant(tmp_path, files[index], list(zip(olds, news)))
    with pytest.raises(CasprError) as info:
        read_model(*files)
    for word in words:
        assert word in str(info.value), str(info.value)


def test_too_few_cables(tmp_path):
    text = MODELS["planar"][1].read_text()
    start = text.index('    <cable_ideal name="cable 4"')
    end = text.index("</cable_ideal>", start) + len("</cable_ideal>\n")
    cables = tmp_path / "three_cables.xml"
    cables.write_text(text[:start] + text[end:])
    with pytest.raises(CasprError, match=r'<cable_set id="original">: 3 cables for the 3 degrees of freedom'):
        read_model(MODELS["planar"][0], cables)


def test_control_characters_in_names_stay_out_of_the_toml_syntax(tmp_path):
    """XML can carry a newline (&#10;) in a cable set's id and a DEL in a cable's name: the id goes into the
    header comment and the description, the name into its cable's comment; neither may end a comment or
    put a raw control character into the TOML."""
    cables = _variant(tmp_path, MODELS["planar"][1], [('default_cable_set="original"', 'default_cable_set="a&#10;b"'),
                                                      ('id="original"', 'id="a&#10;b"'),
                                                      ('name="cable 1"', 'name="cable\x7f1"')])
    model = read_model(MODELS["planar"][0], cables)
    assert model.cable_set.id == "a\nb" and model.cable_set.cables[0].name == "cable\x7f1"
    text = render_spec(model, 1.0, version="9.9.9")
    assert text.splitlines()[0].endswith("(cable set a b) - edit the [field] and [controller] sections")
    assert '[[cable]]  # "cable\\u007f1", attachment_reference = "com"' in text
    spec = parse_text(text, "planar.toml")
    assert "cable set a b" in spec.description and spec.nt == 4
    assert sorted(tomllib.loads(text)) == sorted(tomllib.loads(render_spec(probe_spec("planar")[0], 1.0)))


def test_a_file_name_that_is_not_utf8_is_written(tmp_path):
    """A file name's undecodable bytes (lone surrogates in Python) cannot be written as UTF-8: they become spaces."""
    model = probe_spec("planar")[0]
    model = dataclasses.replace(model, bodies_file="pl\udcffanar4_bodies.xml",
                                body=dataclasses.replace(model.body, name=""))  # the description names the file
    text = render_spec(model, 1.0, version="9.9.9")
    assert text.startswith("# converted by pvfc 9.9.9 from pl anar4_bodies.xml and planar4_cables.xml")
    assert parse_text(text, "planar.toml").description.startswith("pl anar4_bodies.xml (CASPR PLANAR_XY")
    assert write_spec(text, tmp_path / "planar.toml").read_text(encoding="utf-8") == text


def test_text_that_is_not_toml_is_a_caspr_error():
    with pytest.raises(CasprError, match=r"x\.toml: the converted text is not valid TOML") as info:
        parse_text("name = ", "x.toml")
    assert isinstance(info.value.__cause__, tomllib.TOMLDecodeError)


def test_a_missing_file_is_a_caspr_error(tmp_path):
    with pytest.raises(CasprError, match="cannot read"):
        read_model(tmp_path / "none_bodies.xml", MODELS["planar"][1])


# --- the converted spec: CASPR's model, and a design that passes --------------------------------------------

def as_read(name: str, cable_set: str | None):
    """The spec of a model as read, before the task is fitted (no design check): its robot is the
    converted spec's, which differs only in the field, Ebar and the period."""
    from pvfc.importers.caspr import EBAR_PROBE, parse_text, read_model, render_spec

    return parse_text(render_spec(read_model(*MODELS[name], cable_set), EBAR_PROBE), f"{name}.toml")


# The models whose task is fitted here (the spatial model with its joint-referenced cable set; its default set is
# read in test_structure_matrix_and_lengths_are_caspr_s, and fitted with every set of the CASPR library in
# tests/test_caspr_library.py)
CONVERTED = (("planar", None), ("spatial", "joint_ref"), ("point", None))


@pytest.fixture(scope="session")  # kept for the run: the fits take 20 s (conftest groups its tests on one worker)
def conversions():
    return {(name, cs): convert(*MODELS[name], cs, source=f"{name}.toml")
            for name, cs in CONVERTED}


@pytest.mark.parametrize("key", [("planar", None), ("spatial", None), ("spatial", "joint_ref"), ("point", None)])
def test_structure_matrix_and_lengths_are_caspr_s(key):
    from pvfc.importers.caspr import read_model
    from pvfc.modeling.robot import robot_model

    name, cable_set = key
    body = xml_body(MODELS[name][0])
    cables = xml_cables(MODELS[name][1], read_model(*MODELS[name], cable_set).cable_set.id)
    fns = robot_model(as_read(*key)).functions()
    rng = np.random.default_rng(7)
    for q in [body["q"]] + [body["q"] + rng.uniform(-0.05, 0.05, len(body["q"])) for _ in range(3)]:
        assert np.array(fns["lengths"](q)).ravel() == pytest.approx(caspr_lengths(body, cables, q), abs=1e-12)
        A = np.array(fns["structure"](q))
        assert A.shape == (len(q), len(cables))
        assert np.allclose(A, caspr_structure(body, cables, q), atol=1e-7)


def test_spatial_mass_matrix_and_gravity_are_caspr_s():
    """M = m Jv^T Jv + S^T I_G S with CASPR's body-frame angular velocity w = S(q) q' of SPATIAL_EULER_XYZ,
    and g = dU/dq with U = m 9.81 z_G: the inertia's six entries (products included) mean the same."""
    from pvfc.modeling.robot import robot_model

    body = xml_body(MODELS["spatial"][0])
    fns = robot_model(as_read("spatial", None)).functions()
    e = body["I"]
    I_G = np.array([[e["Ixx"], e["Ixy"], e["Ixz"]], [e["Ixy"], e["Iyy"], e["Iyz"]], [e["Ixz"], e["Iyz"], e["Izz"]]])

    def com(q):
        return body["parent"] + q[:3] + rot("SPATIAL_EULER_XYZ", q) @ body["com"]

    def potential(q):
        return body["mass"] * 9.81 * com(q)[2]

    for q in (body["q"], body["q"] + np.array([0.1, -0.2, 0.05, 0.3, -0.2, 0.4])):
        h = 1e-6
        Jv = np.column_stack([(com(q + h * u) - com(q - h * u)) / (2 * h) for u in np.eye(6)])
        b, g = q[4], q[5]
        S = np.zeros((3, 6))
        S[:, 3:] = [[math.cos(b) * math.cos(g), math.sin(g), 0], [-math.cos(b) * math.sin(g), math.cos(g), 0],
                    [math.sin(b), 0, 1]]
        M = body["mass"] * Jv.T @ Jv + S.T @ I_G @ S
        assert np.allclose(np.array(fns["mass"](q)), M, atol=1e-8)
        grad = np.array([(potential(q + h * u) - potential(q - h * u)) / (2 * h) for u in np.eye(6)])
        assert np.allclose(np.array(fns["gravity"](q)).ravel(), grad, atol=1e-6)


@pytest.mark.slow  # the conversions fixture fits four models' tasks (about 30 s)
def test_ebar_is_the_tube_s_field_energy_with_a_margin_and_the_design_passes(conversions):
    for conv in conversions.values():
        energies = [conv.report.path_energy_max] + [e for _, _, e, _ in conv.report.start_energies]
        assert conv.field_energy == pytest.approx(max(energies), rel=1e-9)
        tube = conv.choice.tube.energy
        assert tube > 2.0 * conv.field_energy  # the field's pull off the path carries far more energy than on it
        assert conv.ebar == round_up(max(1.25 * tube, 1.5 * conv.field_energy))
        assert conv.spec.controller.Ebar == conv.ebar and conv.choice.governed_by == "tube"
        assert conv.report.errors == [] and conv.report.Ebar == conv.ebar


@pytest.mark.slow
def test_the_written_text_passes_the_design_check(conversions):
    from pvfc.modeling.checks import design_report

    for (name, _), conv in conversions.items():
        assert design_report(parse_text(conv.text, f"{name}.toml")).errors == []


def test_choose_ebar_never_goes_below_one_and_a_half_times_the_path_s_energy():
    def tube(e):
        return TubeEnergy(energy=e, q=(), samples=1)

    assert choose_ebar(0.2, tube(2.0)).ebar == 2.5 and choose_ebar(0.2, tube(2.0)).governed_by == "tube"
    assert choose_ebar(0.2, tube(2.0001)).ebar == 2.51  # rounded up, never down
    low = choose_ebar(1.0, tube(1.1))
    assert low.ebar == 1.5 and low.governed_by == "path"


def _circle_frame(spec):
    """Centre, radius, sigma and an orthonormal basis (e1, e2[, n]) of the circle's plane, from [field]."""
    v = spec.field.value
    n = spec.space
    centre = np.array([v(k) for k in ("center_x", "center_y", "center_z")[:n]])
    if n == 2:
        return centre, v("radius"), v("sigma"), np.eye(2)
    normal = np.array([v("normal_x"), v("normal_y"), v("normal_z")])
    normal /= np.linalg.norm(normal)
    e1 = np.cross(normal, [0.3, -0.7, 0.2])  # any in-plane direction: the test does not use the code's basis
    e1 /= np.linalg.norm(e1)
    return centre, v("radius"), v("sigma"), np.array([e1, np.cross(normal, e1), normal])


def _energy(spec):
    """V^T M V / 2 at each row of Q (configurations), from the controller's own field function."""
    from pvfc.modeling.controller import Controller
    from pvfc.modeling.variables import parameter_vector_default

    f, p = Controller(spec).field_function, np.array(parameter_vector_default(spec))

    def energy(Q):
        Q = np.asarray(Q, dtype=float).reshape(-1, spec.nq)
        return np.array(f.map(len(Q))(Q.T, np.repeat(p[:, None], len(Q), axis=1))[2]).ravel()
    return energy


@pytest.mark.slow  # the conversions fixture fits four models' tasks (about 30 s)
@pytest.mark.parametrize("key", CONVERTED)
def test_ebar_exceeds_the_field_energy_everywhere_in_the_tube(conversions, key):
    """The tube: points of the circle moved by d in [-min(0.9 R, 2 sigma), 2 sigma] along the in-plane normal,
    by h in [-2 sigma, 2 sigma] off the plane (spatial), with orientation deviations in [-sigma_rot, sigma_rot]
    per coordinate (platforms). Sampled more densely than tube_energy does: a grid of the positions at the
    target orientation, a grid of the orientations on the path, and random points of the whole tube."""
    spec = conversions[key].spec
    energy = _energy(spec)
    centre, radius, sigma, basis = _circle_frame(spec)
    spatial = spec.space == 3
    target = np.array(spec.start.q[spec.space:])  # the default field's orientation target is the start's
    sigma_rot = spec.field.value("sigma_rot") if target.size else 0.0
    d_lo = -min(0.9 * radius, 2.0 * sigma)

    def configurations(t, d, h, turn):
        u = np.cos(t)[:, None] * basis[0] + np.sin(t)[:, None] * basis[1]  # outward, in the plane
        x = centre + (radius + d)[:, None] * u + (h[:, None] * basis[2] if spatial else 0.0)
        return np.hstack([x, target + turn])

    grids = [np.linspace(0.0, 2 * math.pi, 48, endpoint=False), np.linspace(d_lo, 2 * sigma, 41),
             np.linspace(-2 * sigma, 2 * sigma, 25) if spatial else np.zeros(1)]
    t, d, h = (g.ravel() for g in np.meshgrid(*grids, indexing="ij"))
    worst = [energy(configurations(t, d, h, np.zeros((len(t), target.size)))).max()]
    rng = np.random.default_rng(11)
    n = 30000
    random = configurations(rng.uniform(0, 2 * math.pi, n), rng.uniform(d_lo, 2 * sigma, n),
                            rng.uniform(-2 * sigma, 2 * sigma, n) if spatial else np.zeros(n),
                            rng.uniform(-sigma_rot, sigma_rot, (n, target.size)))
    worst.append(energy(random).max())
    if target.size:
        axes = np.meshgrid(np.linspace(0.0, 2 * math.pi, 24, endpoint=False),
                           *[np.linspace(-sigma_rot, sigma_rot, 11)] * target.size, indexing="ij")
        t, turn = axes[0].ravel(), np.stack([a.ravel() for a in axes[1:]], axis=1)
        worst.append(energy(configurations(t, np.zeros(len(t)), np.zeros(len(t)), turn)).max())
    assert all(np.isfinite(worst))
    assert max(worst) < spec.controller.Ebar, (worst, spec.controller.Ebar)
    # tube_energy found (nearly) the same maximum: the 1.25 margin is a margin, not a guess
    assert max(worst) <= 1.1 * conversions[key].choice.tube.energy


def test_tube_energy_is_for_a_parallel_robot_s_circle():
    from pvfc.robots import __file__ as robots

    with pytest.raises(ValueError, match="parallel robot's circle"):
        tube_energy(load_spec(Path(robots).parent / "seed.toml"))


@pytest.mark.slow  # the conversions fixture fits four models' tasks (about 30 s)
def test_the_fitted_circle_passes_through_the_start_with_the_margin(conversions):
    from pvfc.importers import fit as F

    for conv in conversions.values():
        spec, q, fit = conv.spec, conv.spec.start.q, conv.fit
        n = spec.space
        centre = [spec.field.value(k) for k in ("center_x", "center_y", "center_z")[:n]]
        radius = spec.field.value("radius")
        assert math.dist(q[:n], centre) == pytest.approx(radius, rel=1e-12)
        assert (radius, spec.field.value("speed")) == (fit.radius, fit.speed)
        assert spec.field.value("sigma") == pytest.approx(F.SIGMA_PER_RADIUS * fit.radius, rel=1e-2)  # 3 digits
        assert radius <= F.RADIUS_GUESS * fit.extent and fit.speed <= F.SPEED_MAX * radius * (1 + 1e-9)
        assert fit.check.wrench_margin >= fit.margin > 0 and fit.check.law_margin >= fit.margin
        assert conv.report.wrench_margin_min >= fit.margin and conv.report.law_margin_min >= fit.margin
        assert spec.controller.period == fit.period <= F.PERIOD_MAX
        assert conv.report.sampling <= F.SAMPLING_TARGET
        assert (spec.controller.gamma, spec.controller.gamma_mode, spec.controller.m_f) == (1.0, "adaptive", 1.0)


def test_the_period_comes_from_the_sampling_check():
    from pvfc.importers.fit import nice_floor

    assert [nice_floor(x) for x in (2.9e-5, 1e-3, 0.00099, 0.0007, 0.00035, 0.12)] == [2e-5, 1e-3, 5e-4, 5e-4,
                                                                                         2e-4, 0.1]


def test_overrides_fix_their_choice():
    conv = convert(*MODELS["planar"], source="p.toml", radius=0.05, speed=0.02, period=0.0005, orientation=[0.2],
                   gravity=[0.0, -0.5])
    spec = conv.spec
    assert (spec.field.value("radius"), spec.field.value("speed"), spec.controller.period) == (0.05, 0.02, 0.0005)
    assert spec.field.value("theta_target") == 0.2 and spec.gravity == (0.0, -0.5)
    assert "# m/s^2: --gravity" in conv.text and "--radius" in conv.text and "rad: --orientation" in conv.text
    assert not conv.report.closure_required  # gravity in the plane: feasibility decides


@pytest.mark.parametrize(("options", "words"), [
    ({"gravity": [0.0, 0.0, -9.81]}, ["--gravity", "2 numbers"]),
    ({"orientation": [0.1, 0.2]}, ["--orientation", "1 orientation coordinate"]),
    ({"radius": -1.0}, ["--radius", "positive"]),
    ({"gravity": [0.0, -500.0]}, ["no path fits", "wrench feasibility"]),
])
def test_bad_overrides_and_no_fitting_path_name_the_option_or_the_check(options, words):
    with pytest.raises(CasprError) as info:
        convert(*MODELS["planar"], source="p.toml", **options)
    for word in words:
        assert word in str(info.value), str(info.value)


# PLANAR_YZ and PLANAR_XZ: planar4 written in CASPR's other planes. pvfc's (x, y, z) are CASPR's (y, z, x) and
# (z, x, y): so CASPR's point (x, y, z) is pvfc's (z, x, y) and (y, z, x), its q (y, z, theta) and (x, z, theta)
_TO_CASPR = {"PLANAR_YZ": (2, 0, 1), "PLANAR_XZ": (1, 2, 0)}  # CASPR axis i = pvfc axis _TO_CASPR[i]
_INERTIA = ("Ixx", "Iyy", "Izz")


def _in_plane_xml(tmp_path: Path, joint: str) -> tuple[Path, Path]:
    import re

    perm = _TO_CASPR[joint]

    def point(m: re.Match) -> str:
        v = m.group(2).split()
        return f"{m.group(1)}{' '.join(v[perm[i]] for i in range(3))}{m.group(3)}"

    out = []
    for source in MODELS["planar"]:
        text = source.read_text()
        text = re.sub(r"(<location>)([^<]*)(</location>)", point, text)
        text = re.sub(r"(<com_location>)([^<]*)(</com_location>)", point, text)
        if "bodies" in source.name:
            body = xml_body(source)
            entries = body["I"]
            full = np.array([[entries["Ixx"], entries["Ixy"], entries["Ixz"]],
                             [entries["Ixy"], entries["Iyy"], entries["Iyz"]],
                             [entries["Ixz"], entries["Iyz"], entries["Izz"]]])
            moved = full[np.ix_(perm, perm)]  # CASPR's entry (i, j) is pvfc's (perm[i], perm[j])
            for i, key in enumerate(_INERTIA):
                text = re.sub(rf"<{key}>[^<]*</{key}>", f"<{key}>{float(moved[i, i])!r}</{key}>", text)
            for (i, j), key in (((0, 1), "Ixy"), ((0, 2), "Ixz"), ((1, 2), "Iyz")):
                text = re.sub(rf"<{key}>[^<]*</{key}>", f"<{key}>{float(moved[i, j])!r}</{key}>", text)
            q = body["q"]
            caspr_q = q if joint == "PLANAR_YZ" else np.array([q[1], q[0], q[2]])
            text = text.replace('type="PLANAR_XY"', f'type="{joint}"')
            text = re.sub(r'q_initial="[^"]*"', f'q_initial="{" ".join(repr(float(v)) for v in caspr_q)}"', text)
        path = tmp_path / source.name
        path.write_text(text)
        out.append(path)
    return out[0], out[1]


@pytest.mark.parametrize(("joint", "gravity"), [("PLANAR_YZ", (0.0, -9.81)), ("PLANAR_XZ", (-9.81, 0.0))])
def test_planar_yz_and_xz_are_the_xy_model_in_permuted_axes(tmp_path, joint, gravity):
    model, spec = probe_spec("planar")
    other = read_model(*_in_plane_xml(tmp_path, joint))
    text = render_spec(other, 1.0)
    moved = parse_text(text, "planar.toml")
    assert (moved.kind, moved.gravity) == ("planar_platform", gravity)  # CASPR's -z lies in the plane
    assert moved.cables == spec.cables and moved.start == spec.start and moved.T_max == spec.T_max
    assert moved.body.mass == spec.body.mass and moved.body.com == spec.body.com
    assert moved.body.inertia == pytest.approx(spec.body.inertia, rel=1e-12)
    assert moved.field == spec.field
    axes = "(y, z, x)" if joint == "PLANAR_YZ" else "(z, x, y)"
    assert f"# axes: pvfc's (x, y, z) are CASPR's {axes}" in text
    # CASPR's own lengths, in its frame with its rotation (Rx for PLANAR_YZ, Ry for PLANAR_XZ), are pvfc's
    from pvfc.modeling.robot import robot_model

    bodies, cables = _in_plane_xml(tmp_path, joint)
    body = xml_body(bodies)
    xc = xml_cables(cables, "original")
    fns = robot_model(moved).functions()
    for dq in ((0.0, 0.0, 0.0), (0.03, -0.02, 0.2)):
        q_pvfc = np.array(moved.start.q) + dq
        q_caspr = q_pvfc if joint == "PLANAR_YZ" else q_pvfc[[1, 0, 2]]
        theta = q_caspr[2]
        c, s_ = math.cos(theta), math.sin(theta)
        R = (np.array([[1, 0, 0], [0, c, -s_], [0, s_, c]]) if joint == "PLANAR_YZ"
             else np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]]))
        pos = np.zeros(3)
        pos[[1, 2] if joint == "PLANAR_YZ" else [0, 2]] = q_caspr[:2]
        lengths = [np.linalg.norm(body["parent"] + pos + R @ joint_frame_point(k, body) - k["base"]) for k in xc]
        assert np.array(fns["lengths"](q_pvfc)).ravel() == pytest.approx(lengths, abs=1e-12)


def test_cli_writes_a_spec_that_loads(tmp_path, capsys):
    out = tmp_path / "sub" / "planar.toml"
    assert main(["import", "caspr", *map(str, MODELS["planar"]), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "kind = planar_platform (3 degrees of freedom)" in printed
    assert "cable set 'original' (the file's default_cable_set), 4 cables" in printed
    assert "design check of planar4 (planar.toml)" in printed and f"wrote {out}" in printed
    spec = load_spec(out)
    assert spec.kind == "planar_platform" and spec.name == "planar4"
    assert f"Ebar = {spec.controller.Ebar:g} J" in printed
    assert "the path, fitted to the robot" in printed and f"radius {spec.field.value('radius'):g} m:" in printed
    assert f"period {spec.controller.period:g} s:" in printed


def test_cli_refusal_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x.toml"
    argv = ["import", "caspr", str(DATA / "revolute_bodies.xml"), str(MODELS["planar"][1]), "--out", str(out)]
    assert main(argv) == 2
    assert "pvfc import: error: revolute_bodies.xml:" in capsys.readouterr().err
    assert not out.exists()
    argv = ["import", "caspr", *map(str, MODELS["spatial"]), "--cable-set", "nope", "--out", str(out)]
    assert main(argv) == 2
    assert "the file has 'com_ref', 'joint_ref'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_converted_spatial_model_generates_and_verifies(conversions, tmp_path, capsys):
    # the text pvfc import caspr writes (test_cli_writes_a_spec_that_loads runs the command itself)
    spec = tmp_path / "spatial.toml"
    spec.write_text(conversions[("spatial", "joint_ref")].text, encoding="utf-8")
    assert main(["generate", "--robot", str(spec), "--out", str(tmp_path / "gen")]) == 0
    assert (tmp_path / "gen" / "spatial8_pvfc.c").exists()
    # through the default backend, the controller FMU built from the converted spec; a short scenario (the
    # spec's own 10 s run is test_the_default_verify_scenario_of_a_converted_model_has_no_bad_samples's)
    (tmp_path / "spatial_scenarios.toml").write_text(
        'robot = "spatial8"\n\n[scenario.spatial_short]\ndescription = "the converted spec, 0.5 s"\n'
        'duration = 0.5\nexpect = ["tensions inside limits", "passive", "no bad samples"]\n')
    assert main(["verify", "--robot", str(spec), "--out", str(tmp_path / "verify"), "--quiet", "--no-plots"]) == 0
    assert "all at their expected verdicts" in capsys.readouterr().out
    assert "spatial_short" in (tmp_path / "verify" / "summary.json").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("key", CONVERTED)
def test_the_default_verify_scenario_of_a_converted_model_has_no_bad_samples(conversions, key, tmp_path, capsys):
    """No <stem>_scenarios.toml next to the spec: verify runs the spec's own start and parameters for 10 s.
    With Ebar from the tube, no sample is short of Ebar, no tension is clipped, and the robot tracks."""
    import json

    spec = tmp_path / f"{key[0]}.toml"
    spec.write_text(conversions[key].text)
    out = tmp_path / "verify"
    assert main(["verify", "--robot", str(spec), "--out", str(out), "--quiet", "--no-plots"]) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario_file"] == "<spec defaults>" and summary["all_passed"]
    (run,) = summary["scenarios"].values()
    assert run["bad_samples"] == 0 and run["tension_clipped_samples"] == 0 and run["tension_violations"] == 0
    assert run["energy_max"] == pytest.approx(conversions[key].ebar, rel=1e-9)  # the flywheel never refills
    # the fitted circle is as large and fast as the checks allow: the tracking error scales with it
    assert run["tracking_error_final"] < 0.01 * conversions[key].fit.radius
