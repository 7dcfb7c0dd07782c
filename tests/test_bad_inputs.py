"""Every status flag, through the generated C: never NaN, never an out-of-box tension on bad samples."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pvfc.codegen.cbuild import CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.modeling.spec import Cable
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import (
    STATUS_EBAR_TOO_SMALL,
    STATUS_GAMMA_SATURATED,
    STATUS_INVALID_INPUT,
    STATUS_LIMITS_VIOLATED,
    STATUS_SINGULAR,
    STATUS_TENSION_CLIPPED,
)


@pytest.fixture()
def ctl(seed_spec, c_libraries):
    c = CController(seed_spec, c_libraries[("seed", "double")])
    q = start_configuration(seed_spec)
    assert c.init(q, np.zeros(2)) == 0
    assert c.step(q, np.zeros(2), 1e-3) == 0
    return c


def _in_box(c, spec):
    T = c.T
    return bool(np.all(np.isfinite(T)) and np.all(T >= np.array(spec.T_min)) and np.all(T <= np.array(spec.T_max)))


def _all_finite(c):
    o = c.output
    values = [*o.T[:], *o.tau[:], o.gamma, o.gamma_min, o.gamma_max, *o.gamma_paper[:], *o.gamma_ball[:],
              o.E_aug, o.E_field, *c.state.qf[:]]
    return bool(np.all(np.isfinite(values)))


@pytest.mark.parametrize("where,value", [("q", np.nan), ("q", np.inf), ("dq", np.nan), ("dq", -np.inf)])
def test_nan_and_inf_inputs_hold_the_last_valid_tension(ctl, seed_spec, where, value):
    q = start_configuration(seed_spec)
    last = ctl.T.copy()
    qf_before = ctl.qf.copy()
    bad_q, bad_dq = q.copy(), np.zeros(2)
    (bad_q if where == "q" else bad_dq)[1] = value
    status = ctl.step(bad_q, bad_dq, 1e-3)
    assert status == STATUS_INVALID_INPUT
    assert _all_finite(ctl) and _in_box(ctl, seed_spec)
    if where == "q":
        np.testing.assert_array_equal(ctl.T, last)  # A is unusable: the last valid tension
    else:
        # A is known: T0 projected onto the null space of A, i.e. zero joint torque
        np.testing.assert_allclose(ctl.output.tau[:], 0.0, atol=1e-12)
    np.testing.assert_array_equal(ctl.qf, qf_before)  # the flywheel is held
    assert ctl.output.gamma_min > ctl.output.gamma_max  # no interval on a bad sample
    assert ctl.step(q, np.zeros(2), 1e-3) == 0  # and the next good sample recovers


@pytest.mark.parametrize("field,value", [("Ebar", np.nan), ("m_f", 0.0), ("m_f", -1.0), ("sigma", 0.0),
                                         ("radius", -0.5), ("gamma_nominal", np.inf)])
def test_bad_parameters_are_invalid_input(ctl, seed_spec, field, value):
    setattr(ctl.params, field, value)
    status = ctl.step(start_configuration(seed_spec), np.zeros(2), 1e-3)
    assert status & STATUS_INVALID_INPUT
    assert _all_finite(ctl) and _in_box(ctl, seed_spec)
    # q and the limits are fine, so A is usable: zero joint torque rather than the last tension
    np.testing.assert_allclose(ctl.output.tau[:], 0.0, atol=1e-12)


def test_inverted_limits_and_negative_period_are_invalid(ctl, seed_spec):
    q = start_configuration(seed_spec)
    ctl.params.T_max[2] = -1.0
    assert ctl.step(q, np.zeros(2), 1e-3) & STATUS_INVALID_INPUT
    assert _all_finite(ctl)
    ctl.params.T_max[2] = 5.0
    assert ctl.step(q, np.zeros(2), -1e-3) & STATUS_INVALID_INPUT
    assert _all_finite(ctl) and _in_box(ctl, seed_spec)


def test_nan_flywheel_state_is_repaired(ctl, seed_spec):
    ctl.state.qf[0] = float("nan")
    assert ctl.step(start_configuration(seed_spec), np.zeros(2), 1e-3) == STATUS_INVALID_INPUT
    assert _all_finite(ctl) and _in_box(ctl, seed_spec)


def test_kinematic_singularity_is_flagged(ctl, seed_spec):
    # arm stretched (q2 = 0): J is singular, the field cannot be mapped to joint space
    status = ctl.step(np.array([0.7, 0.0]), np.zeros(2), 1e-3)
    assert status == STATUS_SINGULAR
    assert _all_finite(ctl) and _in_box(ctl, seed_spec)
    # A itself has full rank there: the safe tension is the zero-torque one
    np.testing.assert_allclose(ctl.output.tau[:], 0.0, atol=1e-12)


def test_rank_deficient_structure_matrix_is_flagged(tmp_path, seed_spec):
    # every cable on joint 1 (attach = 0): lengths do not depend on q, A = 0
    cables = tuple(Cable(anchor=c.anchor, link=1, attach=0.0) for c in seed_spec.cables)
    spec = replace(seed_spec, name="flat", cables=cables)
    write_files(render_controller(spec), tmp_path)
    c = CController(spec, build_shared(spec, tmp_path, tmp_path / "lib.so"))
    q = start_configuration(spec)
    c.init(q, np.zeros(2))
    status = c.step(q, np.array([0.1, 0.1]), 1e-3)
    assert status == STATUS_SINGULAR
    np.testing.assert_allclose(c.T, 2.5)  # nothing valid yet: the middle of the box
    assert _all_finite(c)


def test_ebar_too_small_holds_zero_torque_tension(ctl, seed_spec):
    ctl.params.Ebar = 0.2  # below the field energy at the start (0.53 J)
    status = ctl.step(start_configuration(seed_spec), np.zeros(2), 1e-3)
    assert status == STATUS_EBAR_TOO_SMALL
    assert _all_finite(ctl) and _in_box(ctl, seed_spec)
    np.testing.assert_allclose(ctl.output.tau[:], 0.0, atol=1e-12)
    assert ctl.output.E_field > 0.2


def test_init_never_leaves_a_non_finite_flywheel(ctl, seed_spec):
    # sqrt(2 (Ebar - KE) / (m_f k)) overflows for a denormal m_f: an invalid input, flywheel at rest
    ctl.params.m_f = 1e-320
    assert ctl.init(start_configuration(seed_spec), np.zeros(2)) == STATUS_INVALID_INPUT
    np.testing.assert_array_equal(ctl.qf, 0.0)


def test_init_reports_ebar_too_small_and_invalid(ctl, seed_spec):
    q = start_configuration(seed_spec)
    assert ctl.init(q, np.array([5.0, 5.0])) == STATUS_EBAR_TOO_SMALL
    np.testing.assert_array_equal(ctl.qf, 0.0)
    assert ctl.init(q, np.array([np.nan, 0.0])) == STATUS_INVALID_INPUT
    np.testing.assert_array_equal(ctl.qf, 0.0)


def test_fixed_gamma5_delivers_unclipped_and_flags_it(ctl, seed_spec):
    ctl.params.gamma_nominal = 5.0
    status = ctl.step(start_configuration(seed_spec), np.zeros(2), 1e-3)
    assert status == STATUS_LIMITS_VIOLATED
    assert not _in_box(ctl, seed_spec)
    assert not ctl.output.gamma_min <= 5.0 <= ctl.output.gamma_max


def test_adaptive_gamma5_saturates_inside_the_box(ctl, seed_spec):
    ctl.params.gamma_nominal = 5.0
    ctl.params.gamma_mode = 1
    status = ctl.step(start_configuration(seed_spec), np.zeros(2), 1e-3)
    assert status == STATUS_GAMMA_SATURATED
    assert _in_box(ctl, seed_spec)
    assert ctl.output.gamma == pytest.approx(ctl.output.gamma_max)


def test_adaptive_clips_when_no_gamma_fits(ctl, seed_spec):
    ctl.params.gamma_mode = 1
    q = start_configuration(seed_spec)
    dq = np.array([4.0, -4.0])
    ctl.params.Ebar = 50.0
    ctl.init(q, dq)
    status = ctl.step(q, dq, 1e-3)
    assert ctl.output.gamma_min > ctl.output.gamma_max
    assert status == STATUS_GAMMA_SATURATED | STATUS_TENSION_CLIPPED
    assert _in_box(ctl, seed_spec) and _all_finite(ctl)
