"""Design-time checks: Ebar margin and band, wrench closure along the path."""
from __future__ import annotations

import copy
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from pvfc.modeling.checks import DesignError, closure_lp, design_report
from pvfc.modeling.spec import builtin_spec_path, parse_spec


def test_seed_design_numbers(seed_spec, seed_controller):
    r = design_report(seed_spec, seed_controller)
    assert not r.errors
    assert r.path_energy_max == pytest.approx(0.63, abs=0.01)     # "max 0.63 J on the circle"
    assert r.band_inner == pytest.approx(0.06, abs=0.01)          # "from about 0.06 m inside"
    assert r.band_outer == pytest.approx(0.03, abs=0.01)          # "to 0.03 m outside"
    assert r.margin_min > 2.0                                     # "tension-distribution margin above 2 N"
    assert r.sigma_min > 0.8
    assert "margin" in r.text()


def test_ebar_below_the_field_energy_is_refused(seed_spec):
    spec = replace(seed_spec, controller=replace(seed_spec.controller, Ebar=0.5))
    r = design_report(spec)
    assert any("controller.Ebar = 0.5 J is not above" in e for e in r.errors)
    with pytest.raises(DesignError, match="design check failed"):
        r.raise_if_failed()


def test_start_outside_the_band_is_refused(seed_spec, seed_controller):
    from pvfc.modeling.start import start_configuration

    q_far = start_configuration(seed_spec, position=(0.8 + 0.7 * np.cos(1), 0.8 + 0.7 * np.sin(1)))
    r = design_report(seed_spec, seed_controller, starts=[("far", q_far)])
    assert any(e.startswith("start far") for e in r.errors)


def test_lost_wrench_closure_is_reported_with_where(seed_spec):
    data = tomllib.loads(builtin_spec_path("seed").read_text())
    # keep only cables pulling from above/right on link 2: no positive null vector
    broken = copy.deepcopy(data)
    for c in broken["cable"]:
        c["anchor"] = [3.0 + 0.1 * c["attach"], 3.0]
    spec = parse_spec(broken, "broken.toml")
    r = design_report(spec, path_samples=72, closure_samples=12)
    assert any("wrench closure is lost" in e and "m:" in e for e in r.errors), r.errors
    assert r.closure_fail


def test_closure_lp_on_known_cases():
    # one joint, two antagonist cables: closure, margin = half the range
    A = np.array([[1.0, -1.0]])
    closure, margin = closure_lp(A, np.zeros(2), np.full(2, 4.0))
    assert closure == pytest.approx(1.0) and margin == pytest.approx(2.0)
    # both pull the same way: no closure
    closure, _ = closure_lp(np.array([[1.0, 1.0]]), np.zeros(2), np.full(2, 4.0))
    assert closure <= 1e-9


# ---- suspended robots: closure is information under gravity, feasibility decides -------------------------

def _crane(**changes) -> dict:
    """A 2 kg point mass in a vertical plane hanging from three cables, every anchor above the path: no
    tension distribution can pull it down, so wrench closure never holds; gravity does."""
    data = {
        "name": "crane3", "kind": "point_mass", "gravity": [0.0, -9.81], "body": {"mass": 2.0},
        "cable": [{"anchor": [-1.0, 1.0]}, {"anchor": [0.0, 1.2]}, {"anchor": [1.0, 1.0]}],
        "limits": {"T_min": 0.0, "T_max": 20.0},
        "field": {"kind": "circle", "center": [0.0, 0.1], "radius": 0.3, "sigma": 0.2, "speed": 0.3},
        "controller": {"m_f": 1.0, "Ebar": 0.5, "gamma": 1.0, "gamma_mode": "adaptive", "period": 0.001},
        "start": {"q": [0.3, 0.1]},
    }
    data.update(changes)
    return data


def test_a_suspended_robot_passes_with_closure_as_information():
    r = design_report(parse_spec(_crane(), "crane3.toml"), path_samples=72, closure_samples=12)
    assert not r.errors, r.errors
    assert not r.closure_required
    assert len(r.closure_fail) == 12 and r.closure_min < 0.0   # closure lost everywhere: all cables pull up
    assert r.wrench_margin_min > 5.0                            # 2 kg on three 20 N cables: room to spare
    text = r.text()
    assert "wrench closure lost at 12 of 12 sampled points: information only, not required under gravity" in text
    assert "ERROR" not in text
    # the zero-wrench margin (holding the robot without gravity) means nothing here: no warning about it
    assert not any("zero-wrench" in w for w in r.warnings)


def test_a_suspended_robot_too_heavy_for_its_cables_is_refused():
    # three cables of at most 5 N cannot hold 19.62 N
    r = design_report(parse_spec(_crane(limits={"T_min": 0.0, "T_max": 5.0}), "weak.toml"),
                      path_samples=72, closure_samples=12)
    assert len(r.errors) == 1, r.errors
    assert "no tension inside [T_min, T_max] delivers gravity plus the field's load" in r.errors[0]
    assert "the cables must hold the robot's weight, 19.62 N, against gravity" in r.errors[0]
    assert r.wrench_margin_min < 0.0
    with pytest.raises(DesignError, match="design check failed"):
        r.raise_if_failed()


def test_without_gravity_the_same_robot_needs_closure():
    r = design_report(parse_spec(_crane(gravity=[0.0, 0.0]), "floating.toml"), path_samples=72,
                      closure_samples=12)
    assert r.closure_required
    assert len(r.errors) == 1 and r.errors[0].startswith("wrench closure is lost on the task path at 12 of 12")
    assert "information only" not in r.text()


def test_a_rank_deficient_structure_matrix_is_refused_under_gravity():
    # two cables from the same anchor pull along one line: no horizontal force at all
    cables = [{"anchor": [0.0, 1.2]}, {"anchor": [0.0, 1.2]}, {"anchor": [0.0, 1.2]}]
    r = design_report(parse_spec(_crane(cable=cables), "line.toml"), path_samples=72, closure_samples=12)
    assert any(e.startswith("the structure matrix A loses full row rank") for e in r.errors), r.errors


def test_the_documented_suspended_example_is_the_test_s_robot_and_passes():
    from conftest import REPO

    from pvfc.modeling.spec import load_spec

    spec = load_spec(REPO / "examples" / "suspended" / "crane3.toml")
    ours = parse_spec(_crane(), "crane3.toml")
    assert (spec.cables, spec.T_max, spec.gravity, spec.body) == (ours.cables, ours.T_max, ours.gravity, ours.body)
    r = design_report(spec, path_samples=72, closure_samples=12)
    assert not r.errors and not r.closure_required
