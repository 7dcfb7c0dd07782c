"""Streaming metrics (runtime/streaming.py): chunked feeding gives compute_metrics's answer, the new energy
keys on traces with known answers, and memory bounded by the tail whatever the run length."""
from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from pvfc.runtime.metrics import compute_metrics
from pvfc.runtime.streaming import StreamingMetrics, TailBuffer

CENTER = (0.8, 0.8)
T_MIN, T_MAX = np.zeros(3), np.full(3, 5.0)
SUM_KEYS = {"energy_removed_total"}  # sums: equal to 1e-12 relative; everything else exactly
NEW_KEYS = ("energy_window_first_max", "energy_window_last_max", "energy_growth", "first_contact_time",
            "energy_rise_after_contact", "energy_rise_after_contact_time", "energy_removed_total",
            "energy_removed_max", "energy_excess_samples")


def random_signals(rng, n, h, period=3.0, diverge_at=None, contact=True, removed=True):
    """A noisy circular path (one turn per `period` s), random-walk energies, tensions and gamma that
    sometimes leave their boxes, wall contact after a random sample, random status bits."""
    t = np.arange(n) * h
    phi = -2.0 * np.pi * t / period
    r = 0.5 + 0.01 * rng.standard_normal(n)
    sig = {
        "t": t, "x": CENTER[0] + r * np.cos(phi), "y": CENTER[1] + r * np.sin(phi),
        "path_distance": r - 0.5, "alignment": rng.uniform(-1.0, 1.0, n),
        "T": rng.uniform(-0.2, 5.2, (n, 3)),
        "E_stored": 1.0 + np.cumsum(0.01 * rng.standard_normal(n)),
        "E_aug": 1.0 + np.cumsum(1e-4 * rng.standard_normal(n)),
        "E_wall": np.zeros(n),
        "gamma": rng.uniform(0.0, 3.0, n), "gamma_min": rng.uniform(0.0, 0.5, n),
        "gamma_max": rng.uniform(2.0, 3.0, n),
        "gamma_paper": rng.uniform(0.0, 3.0, (n, 2)), "gamma_ball": rng.uniform(0.0, 3.0, (n, 2)),
        "status": rng.integers(0, 128, n),
    }
    sig["alignment"][rng.random(n) < 0.1] = np.nan  # at rest
    sig["T"][rng.random(n) < 0.01, 1] = np.nan
    if contact:
        k = int(rng.integers(1, n))
        sig["E_wall"][k:] = np.maximum(rng.standard_normal(n - k), 0.0)
        sig["E_wall"][k] = 0.1
    if removed:
        sig["E_removed"] = np.where(rng.random(n) < 0.2, rng.exponential(1e-3, n), 0.0)
    if diverge_at is not None:
        for key in ("x", "y", "path_distance", "E_stored", "T", "gamma", "alignment"):
            sig[key] = sig[key].copy()
            sig[key][diverge_at:] = np.nan
    return sig


def chunks(sig, rng, max_len):
    n = len(sig["t"])
    i = 0
    while i < n:
        j = min(n, i + int(rng.integers(1, max_len + 1)))
        yield {k: v[i:j] for k, v in sig.items()}
        i = j


def assert_same(got, want):
    assert list(got) == list(want)
    for key, w in want.items():
        g = got[key]
        if key in SUM_KEYS:
            assert g == pytest.approx(w, rel=1e-12, abs=0.0), key
        elif isinstance(w, float) and math.isnan(w):
            assert isinstance(g, float) and math.isnan(g), (key, g)
        else:
            assert g == w and type(g) is type(w), (key, g, w)


