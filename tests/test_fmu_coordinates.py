"""Both FMUs of every robot kind describe each coordinate in its own unit and words (a platform's positions in m
and m/s, its angles in rad and rad/s), as the spec's coordinates say: the variable lists the modelDescription.xml
is rendered from."""
from __future__ import annotations

import pytest
from conftest import ALL_ROBOTS

from pvfc.fmu.variables import controller_variables, plant_variables
from pvfc.modeling.spec import coordinates


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_every_coordinate_has_its_own_unit_and_words_in_both_fmus(robot, specs):
    spec = specs[robot]
    coords = coordinates(spec)
    plant = {v.name: v for v in plant_variables(spec)}
    controller = {v.name: v for v in controller_variables(spec)}
    for i, (text, unit) in enumerate(coords, start=1):
        for table in (plant, controller):
            assert (table[f"q{i}"].unit, table[f"dq{i}"].unit) == (unit, f"{unit}/s"), (robot, i)
        assert text in plant[f"q{i}"].description and text in plant[f"dq{i}"].description
        assert plant[f"q0_{i}"].unit == unit and plant[f"dq0_{i}"].unit == f"{unit}/s"
        assert text in plant[f"q0_{i}"].description and text in plant[f"dq0_{i}"].description
    if spec.parallel:  # a platform's positions are no joint angles
        assert not any("joint angle" in v.description for v in plant.values())
