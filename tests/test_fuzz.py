"""The C controller's fuzz campaign: long random sequences of samples, hostile ones among them, on every robot
in both precisions, with the state carried from sample to sample.

Properties checked after every sample:
- every output is finite;
- tensions in the box (adaptive mode, and every bad sample: the safe tension);
- with the guard on, E_aug <= Ebar after every good sample (to a few units in the last place), or where the
  robot alone holds more an empty flywheel; an emptied flywheel (ENERGY_EXCESS) holds at most the refill;
- the stored energy never rises across a bad sample, and after a good sample with the books on the state's
  flywheel holds exactly the booked energy.

`make fuzz` runs it with PVFC_FUZZ_STEPS samples per robot and precision (default here: 4,000), and the
closed-loop campaign (C controller, RK4 plant, 1 % bad samples) over PVFC_FUZZ_SECONDS per robot (default 5).
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from conftest import ALL_ROBOTS

from pvfc.codegen.cbuild import CController
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import BAD_SAMPLE_MASK

STEPS = int(os.environ.get("PVFC_FUZZ_STEPS", "4000"))
EPS = {"double": float(np.finfo(np.float64).eps), "float": float(np.finfo(np.float32).eps)}
HOSTILE = (math.nan, math.inf, -math.inf, 1e38, -1e38, 1e300, 1e-300, 0.0)


def _energy(c: CController) -> float:
    qf = np.array(c.state.qf[:], dtype=float)
    return 0.5 * float(c.params.m_f) * float(qf @ qf)


def _outputs(c: CController) -> np.ndarray:
    out = c.output
    return np.concatenate([np.array(getattr(out, name), dtype=float).ravel() if not isinstance(getattr(out, name),
                                                                                             (int, float))
                           else [float(getattr(out, name))] for name, _ in out._fields_])


@pytest.mark.slow
# a float build is handed 1e300 on purpose: the cast to float32 overflows to Inf, which the step must refuse
@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_fuzz_campaign(robot, precision, specs, c_libraries):
    spec = specs[robot]
    c = CController(spec, c_libraries[(robot, precision)], use_float=precision == "float")
    rng = np.random.default_rng(abs(hash((robot, precision))) % 2**32)
    q0 = start_configuration(spec)
    assert c.init(q0, np.zeros(spec.nq)) == 0
    T_min0, T_max0 = np.array(c.params.T_min[:]), np.array(c.params.T_max[:])
    Ebar0, h_max = float(c.params.Ebar), float(c.params.h_max)
    counts = {"good": 0, "bad": 0, "clipped": 0}
    tol = 8 * EPS[precision]
    for k in range(STEPS):
        # parameters: occasionally changed within their ranges (Ebar, gamma, mode, guard, books, refill)
        if rng.random() < 0.02:
            c.params.Ebar = Ebar0 * float(rng.choice([0.5, 1.0, 2.0, 10.0]))
            c.params.gamma_nominal = float(rng.choice([0.0, 1.0, 5.0, rng.uniform(0, 50)]))
            c.params.gamma_mode = int(rng.integers(0, 2))
            c.params.energy_guard = int(rng.random() < 0.8)
            c.params.flywheel_update = int(rng.random() < 0.8)
            c.params.energy_refill = float(rng.choice([0.0, 0.0, 0.05, 5.0]))
        if rng.random() < 0.002:  # a restart, as after a reset
            c.init(q0 + rng.normal(0, 0.01, spec.nq), rng.normal(0, 0.2, spec.nq))
        q = q0 + rng.normal(0, 0.02, spec.nq)
        dq = rng.normal(0, float(rng.choice([0.05, 0.5, 3.0])), spec.nq)
        h = float(rng.uniform(0.2, 1.0) * h_max)
        r = rng.random()
        if r < 0.05:
            q[rng.integers(spec.nq)] = float(rng.choice(HOSTILE))
        elif r < 0.10:
            dq[rng.integers(spec.nq)] = float(rng.choice(HOSTILE))
        elif r < 0.13:
            h = float(rng.choice([math.nan, -1e-3, 2 * h_max, 1e300]))
        before = _energy(c)
        status = c.step(q, dq, h)
        out = _outputs(c)
        assert np.all(np.isfinite(out)), (k, status)
        T = c.T
        Ebar = float(c.params.Ebar)
        bad = status & BAD_SAMPLE_MASK
        if bad or c.params.gamma_mode == 1:
            slack = 1e-9 * T_max0 + (1e-5 * T_max0 if precision == "float" else 0.0)
            assert np.all(T >= T_min0 - slack) and np.all(T <= T_max0 + slack), (k, status, T)
        after = _energy(c)
        if bad:
            counts["bad"] += 1
            assert after <= before * (1 + 1e-12) + 1e-300, (k, status, before, after)
        else:
            counts["good"] += 1
            counts["clipped"] += bool(status & 2)
            E_aug, E_fly, added = (float(getattr(c.output, x)) for x in ("E_aug", "E_flywheel", "E_added"))
            if status & 64:
                # emptied: at most what the refill put back
                assert E_fly <= added * (1 + tol) + 1e-300, (k, status, E_fly, added)
            if c.params.energy_guard:
                # at most Ebar, unless the robot alone holds more (then the flywheel is empty)
                assert E_aug <= Ebar * (1 + tol) or E_fly == 0.0, (k, status, E_aug, Ebar)
            if c.params.flywheel_update:
                assert after == pytest.approx(float(c.state.Ef), rel=64 * EPS[precision], abs=1e-30), (k, status)
        assert after <= 1e6 * max(Ebar, Ebar0) * 10
    assert counts["good"] > STEPS // 3 and counts["bad"] > STEPS // 20, counts
    print(f"{robot} {precision}: {STEPS} samples, {counts}")



CLOSED_LOOP_SECONDS = float(os.environ.get("PVFC_FUZZ_SECONDS", "5"))


@pytest.mark.slow
@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_closed_loop_campaign_with_bad_samples(robot, specs, controllers, c_libraries):
    """The C controller against the RK4 plant, 1 % of its samples made bad (a NaN measurement, a step above
    h_max): the measured augmented energy stays at or below Ebar after every good sample, tensions stay in
    the box, and the stored energy does not jump across the bad samples."""
    from pvfc.modeling.plant import Plant, wall_vector

    spec = specs[robot]
    c = CController(spec, c_libraries[(robot, "double")])
    plant = Plant(controllers[robot].model).rk4_step(substeps=2)
    wall = wall_vector(False, (0.0, 1.0), 0.0, 0.0, 0.0)
    h = spec.controller.period
    rng = np.random.default_rng(5)
    q, dq = start_configuration(spec), np.zeros(spec.nq)
    assert c.init(q, dq) == 0
    Ebar = float(c.params.Ebar)
    lo, hi = np.array(c.params.T_min[:]), np.array(c.params.T_max[:])
    bad_samples, T_held = 0, c.T
    for k in range(int(CLOSED_LOOP_SECONDS / h)):
        qs = q.copy()
        hs = h
        r = rng.random()
        if r < 0.005:
            qs[rng.integers(spec.nq)] = math.nan
        elif r < 0.01:
            hs = 2 * float(c.params.h_max)
        before = _energy(c)
        status = c.step(qs, dq, hs)
        T = c.T
        assert np.all(T >= lo - 1e-9) and np.all(T <= hi + 1e-9), (k, status)
        if status & BAD_SAMPLE_MASK:
            bad_samples += 1
            assert _energy(c) <= before * (1 + 1e-12) + 1e-300, (k, status)
        else:
            assert float(c.output.E_aug) <= Ebar * (1 + 1e-14), (k, status)
        T_held = T
        res = plant(q, dq, T_held, h, wall)
        q, dq = np.array(res[0]).ravel(), np.array(res[1]).ravel()
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(dq)), k
    assert bad_samples > 0
