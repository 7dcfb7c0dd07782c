"""Spec validation: every kind of mistake fails with a message that names the key and the value."""
from __future__ import annotations

import copy
import tomllib

import pytest

from pvfc.modeling.spec import SpecError, builtin_spec_path, load_spec, parse_spec


@pytest.fixture(scope="module")
def seed_data():
    return tomllib.loads(builtin_spec_path("seed").read_text())


def _fails(data, *needles):
    with pytest.raises(SpecError) as info:
        parse_spec(data, "test.toml")
    message = str(info.value)
    assert message.startswith("test.toml: ")
    for needle in needles:
        assert needle in message, message
    return message


def _with(data, path, value):
    d = copy.deepcopy(data)
    node = d
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


_DELETE = object()


def test_seed_spec_loads_as_design_md_says():
    spec = load_spec()
    assert (spec.nq, spec.nt, spec.nf) == (2, 6, 4)
    assert spec.cables[2].anchor == (-0.35, -2.05) and spec.cables[2].link == 2
    assert spec.T_min == (0.0,) * 6 and spec.T_max == (5.0,) * 6
    assert dict(spec.field.params) == {"center_x": 0.8, "center_y": 0.8, "radius": 0.5, "sigma": 0.3, "speed": 0.5}
    assert spec.controller.Ebar == 1.0 and spec.controller.period == 0.001


@pytest.mark.parametrize("path,value,needles", [
    (("name",), "Seed-Robot", ("name", "C identifier", "Seed-Robot")),
    (("name",), _DELETE, ("name", "missing")),
    (("link", 0, "mass"), -1.0, ("link[1].mass", ">= 0.001", "-1")),
    (("link", 1, "length"), "long", ("link[2].length", "number", "long")),
    (("link", 0, "com"), 1.5, ("link[1].com", "<= 1", "1.5")),
    (("link", 0, "inertia"), float("nan"), ("link[1].inertia", "finite")),
    (("link", 0, "colour"), "red", ("link[1]", "unknown key", "colour")),
    (("link", 1, "com"), 0.0, None),  # replaced below: com = 0 alone is fine
    (("description",), "arm */ #error boom /* x", ("description", "'*/'")),
    (("description",), "two\nlines", ("description", "one line")),
    (("cable", 2, "link"), 3, ("cable[3].link", "between 1 and 2", "3")),
    (("cable", 2, "link"), 1.5, ("cable[3].link", "integer", "1.5")),
    (("cable", 0, "anchor"), [1.0], ("cable[1].anchor", "2 entries", "[1.0]")),
    (("cable", 0, "attach"), 2.0, ("cable[1].attach", "<= 1", "2")),
    (("cable", 0, "attach"), _DELETE, ("cable[1].attach", "missing")),
    (("limits", "T_min"), -1.0, ("limits.T_min", "cannot push", "-1")),
    (("limits", "T_max"), 0.0, ("limits.T_max", "must exceed", "0")),
    (("limits", "T_max"), [5.0, 5.0], ("limits.T_max", "6 entries")),
    (("field", "kind"), "spiral", ("field.kind", "circle", "ellipse", "spiral")),
    (("field", "sigma"), 0.0, ("field.sigma", "> 0")),
    (("field", "radius"), _DELETE, ("field.radius", "missing")),
    (("field", "centre"), [0, 0], ("field", "unknown key", "centre")),
    (("controller", "gamma_mode"), "auto", ("controller.gamma_mode", "fixed", "adaptive", "auto")),
    (("controller", "Ebar"), 0, ("controller.Ebar", "> 0")),
    (("controller", "period"), 2.0, ("controller.period", "<= 0.1")),
    (("controller", "gamma"), True, ("controller.gamma", "number", "True")),
    (("start", "q"), [0.1, 0.2], ("start", "exactly one of q")),
    (("start", "elbow"), "up", ("start.elbow", "positive", "negative", "up")),
    (("limits",), _DELETE, ("limits", "missing")),
    (("typo_table",), {}, ("unknown key", "typo_table")),
])
def test_each_mistake_names_key_and_value(seed_data, path, value, needles):
    data = _with(seed_data, path, value)
    if needles is None:  # accepted as it is, but not together with inertia = 0: M(q) would be singular
        parse_spec(data, "test.toml")
        data["link"][1]["inertia"] = 0.0
        needles = ("link[2].inertia", "M(q) is singular")
    _fails(data, *needles)


def test_too_few_cables_or_links(seed_data):
    _fails(_with(seed_data, ("cable",), seed_data["cable"][:2]), "cable", "more cables than links", "2 cables")
    one_link = _with(seed_data, ("link",), seed_data["link"][:1])
    one_link["cable"] = [dict(c, link=1, attach=min(c["attach"], 1.0)) for c in one_link["cable"]]
    _fails(one_link, "link", "at least 2 links")
    _fails(_with(seed_data, ("cable",), []), "cable", "non-empty array")


def test_per_cable_limits_are_accepted(seed_data):
    spec = parse_spec(_with(seed_data, ("limits", "T_max"), [5.0, 5.0, 6.0, 5.0, 5.0, 4.0]), "t.toml")
    assert spec.T_max[2] == 6.0 and spec.T_max[5] == 4.0


def test_unreachable_start_and_bad_files(tmp_path, seed_data):
    from pvfc.modeling.start import start_configuration

    spec = parse_spec(_with(seed_data, ("start", "position"), [3.0, 3.0]), "t.toml")
    with pytest.raises(SpecError, match=r"start.position = \[3.0, 3.0\].*out of reach"):
        start_configuration(spec)
    with pytest.raises(SpecError, match="cannot read robot spec"):
        load_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(SpecError, match="bad.toml: not valid TOML"):
        load_spec(bad)


def test_start_position_needs_two_links(specs):
    from dataclasses import replace

    from pvfc.modeling.spec import StartSpec
    from pvfc.modeling.start import start_configuration

    spec = replace(specs["arm3c8"], start=StartSpec(q=None, position=(1.0, 1.0), elbow="positive"))
    with pytest.raises(SpecError, match="give start.q instead"):
        start_configuration(spec)
