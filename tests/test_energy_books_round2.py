"""Regression tests of the second adversarial review's wrong results (energy books, guard, FMU state, refill).

Each test names the defect it covers; each failed on the code before the fix:
- a bad sample restarted the books from the unbooked explicit-Euler flywheel (639,148 J against Ebar = 3 J);
- the guard's E_target - (KE + E_target - Ebar) cancelled (float: E_aug = 1.00099 J against Ebar = 1 J);
- a crafted FMU blob served its own outputs (T = -1e30 with status 0), step mode with initialized = 0 was taken;
- with energy_refill > 0 the FMU served one tension (h = 0) and booked another, and E_added read 0;
- a doStep refused for h above h_max left the status output at 0;
- a bad sample's E_flywheel read -1e38 with an invalid m_f.
"""
from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import ALL_ROBOTS
from test_fmu import ERROR, OK, WARNING, Slave
from test_hardening import _blob, _d, _do_step, _fnv1a
from test_hardening import _restore_status as _restore

from pvfc.cli import main
from pvfc.codegen.cbuild import CController
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import BAD_SAMPLE_MASK, STATUS_INVALID_INPUT

EPS = {"double": np.finfo(np.float64).eps, "float": np.finfo(np.float32).eps}


def _ctl(spec, lib, precision="double") -> CController:
    return CController(spec, lib, use_float=precision == "float")


def _energy(c: CController) -> float:
    qf = np.array(c.state.qf[:], dtype=float)
    return 0.5 * float(c.params.m_f) * float(qf @ qf)


