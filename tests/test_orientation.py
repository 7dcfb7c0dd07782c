"""Orientation error of platforms (runtime/orientation.py): a real angle on traces with known answers, in the
streaming metrics (chunked == whole run, last-revolution RMS), the "tracks the path" verdict and the tolerance."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from test_streaming import CENTER, T_MAX, T_MIN, assert_same, chunks, random_signals

from pvfc.modeling.robot import rotation_xyz
from pvfc.runtime.metrics import compute_metrics
from pvfc.runtime.orientation import (
    Orientation,
    orientation_of,
    rotation_angle_error,
    wrapped_angle_error,
)
from pvfc.runtime.scenario import DEFAULT_TOLERANCES, TOLERANCE_UNITS, default_tolerance, parse_scenarios
from pvfc.runtime.streaming import StreamingMetrics
from pvfc.runtime.verdicts import evaluate

KEYS = ("orientation_error_initial", "orientation_error_final", "orientation_error_rms_last_revolution",
        "orientation_error_max_last_revolution")


def R(angles) -> np.ndarray:
    """The model's own rotation (modeling/robot.py), evaluated numerically."""
    return np.array(rotation_xyz(ca.DM(list(angles))))


def euler_xyz(Rm: np.ndarray) -> np.ndarray:
    """XYZ Euler angles of R = Rx(a) Ry(b) Rz(c) (|b| < pi/2): R02 = sin b, R12 = -sin a cos b, ..."""
    return np.array([math.atan2(-Rm[1, 2], Rm[2, 2]), math.asin(Rm[0, 2]), math.atan2(-Rm[0, 1], Rm[0, 0])])


def rodrigues(axis, angle) -> np.ndarray:
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


# --- the angle itself -------------------------------------------------------------------------------------

def test_planar_error_wraps_around_pi():
    target = math.pi - 0.05
    theta = np.array([target, -math.pi + 0.05, target + 2 * math.pi - 0.1, target - 0.3, target + math.pi])
    assert wrapped_angle_error(theta, target) == pytest.approx([0.0, 0.1, 0.1, 0.3, math.pi], abs=1e-12)


@pytest.mark.parametrize("angle", [1e-7, 0.2, 1.3, 3.0])
def test_spatial_error_is_the_rotation_angle_about_any_axis(angle):
    """R(q) = R_target Rot(u, angle) for an arbitrary axis u: the error is `angle`, to 1e-6 relative even at
    1e-7 rad (where arccos of the trace would lose half its digits) and near pi."""
    target = np.array([0.3, -0.4, 1.1])
    Rq = R(target) @ rodrigues([0.3, -0.8, 0.52], angle)
    q = euler_xyz(Rq)
    assert np.allclose(R(q), Rq, atol=1e-14)  # the extraction is right: q is the pose we built
    assert rotation_angle_error(q[None, :], target)[0] == pytest.approx(angle, rel=1e-6)


def test_spatial_error_of_the_offpath_start():
    """spatial8_offpath's start, tilted 0.2 rad about x and 0.1 about z from a zero target: one rotation of
    |(0.2, 0, 0.1)| only to first order; the exact angle of Rx(0.2) Rz(0.1)."""
    Rq = R([0.2, 0.0, 0.1])
    want = math.acos((np.trace(Rq) - 1) / 2)
    o = Orientation("spatial_platform", (0.0, 0.0, 0.0))
    assert o.error(np.array([[0.3, 0.0, 2.45, 0.2, 0.0, 0.1]]))[0] == pytest.approx(want, rel=1e-12)
    assert want == pytest.approx(0.2235, abs=1e-4)


def test_kinds_without_orientation_have_none():
    assert orientation_of("serial", {}) is None and orientation_of("point_mass", {}) is None
    assert orientation_of("planar_platform", {"theta_target": 0.5}) == Orientation("planar_platform", (0.5,))
    with pytest.raises(ValueError, match="point_mass"):
        Orientation("point_mass", ())
    with pytest.raises(ValueError, match="3 orientation targets"):
        Orientation("spatial_platform", (0.0,))


# --- in the metrics -----------------------------------------------------------------------------------------

def planar_platform_signals(rng, n, h, error):
    """random_signals with the q of a planar platform whose theta is `error(t)` off a target of 3.0 rad."""
    sig = random_signals(rng, n, h, contact=False)
    theta = 3.0 + error(sig["t"])
    sig["q"] = np.column_stack([sig["x"], sig["y"], theta])
    return sig