def naive_new_keys(sig, window):
    """The new keys, sample by sample (an independent oracle for compute_metrics)."""
    t, E, wall = sig["t"], sig["E_stored"], sig["E_wall"]
    def nan_max(values):  # a NaN energy makes the max NaN, like energy_max
        values = list(values)
        return math.nan if any(math.isnan(v) for v in values) else max(values)
    first = nan_max(e for tk, e in zip(t, E) if tk < t[0] + window)
    last = nan_max(e for tk, e in zip(t, E) if tk > t[-1] - window)
    contact, rise, rise_t, lo = math.nan, 0.0, math.nan, math.inf
    for k in range(len(t)):
        if math.isnan(contact) and wall[k] > 0:
            contact = t[k]
        if math.isnan(contact):
            continue
        if not math.isfinite(E[k]):
            rise, rise_t = math.nan, t[k]
            break
        lo = min(lo, E[k])
        if math.isnan(rise_t) or E[k] - lo > rise:
            rise, rise_t = E[k] - lo, t[k]
    removed = sig.get("E_removed", np.zeros(len(t)))
    return {"energy_window_first_max": first, "energy_window_last_max": last, "energy_growth": last - first,
            "first_contact_time": contact, "energy_rise_after_contact": rise,
            "energy_rise_after_contact_time": rise_t, "energy_removed_total": math.fsum(removed),
            "energy_removed_max": float(max(removed)),
            "energy_excess_samples": int(sum(1 for s in sig["status"] if int(s) & 64))}


# --- chunked == whole run ---------------------------------------------------------------------------

VARIANTS = ("plain", "diverged", "no_contact", "no_removed", "long_window")


@pytest.mark.parametrize("seed, variant", [(s, v) for s in range(3) for v in VARIANTS])
def test_random_chunks_give_compute_metrics(seed, variant):
    rng = np.random.default_rng([seed, VARIANTS.index(variant)])
    n, h = int(rng.integers(1500, 3000)), 0.01
    sig = random_signals(rng, n, h, diverge_at=int(rng.integers(n // 2, n)) if variant == "diverged" else None,
                         contact=variant != "no_contact", removed=variant != "no_removed")
    window = 60.0 if variant == "long_window" else 4.0   # 60 s > run: the two windows overlap
    want = compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, window_seconds=window)
    for max_len in (1 if n < 2000 else 7, 97, 5000):
        sm = StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0, tail_seconds=60.0, window_seconds=window)
        for c in chunks(sig, rng, max_len):
            sm.update(c)
        assert_same(sm.result(), want)
    # compute_metrics itself against a sample-by-sample oracle of the new keys
    for key, value in naive_new_keys(sig, window).items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(want[key]), key
        else:
            assert want[key] == pytest.approx(value, rel=1e-12, abs=0.0), key
    # a diverged run: no revolution, and E_stored is NaN after the contact
    assert want["completed_revolution"] == (variant != "diverged")
    assert math.isnan(want["energy_rise_after_contact"]) == (variant == "diverged")
    assert math.isnan(want["first_contact_time"]) == (variant == "no_contact")


def test_tail_buffer_holds_the_last_samples_in_order():
    rng = np.random.default_rng(7)
    for cap in (1, 5, 64):
        buf = TailBuffer(("a", "b"), cap)
        a = np.arange(1000.0)
        i = 0
        while i < a.size:
            j = min(a.size, i + int(rng.integers(1, 2 * cap + 3)))
            buf.append({"a": a[i:j], "b": -a[i:j]})
            i = j
            held = buf.arrays()
            assert np.array_equal(held["a"], a[max(0, j - cap):j]) and np.array_equal(held["b"], -held["a"])
            assert buf.nbytes <= 2 * cap * 8


# --- long runs: bounded memory, exact whole-run metrics ------------------------------------------------