@pytest.mark.parametrize("guard", [1, 0], ids=["guard", "no_guard"])
@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_state_flywheel_holds_the_booked_energy_and_bad_samples_never_raise_it(robot, guard, specs, c_libraries):
    """Defect: after a good sample the state kept the Euler flywheel at any magnitude (the booked energy only in
    Ef); a bad sample restarted the books from it. Random walks with random bad samples (NaN q, NaN q', h above
    h_max, h < 0), fast enough that the Euler magnitude is far from the booked one."""
    spec = specs[robot]
    c = _ctl(spec, c_libraries[(robot, "double")])
    c.params.energy_guard = guard
    h_max = float(c.params.h_max)
    rng = np.random.default_rng(17 + guard)
    q0 = start_configuration(spec)
    assert c.init(q0, np.zeros(spec.nq)) == 0
    Ebar = float(c.params.Ebar)
    q, goods, bads = q0.copy(), 0, 0
    for k in range(400):
        q = q0 + rng.normal(0, 0.02, spec.nq)
        dq = rng.normal(0, 0.6, spec.nq)
        h = h_max * rng.uniform(0.2, 1.0)
        kind = rng.integers(0, 8)
        qs, dqs = q.copy(), dq.copy()
        if kind == 0:
            qs[rng.integers(spec.nq)] = math.nan
        elif kind == 1:
            dqs[rng.integers(spec.nq)] = math.nan
        elif kind == 2:
            h = 2 * h_max
        elif kind == 3:
            h = -1e-3
        before = _energy(c)
        status = c.step(qs, dqs, h)
        after = _energy(c)
        if status & BAD_SAMPLE_MASK:
            bads += 1
            assert after <= before * (1 + 1e-12) + 1e-300, (k, status, before, after)
            assert float(c.output.E_flywheel) <= before * (1 + 1e-12) + 1e-300, (k, status)
        else:
            goods += 1
            # the flywheel the state carries is the booked one
            assert after == pytest.approx(float(c.state.Ef), rel=1e-12, abs=1e-300), (k, status, after, c.state.Ef)
        if guard:
            assert after <= Ebar * (1 + 1e-12), (k, status, after)
    assert goods > 100 and bads > 100


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_no_guard_a_nan_after_an_emptied_flywheel_keeps_it_empty(robot, specs, c_libraries):
    """Defect: guard off, books on: one NaN measurement after a status-67 sample (flywheel emptied) moved the
    flywheel from 0 to 17,496 J. A sample whose cables gave the robot more than the flywheel held empties it;
    the NaN sample after it must hold it empty."""
    spec = specs[robot]
    c = _ctl(spec, c_libraries[(robot, "double")])
    c.params.energy_guard = 0
    q0 = start_configuration(spec)
    assert c.init(q0, np.zeros(spec.nq)) == 0
    lengths = np.array(c.state.l_prev[:])
    # books that say the held tension did far more work than the flywheel held: the books empty it
    c.state.Ef = 1e-6
    c.state.T_hold[:] = list(np.array(c.params.T_max[:]))
    c.state.l_prev[:] = list(lengths + 0.01)
    status = c.step(q0, np.full(spec.nq, 0.3), float(c.params.h_max))
    assert status & 64, status  # ENERGY_EXCESS: emptied
    assert _energy(c) == 0.0 and c.state.Ef == 0.0
    nan_q = q0.copy()
    nan_q[0] = math.nan
    assert c.step(nan_q, np.zeros(spec.nq), 1e-3) & STATUS_INVALID_INPUT
    assert _energy(c) == 0.0
    c.step(q0, np.zeros(spec.nq), 1e-3)
    assert float(c.output.E_aug) <= float(c.params.Ebar)


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_the_guard_caps_E_aug_at_Ebar_without_cancellation(robot, precision, specs, c_libraries):
    """Defect: E_guarded = E_target - (KE + E_target - Ebar) cancelled when the flywheel held far more than Ebar
    (Ebar lowered at run time): float E_aug = 1.00099 J against Ebar = 1 J (spatial8 3.0273 J against 3 J),
    double +2.8e-11 J."""
    spec = specs[robot]
    c = _ctl(spec, c_libraries[(robot, precision)], precision)
    q0 = start_configuration(spec)
    Ebar = float(c.params.Ebar)
    rng = np.random.default_rng(3)
    worst = 0.0
    for factor in (1e2, 1e3, 3e4):
        c.params.Ebar = Ebar * factor
        assert c.init(q0, np.zeros(spec.nq)) == 0
        c.params.Ebar = Ebar
        for _ in range(20):
            dq = rng.normal(0, 0.05, spec.nq)
            status = c.step(q0 + rng.normal(0, 1e-3, spec.nq), dq, 1e-3)
            if status & BAD_SAMPLE_MASK:
                continue
            worst = max(worst, float(c.output.E_aug) / float(c.params.Ebar) - 1)
    # a few units in the last place: the rescaled flywheel's energy is recomputed from its velocity
    assert worst <= 8 * EPS[precision], worst


# ---- the FMU: outputs from the restored state, reachable mode combinations ---------------------------------

def _forge(blob: bytes, old: bytes, new: bytes) -> bytes:
    """Replace the last occurrence of `old` (the cached outputs come last in the blob), mark the outputs clean
    (dirty = 0) and recompute the unkeyed checksum, as a forger would."""
    i = blob.rindex(old)
    body = bytearray(blob[:i] + new + blob[i + len(new):-8])
    struct.pack_into("<i", body, _mode_offset() + 16, 0)
    return bytes(body) + _fnv1a(bytes(body))


@pytest.mark.parametrize("forged", [-1e30, 5e37, -3.0])
@pytest.mark.parametrize("version", [2, 3])
def test_a_forged_blob_never_serves_its_own_tensions(seed_spec, seed_fmus, version, forged):
    """Defect: a blob with dirty = 0 and T = -1e30 (or 5e37, or -3 N on one cable) and its checksum recomputed
    was accepted, and GetReal returned the forged tension with status 0 until the next doStep."""
    s = Slave(seed_fmus[(False, version)], "forged")
    q0 = start_configuration(seed_spec)
    s.start(reals={"q1": q0[0], "q2": q0[1], "dq1": 0.3, "dq2": -0.2})
    s.do_step(0.0, 1e-3)
    T = s.get_real(*(f"T{i + 1}" for i in range(seed_spec.nt)))
    status = s.get_int("status")[0]
    blob = _blob(s)
    crafted = _forge(blob, _d(T[2]), _d(forged))
    assert _restore(s, crafted) == OK
    again = s.get_real(*(f"T{i + 1}" for i in range(seed_spec.nt)))
    np.testing.assert_array_equal(again, T)  # recomputed from the restored state, as before the save
    assert s.get_int("status")[0] == status
    s.free()


