"""A master that steps the two FMUs side by side (Jacobi) against the bench's `<robot>_side_by_side` scenarios.

docs/fmu.md says such a master is the bench with a one-period delay (`[sensing] delay = 1`), and that the
stored energy then drains unless `energy_refill` is set. These tests run our controller and plant FMUs in
the fmpy Jacobi master of tests/jacobi_master.py and compare, sample by sample, with `pvfc verify`'s run of
the scenario (C controller, compiled plant, the C master loop).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from jacobi_master import JacobiRun, run_jacobi

from pvfc.modeling.spec import load_spec
from pvfc.runtime.run import Runner, RunOptions, ScenarioResult
from pvfc.runtime.scenario import default_scenario_path, load_scenarios
from pvfc.runtime.sensing import Sensing

# Measured: the two agree to 4e-14 J and 2e-13 N over 20 s (round-off of two builds of the same C);
# a master that read the plant a period earlier or later would differ by mJ and tenths of a newton.
E_TOL, T_TOL = 1e-9, 1e-9


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """{robot: (controller FMU, plant FMU)}, FMI 2."""
    from pvfc.fmu.build import build_fmu

    out = tmp_path_factory.mktemp("side_by_side_fmus")
    built = {}
    for robot in ("planar4", "pointmass4"):
        spec = load_spec(robot)
        built[robot] = (build_fmu(spec, out / robot, fmi_version=2, plant=False),
                        build_fmu(spec, out / robot, fmi_version=2, plant=True))
    return built


def scenario(robot: str, name: str):
    spec = load_spec(robot)
    return spec, load_scenarios(spec, default_scenario_path(spec, robot)).select([name])[0]


def bench(robot: str, name: str) -> ScenarioResult:
    """The scenario as `pvfc verify` runs it (every sample kept: 20 s at 1 kHz is within the record limit)."""
    spec, sc = scenario(robot, name)
    result = Runner(spec, RunOptions(backend="c", plant="c")).run(sc)
    assert result.record_every == 1, f"{name}: thinned signals, the comparison needs every sample"
    return result


def jacobi(fmus, robot: str, name: str, plant_first: bool = False, seconds: float | None = None) -> JacobiRun:
    """The scenario's controller parameters in the Jacobi master, from the plant FMU's start (the spec's)."""
    spec, sc = scenario(robot, name)
    assert sc.start_q is None and sc.start_position is None, f"{name}: the FMUs start at the spec's start"
    n = sc.n_steps if seconds is None else int(round(seconds / sc.period))
    controller, plant = fmus[robot]
    return run_jacobi(controller, plant, sc.period, n, dict(sc.parameters), plant_first=plant_first)


@pytest.fixture(scope="module")
def planar4_jacobi(fmus) -> JacobiRun:
    return jacobi(fmus, "planar4", "planar4_side_by_side")


@pytest.mark.parametrize("robot", ["planar4", "spatial8", "pointmass4"])
def test_side_by_side_scenarios_are_a_one_period_delay_and_nothing_else(robot):
    # the delay alone equals a Jacobi master; noise or a lag on top would be something else
    for name in (f"{robot}_side_by_side", f"{robot}_side_by_side_refill"):
        _, sc = scenario(robot, name)
        assert sc.sensing == Sensing(delay=1), name
        assert sc.actuation.ideal and sc.mismatch is None and sc.wall is None, name
        assert sc.duration <= 20.0, f"{name}: keep make verify fast"
    assert dict(scenario(robot, f"{robot}_side_by_side")[1].parameters).get("energy_refill", 0.0) == 0.0
    assert dict(scenario(robot, f"{robot}_side_by_side_refill")[1].parameters)["energy_refill"] > 0.0


def compare(result: ScenarioResult, run: JacobiRun) -> None:
    sig = result.signals
    assert sig["t"].shape == run.t.shape
    np.testing.assert_allclose(sig["q"], run.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sig["E_aug"], run.E_aug, rtol=0, atol=E_TOL)
    np.testing.assert_allclose(sig["T"], run.T, rtol=0, atol=T_TOL)
    # what the plant held over [t_k, t_k + h] in the Jacobi master: the bench's command of the sample before
    np.testing.assert_allclose(run.T_applied[1:], sig["T"][:-1], rtol=0, atol=T_TOL)


@pytest.mark.slow
def test_bench_delay_is_the_jacobi_master(planar4_jacobi):
    compare(bench("planar4", "planar4_side_by_side"), planar4_jacobi)


@pytest.mark.slow
def test_bench_delay_with_refill_is_the_jacobi_master(fmus):
    name = "pointmass4_side_by_side_refill"
    run = jacobi(fmus, "pointmass4", name)
    compare(bench("pointmass4", name), run)
    assert np.all(np.abs(run.E_aug - 0.5) <= 1e-9), "the refill keeps E_aug at Ebar"


@pytest.mark.slow
def test_jacobi_master_drains_the_stored_energy(planar4_jacobi):
    # more than the 1 % "energy conserved" allows in 20 s, steadily; the tensions stay inside, no bad sample
    E = planar4_jacobi.E_aug
    assert E[0] == pytest.approx(1.0, abs=1e-12)
    assert E[-1] < 0.99
    assert E[10000] < 0.995 and E[-1] < E[10000]
    assert not planar4_jacobi.status.any()
    # docs/fmu.md's table quotes this run's E_aug at 20 s (measured in ecospy; the same six digits here)
    page = (Path(__file__).resolve().parents[1] / "docs" / "fmu.md").read_text(encoding="utf-8")
    (quoted,) = re.findall(r"^\| `planar4` \| 0 \| 1 \| ([\d.]+) \|", page, re.M)
    assert planar4_jacobi.t[-1] == pytest.approx(20.0)
    assert float(quoted) == pytest.approx(E[-1], abs=5e-7), (quoted, E[-1])


@pytest.mark.slow
def test_plant_first_keeps_the_energy(fmus):
    # the same FMUs in sequence (Gauss-Seidel, plant first: pvfc's own master) drain nothing
    run = jacobi(fmus, "planar4", "planar4_side_by_side", plant_first=True, seconds=5.0)
    assert np.all(np.abs(run.E_aug - 1.0) <= 1e-9)
    np.testing.assert_array_equal(run.T_applied, run.T)