def test_last_revolution_rms_and_max():
    """One turn every 3 s over 10 s: the last revolution is the last 3 s, where the error is 0.02 rad, 0.05 in
    its last sample; before it the error is 1 rad (and theta wraps past pi), which only the initial value sees."""
    h = 0.01
    rng = np.random.default_rng(1)
    n = 1001
    t = np.arange(n) * h
    err = np.where(t < 6.9, 1.0, 0.02)
    err[-1] = 0.05
    sig = planar_platform_signals(rng, n, h, lambda _t: err)
    m = compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, orientation=Orientation("planar_platform", (3.0,)))
    assert m["completed_revolution"] and m["last_revolution_duration"] == pytest.approx(3.0, abs=2 * h)
    k = int(round(m["last_revolution_duration"] / h)) + 1  # samples of the last revolution
    assert m["orientation_error_initial"] == pytest.approx(1.0)
    assert m["orientation_error_final"] == pytest.approx(0.05)
    assert m["orientation_error_max_last_revolution"] == pytest.approx(0.05)
    assert m["orientation_error_rms_last_revolution"] == pytest.approx(
        math.sqrt(((k - 1) * 0.02 ** 2 + 0.05 ** 2) / k), rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_streamed_in_chunks_equals_the_whole_run(seed):
    rng = np.random.default_rng(seed)
    h, n = 0.05, 2000
    def error(t):
        return 0.3 * np.sin(t) * np.exp(-t / 20) + 0.01 * rng.standard_normal(t.size)

    sig = planar_platform_signals(rng, n, h, error)
    o = Orientation("planar_platform", (3.0,))
    want = compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, window_seconds=4.0, orientation=o)
    sm = StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0, tail_seconds=60.0, window_seconds=4.0, orientation=o)
    for c in chunks(sig, rng, 97):
        sm.update(c)
    assert_same(sm.result(), want)
    assert all(k in want for k in KEYS)


def test_no_orientation_keys_without_an_orientation():
    sig = random_signals(np.random.default_rng(3), 500, 0.05)
    assert not any(k.startswith("orientation") for k in compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0))


def test_a_platform_needs_q():
    sig = random_signals(np.random.default_rng(3), 50, 0.05)
    sm = StreamingMetrics(0.05, T_MIN, T_MAX, CENTER, 1.0, orientation=Orientation("planar_platform", (0.0,)))
    with pytest.raises(KeyError, match="q"):
        sm.update(sig)


def test_a_diverged_pose_is_nan_not_zero():
    rng = np.random.default_rng(4)
    sig = planar_platform_signals(rng, 400, 0.05, lambda t: 0.0 * t)
    sig["q"][300:] = np.nan
    m = compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, orientation=Orientation("planar_platform", (3.0,)))
    assert math.isnan(m["orientation_error_final"]) and math.isnan(m["orientation_error_rms_last_revolution"])


# --- the verdict and the tolerance -------------------------------------------------------------------------

def tracking(**extra):
    return {"completed_revolution": True, "tracking_error_final": 1e-5, "tracking_error_rms_last_revolution": 1e-5,
            **extra}


def tracks(metrics, orientation_tol=0.01):
    tol = {"tracking": 1e-3, "orientation": orientation_tol}.__getitem__
    return evaluate(("tracks the path",), metrics, tol)[0]


def test_tracks_needs_the_orientation_too():
    fine = tracking(orientation_error_final=1e-4, orientation_error_rms_last_revolution=2e-4)
    off = tracking(orientation_error_final=0.05, orientation_error_rms_last_revolution=0.04)
    off_rms = tracking(orientation_error_final=1e-4, orientation_error_rms_last_revolution=0.02)
    assert tracks(fine)["ok"]
    assert not tracks(off)["ok"] and not tracks(off_rms)["ok"]
    assert tracks(off, orientation_tol=0.1)["ok"]
    detail = tracks(off)["detail"]
    assert "1e-05 m" in detail and "final orientation error 0.05 rad" in detail and "0.04 rad" in detail
    assert not tracks(tracking(orientation_error_final=None, orientation_error_rms_last_revolution=None))["ok"]


def test_tracks_of_a_robot_without_orientation_is_position_only():
    row = tracks(tracking())
    assert row["ok"] and "orientation" not in row["detail"]


def test_orientation_tolerance_is_in_rad_and_not_scaled(seed_spec):
    assert TOLERANCE_UNITS["orientation"] == "rad" and DEFAULT_TOLERANCES["orientation"] == 0.01
    assert default_tolerance("orientation", {"Ebar": 100.0, "radius": 5.0}) == 0.01
    data = {"robot": "seed", "scenario": {"own": {"duration": 0.1, "tolerances": {"orientation": 0.05},
                                                  "expect": ["tracks the path"]}}}
    sc = parse_scenarios(data, seed_spec, "t.toml").select(["own"])[0]
    assert sc.tolerance("orientation", {"Ebar": 1.0}) == 0.05
