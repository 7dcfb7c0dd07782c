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
