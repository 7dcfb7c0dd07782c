"""A controller built without the null-space search (controller.tension_distribution = "paper_only"): no switch
and no search kernels in what is generated, and the step the search build takes with tension_distribution = 0.
The C and kernel tests of every build run on these robots too (conftest.PAPER_ONLY_ROBOTS)."""
from __future__ import annotations

import tomllib

import numpy as np
import pytest
from conftest import PAPER_ONLY_ROBOTS, random_states, step_inputs

from pvfc.codegen.generate import render_controller
from pvfc.fmu.render import render_fmu
from pvfc.modeling import interface as itf
from pvfc.modeling.reader import SpecError
from pvfc.modeling.spec import builtin_spec_path, parse_spec
from pvfc.modeling.variables import parameter_slices, parameter_variables
from pvfc.runtime.scenario import parse_scenarios


@pytest.mark.parametrize("robot", PAPER_ONLY_ROBOTS)
def test_nothing_generated_names_the_search(robot, specs, controllers):
    spec = specs[robot]
    assert "tension_distribution" not in {v.name for v in parameter_variables(spec)}
    # the structure is A alone (and under gravity g at q): a platform's safe tension is made from A, as an arm's is
    assert itf.structure_size(spec) == spec.nq * spec.nt + (spec.nq if spec.has_gravity else 0)
    kernels = controllers[robot].kernels
    assert not [k for k in kernels if k.startswith(("interval", "distribute"))], sorted(kernels)
    files = render_controller(spec, controllers[robot])
    upper = robot.upper()
    assert f"#define {upper}_NULL_SPACE_SEARCH 0" in files[f"{robot}_pvfc.h"]
    # no parameter member, no search kernel or helper
    for name, text in files.items():
        for word in (" tension_distribution;", "_interval_raw", "_distribute_raw", "_gamma_box(", "_distribute("):
            assert word not in text, (name, word)
    assert " tension_distribution;" in render_controller(
        specs[PAPER_ONLY_ROBOTS[robot]], controllers[PAPER_ONLY_ROBOTS[robot]])[f"{PAPER_ONLY_ROBOTS[robot]}_pvfc.h"]
    base = specs[PAPER_ONLY_ROBOTS[robot]]
    assert f"#define {PAPER_ONLY_ROBOTS[robot].upper()}_NULL_SPACE_SEARCH 1" in render_controller(
        base, controllers[PAPER_ONLY_ROBOTS[robot]])[f"{base.name}_pvfc.h"]
    xml = render_fmu(spec, 2)["modelDescription.xml"]
    assert "TensionDistribution" not in xml and 'name="tension_distribution"' not in xml


@pytest.mark.parametrize("robot", PAPER_ONLY_ROBOTS)
def test_the_step_is_the_search_builds_with_the_papers_distribution(robot, specs, controllers):
    """The one-piece step of the build without the search against the search build's with tension_distribution = 0
    on the same random states (the bad samples' safe tension too: a platform's from A's pseudo-inverse instead of
    the null-space basis, the same tension to round-off)."""
    base = PAPER_ONLY_ROBOTS[robot]
    spec, ctl, full = specs[robot], controllers[robot], controllers[base]
    fns = ctl.model.functions()
    sl, sl_full = parameter_slices(spec), parameter_slices(specs[base])
    at = sl_full["tension_distribution"].start
    rng = np.random.default_rng(2026)
    worst, statuses = 0.0, set()
    for q, dq, qf, p in random_states(spec, rng, 400):
        if rng.uniform() < 0.3:  # a narrow box: the line's tension leaves it (the minimax path, the clip)
            p = p.copy()
            p[sl["T_max"]] = p[sl["T_min"]] + rng.uniform(0.02, 0.5) * (p[sl["T_max"]] - p[sl["T_min"]])
        kw = step_inputs(spec, fns, rng, q, dq, qf, p)
        del kw["p"]
        got = {k: np.array(v, dtype=float).ravel() for k, v in ctl.step(**kw, p=p).items()}
        ref = {k: np.array(v, dtype=float).ravel() for k, v in full.step(**kw, p=np.insert(p, at, 0.0)).items()}
        assert set(got) == set(ref)
        for key in ref:
            err = np.max(np.abs(got[key] - ref[key]) / np.maximum(1.0, np.abs(ref[key])))
            worst = max(worst, float(err))
        assert got["status"][0] == ref["status"][0]
        statuses.add(int(ref["status"][0]))
    assert worst <= 1e-9, worst
    # the ordinary path, a clipped sample, a bad one
    assert 0 in statuses and any(s & 2 for s in statuses) and any(s & 28 for s in statuses), statuses


def test_the_spec_key_and_a_scenario_that_asks_for_the_search(specs):
    data = tomllib.loads(builtin_spec_path("seed").read_text(encoding="utf-8"))
    data["controller"]["tension_distribution"] = "paper_only"
    spec = parse_spec(data, "seed.toml")
    assert not spec.controller.null_space_search and spec.controller.paper_distribution
    data["controller"]["tension_distribution"] = "paper_ony"
    with pytest.raises(SpecError, match="controller.tension_distribution.*paper_only"):
        parse_spec(data, "seed.toml")
    scenarios = {"robot": "seed", "scenario": {"s": {"duration": 1.0, "expect": ["passive"],
                                                     "parameters": {"tension_distribution": "null_space"}}}}
    with pytest.raises(SpecError, match="scenario.s.parameters.tension_distribution: seed is built without"):
        parse_scenarios(scenarios, spec, "seed_scenarios.toml")