def _mode_offset() -> int:
    """Offset of InstanceState.mode in the blob: after the header (8 magic + 64 token + an 8-byte size); then
    a 4-byte pad, the double time, and the int flags dirty and initialized."""
    return 8 + 64 + 8


@pytest.mark.parametrize("version", [2, 3])
def test_step_mode_with_initialized_0_is_refused(seed_spec, seed_fmus, version):
    """Defect: a blob in step mode with initialized = 0 was accepted, and every output refresh re-ran the
    flywheel start. Every mode must come with the initialized flag the FMU gives it."""
    s = Slave(seed_fmus[(False, version)], "modes")
    q0 = start_configuration(seed_spec)
    s.start(reals={"q1": q0[0], "q2": q0[1]})
    s.do_step(0.0, 1e-3)
    blob = _blob(s)
    base = _mode_offset()
    mode = struct.unpack_from("<I", blob, base)[0]
    dirty, initialized = struct.unpack_from("<ii", blob, base + 16)
    assert mode == 4 and initialized == 1, (mode, dirty, initialized)  # MODE_STEP
    for new_mode, new_init in ((4, 0), (1, 1), (2, 1), (8, 0)):
        body = bytearray(blob[:-8])
        struct.pack_into("<I", body, base, new_mode)
        struct.pack_into("<ii", body, base + 16, dirty, new_init)
        crafted = bytes(body) + _fnv1a(bytes(body))
        s.messages.clear()
        assert _restore(s, crafted) == ERROR, (new_mode, new_init)
        assert any("initialized" in m for _, _, m in s.messages), s.messages
    assert _restore(s, blob) == OK
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_the_tension_read_before_dostep_is_the_one_held_and_booked_with_refill(seed_spec, seed_fmus, c_libraries,
                                                                               version):
    """Defect: with energy_refill > 0, outputs read before doStep were evaluated with h = 0 (no refill) and doStep
    held another tension (stopped robot, 0.6 J deficit: T1 read 2.1637 N, booked 1.6016 N); E_added read 0.
    The refill's budget is now the time since the previous sample: the FMU reads what the C step books."""
    q0 = start_configuration(seed_spec)
    h = 1e-3
    dq0 = np.array([0.8, -0.4])
    s = Slave(seed_fmus[(False, version)], "refill")
    # started moving, then stopped where it is: the flywheel holds Ebar minus the start's kinetic energy
    s.start(reals={"q1": q0[0], "q2": q0[1], "dq1": dq0[0], "dq2": dq0[1], "energy_refill": 20.0})
    s.set_real({"dq1": 0.0, "dq2": 0.0})
    c = _ctl(seed_spec, c_libraries[("seed", "double")])
    c.params.energy_refill = 20.0
    assert c.init(q0, dq0) == 0
    names = [f"T{i + 1}" for i in range(seed_spec.nt)]
    added = []
    for k in range(6):
        read = s.get_real(*names, "E_added", "E_flywheel")
        c.step(q0, np.zeros(2), h)
        np.testing.assert_allclose(read[:-2], c.T, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(np.array(c.state.T_hold[:]), c.T)  # held and booked
        assert read[-2] == pytest.approx(float(c.output.E_added), abs=1e-15)
        assert read[-1] == pytest.approx(float(c.output.E_flywheel), abs=1e-14)
        added.append(read[-2])
        s.do_step(k * h, h)
    assert added[0] == 0.0 and min(added[1:]) == pytest.approx(20.0 * h)  # P x the time since the last sample
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_a_refused_dostep_shows_in_the_status_output(seed_spec, seed_fmus, version):
    """Defect: a communication step above h_max (fmuCheck's default 0.02 s) was logged and returned Warning, but
    the status output read 0 at every point. It reads INVALID_INPUT until a step is accepted."""
    q0 = start_configuration(seed_spec)
    s = Slave(seed_fmus[(False, version)], "hmax")
    s.start(reals={"q1": q0[0], "q2": q0[1]})
    assert s.get_int("status")[0] == 0
    assert _do_step(s, 0.0, 0.02) == WARNING
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT
    assert s.get_int("status")[0] & STATUS_INVALID_INPUT  # read again: still the last step's
    assert _do_step(s, 0.02, 1e-3) == OK
    assert s.get_int("status")[0] == 0
    s.free()


def test_a_bad_sample_with_an_invalid_m_f_reports_no_negative_flywheel_energy(seed_spec, c_libraries):
    """Defect: E_flywheel read -1e38 on flagged samples with an invalid m_f."""
    c = _ctl(seed_spec, c_libraries[("seed", "double")])
    q0 = start_configuration(seed_spec)
    assert c.init(q0, np.zeros(2)) == 0
    for m_f in (-1e38, -1.0, 0.0, math.nan):
        c.params.m_f = m_f
        assert c.step(q0, np.zeros(2), 1e-3) & STATUS_INVALID_INPUT
        assert float(c.output.E_flywheel) == 0.0, m_f


REFILL_SCENARIOS = """
robot = "pointmass4"

[scenario.refill_realistic]
description = "5 s, refill with delay and lag"
duration = 5.0
sensing = {{ sigma_q = 1e-5, sigma_dq = 1e-3, delay = 1 }}
actuation = {{ lag = 0.005, sigma_T = 0.05 }}
parameters = {{ energy_refill = {refill} }}
seed = 6
expect = ["no energy growth"]
"""


@pytest.mark.slow
def test_fmu_and_c_backends_agree_on_a_refill_scenario(tmp_path, runtime_build_dir):
    """Defect: --backend fmu and --backend c disagreed with the refill on (pointmass4, refill with delay and lag,
    5 s: energy_added_total 0.0446 J against 0)."""
    path = tmp_path / "refill_scenarios.toml"
    path.write_text(REFILL_SCENARIOS.format(refill=0.02), encoding="utf-8")
    out = {}
    for backend in ("fmu", "c"):
        out[backend] = tmp_path / backend
        assert main(["verify", "--robot", "pointmass4", "--scenarios", str(path), "--backend", backend,
                     "--out", str(out[backend]), "--build-dir", str(runtime_build_dir), "--no-plots", "--quiet"]) == 0
    a, b = (json.loads((Path(out[k]) / "summary.json").read_text())["scenarios"]["refill_realistic"]
            for k in ("fmu", "c"))
    assert b["energy_added_total"] > 0.01
    for key in ("energy_added_total", "tension_min", "tension_max", "energy_final", "energy_max",
                "tracking_error_final"):
        assert a[key] == pytest.approx(b[key], rel=1e-12, abs=1e-12), key


@pytest.mark.parametrize("version", [2, 3])
def test_a_state_saved_after_h_max_was_lowered_is_restored(seed_spec, seed_fmus, version):
    """h_max is tunable: a state whose last step was longer than a later, lower h_max is one the FMU reached
    itself, so it restores (the check is h_max's range, not its current value)."""
    s = Slave(seed_fmus[(False, version)], "hmax_lowered")
    q0 = start_configuration(seed_spec)
    s.start(reals={"q1": q0[0], "q2": q0[1]})
    s.do_step(0.0, 5e-3)
    s.set_real({"h_max": 1e-3})
    blob = _blob(s)
    assert _restore(s, blob) == OK, s.messages
    s.free()