def test_long_run_memory_is_bounded_by_the_tail_and_metrics_stay_exact():
    rng = np.random.default_rng(42)
    h, n = 0.01, 100_000                           # 1000 s, 100 tails of 10 s
    sig = random_signals(rng, n, h, period=3.0)    # the last revolution (3 s) fits in the tail
    sig["E_stored"][n // 3] += 5.0                 # whole-run extremes far before the tail
    sig["T"][n // 4, 0] = 7.0
    sm = StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0, tail_seconds=10.0, window_seconds=4.0)
    assert sm.tail_capacity == 1001
    feed = list(chunks(sig, rng, 3000))            # chunks longer than the tail too
    half = len(feed) // 2
    tracemalloc.start()
    try:
        for c in feed[:half]:
            sm.update({k: v.copy() for k, v in c.items()})   # fresh arrays, as a simulator hands them over
        mid_bytes, mid_traced = sm.tail.nbytes, tracemalloc.get_traced_memory()[0]
        for c in feed[half:]:
            sm.update({k: v.copy() for k, v in c.items()})
        end_traced = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert sm.tail.nbytes == mid_bytes == 6 * 1001 * 8
    # feeding another 500 s kept nothing per sample (whole-run arrays would be ~2.4 MB here)
    assert end_traced - mid_traced < 50_000
    assert_same(sm.result(), compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, window_seconds=4.0))


def test_tail_metrics_are_over_the_tail_and_a_diverged_position_before_it_still_counts():
    rng = np.random.default_rng(3)
    h, n = 0.01, 20_000
    sig = random_signals(rng, n, h, period=50.0)   # one turn takes 50 s: longer than the 10 s tail
    sm = StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0, tail_seconds=10.0, window_seconds=4.0)
    for c in chunks(sig, rng, 800):
        sm.update(c)
    m = sm.result()
    assert not m["completed_revolution"]           # no full turn within the tail ...
    assert compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0)["completed_revolution"]  # ... though the run has one
    assert m["last_revolution_duration"] == pytest.approx(10.0)   # "all samples" = the whole tail
    tail_d = np.abs(sig["path_distance"][-1001:])
    assert m["tracking_error_rms_last_revolution"] == float(np.sqrt(np.mean(tail_d ** 2)))

    sig["x"] = sig["x"].copy()
    sig["x"][100:103] = np.nan                     # diverged for a moment, long before the tail
    sm = StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0, tail_seconds=60.0, window_seconds=4.0)
    for c in chunks(sig, rng, 800):
        sm.update(c)
    assert not sm.result()["completed_revolution"]


# --- the new keys on traces with known answers --------------------------------------------------------

def flat_signals(t, E, E_wall=None, **extra):
    n = t.size
    sig = {"t": t, "E_stored": E, "E_aug": np.ones(n), "E_wall": np.zeros(n) if E_wall is None else E_wall,
           "x": np.full(n, 1.0), "y": np.full(n, 0.8), "path_distance": np.zeros(n), "alignment": np.ones(n),
           "T": np.full((n, 3), 2.0), "gamma": np.ones(n), "gamma_min": np.zeros(n), "gamma_max": np.full(n, 2.0),
           "gamma_paper": np.zeros((n, 2)), "gamma_ball": np.zeros((n, 2)), "status": np.zeros(n, dtype=np.int32)}
    sig.update(extra)
    return sig


def streamed(sig, h, chunk=7, **kw):
    sm = StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0, **kw)
    n = sig["t"].size
    for i in range(0, n, chunk):
        sm.update({k: v[i:i + chunk] for k, v in sig.items()})
    return sm.result()


def test_energy_rise_after_the_first_wall_contact():
    h = 0.125
    t = np.arange(0.0, 20.0 + h / 2, h)
    # before contact: a dip to 0.1 (not counted); from the contact at 5 s: 1.0 -> 0.8 -> 1.3 (rise 0.5 at 9 s),
    # then 0.2 -> 0.6 (rise 0.4); the wall releases at 12 s (still after the first contact)
    E = np.interp(t, [0, 2, 5, 7, 9, 14, 17, 20], [2.0, 0.1, 1.0, 0.8, 1.3, 0.2, 0.6, 0.5])
    wall = np.where((t >= 5.0) & (t < 12.0), 0.01, 0.0)
    sig = flat_signals(t, E, wall)
    for m in (compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0), streamed(sig, h)):
        assert m["first_contact_time"] == 5.0
        assert m["energy_rise_after_contact"] == pytest.approx(0.5, abs=1e-12)
        assert m["energy_rise_after_contact_time"] == 9.0
        assert m["passivity_margin"] == 0.0        # never above its initial 2.0

    none = compute_metrics(flat_signals(t, E), T_MIN, T_MAX, CENTER, 1.0)
    assert math.isnan(none["first_contact_time"]) and none["energy_rise_after_contact"] == 0.0
    assert math.isnan(none["energy_rise_after_contact_time"])

    E_nan = E.copy()
    E_nan[100] = np.nan                            # diverged at 12.5 s, after the contact
    for m in (compute_metrics(flat_signals(t, E_nan, wall), T_MIN, T_MAX, CENTER, 1.0),
              streamed(flat_signals(t, E_nan, wall), h)):
        assert math.isnan(m["energy_rise_after_contact"]) and m["energy_rise_after_contact_time"] == 12.5


