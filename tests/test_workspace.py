"""pvfc workspace: the map agrees with the design check and with closed-loop behaviour."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pvfc.cli import main
from pvfc.modeling.checks import design_report
from pvfc.modeling.workspace import workspace_map


@pytest.fixture(scope="module")
def seed_map(seed_spec, seed_controller):
    return workspace_map(seed_spec, seed_controller, grid=15, path_samples=90)


def test_path_margin_is_the_design_checks(seed_map, seed_spec, seed_controller):
    report = design_report(seed_spec, seed_controller, path_samples=90, closure_samples=90)
    assert np.nanmin(seed_map.path_margin) == pytest.approx(report.margin_min, abs=1e-6)


def test_gamma_range_matches_the_seed_scenarios(seed_map):
    # seed_gamma1 keeps the tensions inside, seed_gamma5 leaves the box at its start on the path's band
    lo, hi = seed_map.gamma_range
    assert lo < 1.0 < hi < 5.0


def test_an_anchor_moved_onto_the_path_loses_closure_there(seed_spec):
    from dataclasses import replace

    cables = list(seed_spec.cables)
    cables[3] = replace(cables[3], anchor=(0.8, 0.8))  # the path's centre: cable 4 can only pull inwards
    bad = replace(seed_spec, cables=tuple(cables))
    wm = workspace_map(bad, grid=9, path_samples=40)
    assert np.nanmin(wm.path_margin) < np.nanmin(workspace_map(seed_spec, grid=9, path_samples=40).path_margin)


def test_cli_writes_the_map_and_its_summary(tmp_path):
    assert main(["workspace", "--out", str(tmp_path), "--grid", "9"]) == 0
    data = json.loads((tmp_path / "seed_workspace.json").read_text())
    assert data["path_margin_min"] > 2.0 and data["grid_points_reached"] > 0
    assert (tmp_path / "seed_workspace.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["workspace", "--out", str(tmp_path), "--grid", "1"]) == 2