def test_energy_max_in_the_first_and_last_windows():
    h = 0.125
    t = np.arange(0.0, 100.0 + h / 2, h)          # t0 = 0, t_end = 100
    E = np.ones(t.size)
    E[t == 4.0] = 3.0                             # first window max
    E[t == 10.0] = 50.0                           # t = t0 + window: outside the first window (t < 10)
    E[t == 50.0] = 100.0                          # in neither window
    E[t == 90.0] = 60.0                           # t = t_end - window: outside the last window (t > 90)
    E[t == 95.0] = 7.0                            # last window max
    sig = flat_signals(t, E)
    for m in (compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, window_seconds=10.0),
              streamed(sig, h, chunk=13, tail_seconds=20.0, window_seconds=10.0)):
        assert (m["energy_window_first_max"], m["energy_window_last_max"], m["energy_growth"]) == (3.0, 7.0, 4.0)
        assert m["energy_max"] == 100.0

    # shorter than two windows: [0, 10) and (5, 15] overlap; a peak at 7 s is in both
    short = flat_signals(t[t <= 15.0], np.where(t[t <= 15.0] == 7.0, 2.0, 1.0))
    m = streamed(short, h, window_seconds=10.0, tail_seconds=10.0)
    assert (m["energy_window_first_max"], m["energy_window_last_max"], m["energy_growth"]) == (2.0, 2.0, 0.0)
    m = compute_metrics(short, T_MIN, T_MAX, CENTER, 1.0)  # 60 s windows over 15 s: both the whole run
    assert m["energy_window_first_max"] == m["energy_window_last_max"] == 2.0


def test_energy_guard_removal_and_status_bit():
    t = np.arange(6) * 0.5
    removed = np.array([0.0, 0.25, 0.0, 1.5, 0.125, 0.0])
    status = np.array([0, 64, 64 | 1, 1, 64 | 16, 128])
    sig = flat_signals(t, np.ones(6), E_removed=removed, status=status)
    for m in (compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0), streamed(sig, 0.5, chunk=4)):
        assert (m["energy_removed_total"], m["energy_removed_max"]) == (1.875, 1.5)
        assert m["energy_excess_samples"] == 3 and m["gamma_saturated_samples"] == 2 and m["bad_samples"] == 1
    m = compute_metrics(flat_signals(t, np.ones(6)), T_MIN, T_MAX, CENTER, 1.0)  # no E_removed: zeros
    assert (m["energy_removed_total"], m["energy_removed_max"], m["energy_excess_samples"]) == (0.0, 0.0, 0)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        StreamingMetrics(0.01, T_MIN, T_MAX, CENTER, 1.0, tail_seconds=10.0, window_seconds=20.0)
    with pytest.raises(ValueError):
        StreamingMetrics(0.0, T_MIN, T_MAX, CENTER, 1.0)
    sm = StreamingMetrics(0.5, T_MIN, T_MAX, CENTER, 1.0)
    with pytest.raises(ValueError):
        sm.result()                                # nothing fed
    sig = flat_signals(np.arange(4) * 0.5, np.ones(4))
    with pytest.raises(KeyError):
        sm.update({k: v for k, v in sig.items() if k != "E_wall"})
    with pytest.raises(ValueError):
        sm.update({**sig, "gamma": np.ones(3)})
    with pytest.raises(ValueError):
        sm.update({k: v[:0] for k, v in sig.items()})
