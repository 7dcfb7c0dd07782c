"""Scalar metrics of one run computed chunk by chunk, in memory bounded by a tail buffer.

This is the one implementation of the run metrics: runtime/metrics.py's `compute_metrics` feeds the
whole run to `StreamingMetrics` as one chunk with a tail covering the whole run.

Whole-run metrics (exact whatever the run length): tension, gamma and energy min/max, the time of the
extreme, counts, first violation time, values at sample 0, final values, the passivity margin, the
first energy window, the wall-contact energy rise and the energy-guard totals. They are running
reductions over the chunks (NaN-propagating like numpy's min/max/argmax on the whole arrays).

Tail metrics: the last revolution (tracking error RMS/max, its duration, completed_revolution), the
alignment mean/min over it and, for a platform, its orientation error RMS/max over it are computed on the tail
buffer, i.e. the last `tail_seconds` of t, x, y, path_distance, alignment, E_stored (and the orientation
error) (ceil(tail_seconds / h) + 1 samples, and never more than
TAIL_MAX_SAMPLES: 120 s at 10 kHz, 58 MB; a faster loop's tail covers 120 s x 1e-4 / h),
NOT on the whole run when the run is longer than the tail. The last energy window (its max of E_stored)
is computed on the tail when the tail covers it, else on maxima of blocks of consecutive samples
(LastWindowMax, at most WINDOW_BLOCKS blocks): then its start is rounded down to a block boundary, so it
may take in up to one block (window / WINDOW_BLOCKS) more, never less. They equal the whole-run values whenever
the last revolution fits in the tail; when the path never completes a revolution within the tail, the
"all samples" fallback of `last_revolution` means all samples of the tail. A non-finite position
anywhere in the run (also before the tail) still means "no revolution" (a diverged run).
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

import numpy as np

from pvfc.modeling.variables import (
    BAD_SAMPLE_MASK,
    CLIP_TOL,
    CLIP_TOL_REL,
    STATUS_ENERGY_EXCESS,
    STATUS_GAMMA_SATURATED,
    STATUS_TENSION_CLIPPED,
)

from .orientation import Orientation

# Tension excess (N) that counts as outside the limits rather than round-off: the controller's own
# per-cable tolerance, min(CLIP_TOL, CLIP_TOL_REL x (T_max_i - T_min_i)) (status bit 32).
LIMIT_TOL = CLIP_TOL

# Chunk keys; E_removed is optional (absent means zeros).
REQUIRED_KEYS = ("t", "T", "E_stored", "E_aug", "E_wall", "x", "y", "path_distance", "alignment", "gamma",
                 "gamma_min", "gamma_max", "gamma_paper", "gamma_ball", "status")
TAIL_KEYS = ("t", "x", "y", "path_distance", "alignment", "E_stored")
# A platform's tail also holds its orientation error (from the chunk's q).
ORIENTATION_TAIL_KEY = "orientation_error"
# Bound of the tail buffer, whatever the period: 120 s at 10 kHz (6 doubles a sample, 7 for a platform: 58 MB,
# 67 MB).
TAIL_MAX_SAMPLES = 1_200_001
# Blocks the last energy window is kept in when the tail does not cover it.
WINDOW_BLOCKS = 16384


def _max(run, value):
    """Running max, NaN-propagating like ndarray.max() on the concatenation (run None = nothing yet)."""
    return value if run is None else np.maximum(run, value)


def _min(run, value):
    return value if run is None else np.minimum(run, value)


# --- batch functions on the tail (or on a whole run) -----------------------------------------------

def last_revolution(x: np.ndarray, y: np.ndarray, center: tuple[float, float]) -> tuple[np.ndarray, bool]:
    """Mask of the samples within the last full turn around `center` (all samples, False, if the path
    never completes one, or if any position is not finite: a diverged run has no revolution to measure).

    The angle travelled back from the last sample is np.unwrap's, written as the angle difference plus a
    whole number of turns counted from the end, so it depends only on the samples from there on: a tail
    gives bit for bit the whole run's answer."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return np.ones(x.size, dtype=bool), False
    phi = np.arctan2(y - center[1], x - center[0])
    dd = np.diff(phi)
    wrapped = np.mod(dd + math.pi, 2.0 * math.pi) - math.pi   # as np.unwrap
    wrapped[(wrapped == -math.pi) & (dd > 0)] = math.pi
    turns = np.where(np.abs(dd) < math.pi, 0, np.rint((wrapped - dd) / (2.0 * math.pi))).astype(np.int64)
    turns_to_end = np.zeros(x.size, dtype=np.int64)
    turns_to_end[:-1] = np.cumsum(turns[::-1])[::-1]         # integers: exact
    travel = np.abs((phi - phi[-1]) - 2.0 * math.pi * turns_to_end)
    if travel.max() < 2.0 * math.pi:
        return np.ones(x.size, dtype=bool), False
    start = np.nonzero(travel >= 2.0 * math.pi)[0][-1]
    mask = np.zeros(x.size, dtype=bool)
    mask[start:] = True
    return mask, True


def revolution_tracking(t: np.ndarray, d: np.ndarray, mask: np.ndarray, full: bool,
                        d_initial: float) -> dict[str, float]:
    """Tracking metrics from |path distance| `d` and the last-revolution `mask` (d_initial: |d| at sample 0)."""
    return {
        "tracking_error_final": float(d[-1]), "tracking_error_initial": float(d_initial),
        "tracking_error_rms_last_revolution": float(np.sqrt(np.mean(d[mask] ** 2))),
        "tracking_error_max_last_revolution": float(d[mask].max()),
        "last_revolution_duration": float(t[mask][-1] - t[mask][0]),
        "completed_revolution": bool(full),
    }


def alignment_metrics(cos: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """cos of the angle between q' and V: final, mean and min over `mask` (NaN where q' or V vanish)."""
    sel = cos[mask]
    sel = sel[np.isfinite(sel)]
    return {
        "alignment_final": float(cos[-1]) if np.isfinite(cos[-1]) else math.nan,
        "alignment_mean_last_revolution": float(sel.mean()) if sel.size else math.nan,
        "alignment_min_last_revolution": float(sel.min()) if sel.size else math.nan,
    }


def orientation_metrics(err: np.ndarray, mask: np.ndarray, err_initial: float) -> dict[str, float]:
    """Orientation error [rad] at sample 0 and at the end, its RMS and max over `mask` (the last revolution,
    the samples tracking uses). NaN-propagating: a diverged run's NaN pose gives NaN (null in summary.json)."""
    sel = err[mask]
    return {
        "orientation_error_initial": float(err_initial), "orientation_error_final": float(err[-1]),
        "orientation_error_rms_last_revolution": float(np.sqrt(np.mean(sel ** 2))),
        "orientation_error_max_last_revolution": float(sel.max()),
    }


# --- running reductions over the whole run -------------------------------------------------------

class TensionStats:
    """Tension min/max, samples with any cable outside [T_min - tol, T_max + tol] (NaN counts as
    outside), the first such time, the excess at sample 0 and at its max, and the largest change of a cable's
    tension between consecutive samples (how smooth the distribution is)."""

    def __init__(self, T_min, T_max, tol: float = LIMIT_TOL):
        self.lo, self.hi = np.asarray(T_min, dtype=float)[None, :], np.asarray(T_max, dtype=float)[None, :]
        self.tol = np.minimum(tol, CLIP_TOL_REL * (self.hi - self.lo))  # per cable, as the controller's
        self.min = self.max = self.excess_max = None
        self.excess0 = self.outside0 = None
        self.violations, self.first_violation = 0, math.nan
        self.last: np.ndarray | None = None
        self.step_max = 0.0

    def update(self, t: np.ndarray, T: np.ndarray) -> None:
        rows = T if self.last is None else np.vstack([self.last, T])
        steps = np.abs(np.diff(rows, axis=0))
        steps = steps[np.isfinite(steps)]  # a diverged run's NaN tensions have no step
        if steps.size:
            self.step_max = max(self.step_max, float(steps.max()))
        self.last = T[-1:].copy()
        over = np.maximum(self.lo - T, T - self.hi)
        excess = over.max(axis=1)
        outside = ~np.all(over <= self.tol, axis=1)  # a NaN tension (diverged run) counts as outside
        if self.excess0 is None:
            self.excess0, self.outside0 = excess[0], bool(outside[0])
        self.min, self.max = _min(self.min, T.min()), _max(self.max, T.max())
        self.excess_max = _max(self.excess_max, excess.max())
        n_out = int(outside.sum())
        if n_out and math.isnan(self.first_violation):
            self.first_violation = float(t[np.argmax(outside)])
        self.violations += n_out

    def result(self) -> dict[str, float]:
        return {
            "tension_min": float(self.min), "tension_max": float(self.max),
            "tension_violations": self.violations,
            "tension_violates_at_start": self.outside0,
            "tension_excess_at_start": float(max(self.excess0, 0.0)),
            "tension_excess_max": float(max(self.excess_max, 0.0)),
            "tension_first_violation_time": self.first_violation,
            "tension_step_max": self.step_max,
        }


class EnergyStats:
    """Stored energy at sample 0, min/max/final, and the passivity margin = largest rise of E above its
    initial value (0 if it never rises) with its time (the first sample reaching it; the first NaN wins)."""

    def __init__(self):
        self.E0 = self.final = self.min = self.max = None
        self.rise = self.rise_time = None

    def update(self, t: np.ndarray, E: np.ndarray) -> None:
        if self.E0 is None:
            self.E0 = E[0]
        rise = E - self.E0
        k = int(np.argmax(rise))
        if self.rise is None or (not np.isnan(self.rise) and (np.isnan(rise[k]) or rise[k] > self.rise)):
            self.rise, self.rise_time = rise[k], t[k]
        self.min, self.max, self.final = _min(self.min, E.min()), _max(self.max, E.max()), E[-1]

    def result(self) -> dict[str, float]:
        return {
            "energy_initial": float(self.E0), "energy_max": float(self.max), "energy_final": float(self.final),
            "energy_min": float(self.min),
            "passivity_margin": float(max(self.rise, 0.0)), "passivity_margin_time": float(self.rise_time),
        }


class BitCounts:
    """Number of samples with each named status bit (mask) set."""

    def __init__(self, bits: Mapping[str, int]):
        self.bits, self.counts = dict(bits), dict.fromkeys(bits, 0)

    def update(self, status: np.ndarray) -> None:
        status = status.astype(np.int64)
        for name, bit in self.bits.items():
            self.counts[name] += int(((status & bit) != 0).sum())

    def result(self) -> dict[str, int]:
        return dict(self.counts)


class GammaStats:
    """gamma used min/max, the box [gamma_min, gamma_max] / paper / ball intervals at sample 0, the
    tightest box bounds, samples outside the box (1e-12 slack) and the status-bit counts."""

    def __init__(self, gamma_nominal: float):
        self.gamma_nominal = float(gamma_nominal)
        self.min = self.max = self.lo_max = self.hi_min = None
        self.initial: dict | None = None
        self.outside = 0
        self.bits = BitCounts({"gamma_saturated_samples": STATUS_GAMMA_SATURATED,
                               "tension_clipped_samples": STATUS_TENSION_CLIPPED, "bad_samples": BAD_SAMPLE_MASK})

    def update(self, gamma, lo, hi, paper, ball, status) -> None:
        if self.initial is None:
            self.initial = {"gamma_box_initial": [float(lo[0]), float(hi[0])],
                            "gamma_paper_initial": [float(paper[0, 0]), float(paper[0, 1])],
                            "gamma_ball_initial": [float(ball[0, 0]), float(ball[0, 1])]}
        inside = (gamma >= lo - 1e-12) & (gamma <= hi + 1e-12)
        self.outside += int((~inside).sum())
        self.min, self.max = _min(self.min, gamma.min()), _max(self.max, gamma.max())
        self.lo_max, self.hi_min = _max(self.lo_max, lo.max()), _min(self.hi_min, hi.min())
        self.bits.update(status)

    def result(self) -> dict[str, float]:
        return {"gamma_used_min": float(self.min), "gamma_used_max": float(self.max),
                "gamma_nominal": self.gamma_nominal, **self.initial,
                "gamma_box_lo_max": float(self.lo_max), "gamma_box_hi_min": float(self.hi_min),
                "gamma_outside_box_samples": self.outside, **self.bits.result()}


class ContactRise:
    """Largest rise of the stored energy after the first wall contact (first sample with E_wall > 0):
    max over k >= contact of E[k] - min(E[contact..k]), with its time (first sample reaching it).
    0 and NaN time without contact; NaN, with the time of the sample, once E is non-finite after contact."""

    def __init__(self):
        self.contact_time = math.nan
        self.run_min = None            # min of E since the contact
        self.rise, self.rise_time = 0.0, math.nan
        self.diverged = False

    def update(self, t: np.ndarray, E: np.ndarray, E_wall: np.ndarray) -> None:
        if self.diverged:
            return
        if self.run_min is None:       # no contact yet
            touching = E_wall > 0
            if not touching.any():
                return
            k0 = int(np.argmax(touching))
            self.contact_time = float(t[k0])
            t, E = t[k0:], E[k0:]
        bad = ~np.isfinite(E)
        if bad.any():
            self.diverged = True
            self.rise, self.rise_time = math.nan, float(t[np.argmax(bad)])
            return
        run_min = np.minimum.accumulate(E)
        if self.run_min is not None:
            run_min = np.minimum(run_min, self.run_min)
        self.run_min = run_min[-1]
        rise = E - run_min
        k = int(np.argmax(rise))
        if math.isnan(self.rise_time) or rise[k] > self.rise:
            self.rise, self.rise_time = float(rise[k]), float(t[k])

    def result(self) -> dict[str, float]:
        return {"first_contact_time": self.contact_time, "energy_rise_after_contact": self.rise,
                "energy_rise_after_contact_time": self.rise_time}


class CompensatedSum:
    """Sum of chunk sums with Neumaier compensation (a single chunk gives exactly np.sum)."""

    def __init__(self):
        self.s, self.c = 0.0, 0.0

    def add(self, x: float) -> None:
        x = float(x)
        s = self.s + x
        self.c += (self.s - s) + x if abs(self.s) >= abs(x) else (x - s) + self.s
        self.s = s

    @property
    def value(self) -> float:
        return self.s + self.c if math.isfinite(self.s) else self.s


class TailBuffer:
    """The last `capacity` samples of a few 1-D signals (capacity None: unbounded). Storage grows by
    doubling up to the capacity, then is a ring: its size never exceeds the capacity."""

    def __init__(self, names: tuple[str, ...], capacity: int | None):
        self.names, self.capacity = names, capacity
        self.buf: dict[str, np.ndarray] = {}
        self.size = 0    # rows held
        self.head = 0    # index of the oldest row (non-zero only once the ring is full and wrapped)

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for b in self.buf.values())

    def _reserve(self, rows: int, cols: Mapping[str, np.ndarray]) -> None:
        """Storage for at least `rows` rows (rows <= capacity), keeping the rows held (head == 0)."""
        have = len(next(iter(self.buf.values()))) if self.buf else 0
        if rows <= have:
            return
        new = max(rows, 2 * have)
        if self.capacity is not None:
            new = min(new, self.capacity)
        for name in self.names:
            old = self.buf.get(name)
            dtype = old.dtype if old is not None else (
                cols[name].dtype if np.issubdtype(cols[name].dtype, np.floating) else np.float64)
            b = np.empty(new, dtype=dtype)
            if old is not None:
                b[:self.size] = old[:self.size]
            self.buf[name] = b

    def append(self, cols: Mapping[str, np.ndarray]) -> None:
        n = len(cols[self.names[0]])
        cap = self.capacity
        if cap is not None and n >= cap:          # the chunk alone fills the tail
            self._reserve(cap, cols)
            for name in self.names:
                self.buf[name][:] = cols[name][n - cap:]
            self.size, self.head = cap, 0
            return
        if cap is None or self.size + n <= cap:   # not full yet: append after the rows held
            self._reserve(self.size + n, cols)
            for name in self.names:
                self.buf[name][self.size:self.size + n] = cols[name]
            self.size += n
            return
        self._reserve(cap, cols)                  # full: overwrite the oldest rows
        w = (self.head + self.size) % cap
        first = min(n, cap - w)
        for name in self.names:
            b, c = self.buf[name], cols[name]
            b[w:w + first] = c[:first]
            b[:n - first] = c[first:]
        self.size, self.head = cap, (w + n) % cap

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows held, oldest first (views when contiguous, else copies)."""
        if self.head == 0:
            return {name: b[:self.size] for name, b in self.buf.items()}
        return {name: np.concatenate((b[self.head:], b[:self.head])) for name, b in self.buf.items()}


class LastWindowMax:
    """Max of E over the samples with t > t_end - window, in bounded memory: maxima of blocks of `block`
    consecutive samples (the last `blocks` of them kept). The window's start is rounded down to a block
    boundary: the max may include up to block - 1 samples before the window, never miss one inside it.
    NaN-propagating, like ndarray.max()."""

    def __init__(self, h: float, window_seconds: float, blocks: int = WINDOW_BLOCKS):
        self.window = float(window_seconds)
        self.block = max(1, math.ceil((math.ceil(window_seconds / h) + 1) / (blocks - 2)))
        self.done: deque[tuple[float, float]] = deque(maxlen=blocks)  # (t of the block's last sample, max)
        self.count, self.max, self.t_last = 0, math.nan, math.nan  # the block being filled

    def update(self, t: np.ndarray, E: np.ndarray) -> None:
        n, i, b = t.size, 0, self.block
        if self.count:
            k = min(b - self.count, n)
            self.max = float(np.max(np.append(E[:k], self.max)))
            self.count, self.t_last, i = self.count + k, float(t[k - 1]), k
            if self.count == b:
                self.done.append((self.t_last, self.max))
                self.count = 0
        full = (n - i) // b
        if full:
            first = max(0, full - (self.done.maxlen or full))  # older blocks would drop out at once
            maxima = E[i:i + full * b].reshape(full, b).max(axis=1)[first:]
            ends = t[i + b - 1:i + full * b:b][first:]
            self.done.extend(zip(ends.tolist(), maxima.tolist()))
            i += full * b
        if i < n:
            self.count, self.max, self.t_last = n - i, float(E[i:].max()), float(t[-1])

    def result(self) -> float:
        t_end = self.t_last if self.count else self.done[-1][0]
        start = t_end - self.window
        values = [m for end, m in self.done if end > start] + ([self.max] if self.count else [])
        return float(np.max(np.array(values)))


# --- the streaming metrics -------------------------------------------------------------------------

class StreamingMetrics:
    """Metrics of a run fed as consecutive chunks of samples (see the module docstring for which are over
    the whole run and which over the tail). h: sample period (s), sizes the tail buffer; tail_seconds may
    be math.inf (keep everything, as compute_metrics does); window_seconds <= tail_seconds. orientation: a
    platform's orientation coordinates and target (runtime/orientation.py): its chunks then need "q", and the
    result has the orientation_error_* keys; None (serial arms, point masses): no such keys."""

    def __init__(self, h: float, T_min, T_max, center: tuple[float, float], gamma_nominal: float,
                 tail_seconds: float = 120.0, window_seconds: float = 60.0, orientation: Orientation | None = None):
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"sample period h must be positive and finite, got {h}")
        if not window_seconds > 0:
            raise ValueError(f"window_seconds must be positive, got {window_seconds}")
        if not tail_seconds >= window_seconds:
            raise ValueError(f"tail_seconds ({tail_seconds}) must cover window_seconds ({window_seconds})")
        self.h, self.center = float(h), (float(center[0]), float(center[1]))
        self.tail_seconds, self.window_seconds = float(tail_seconds), float(window_seconds)
        capacity = None if math.isinf(tail_seconds) else min(int(math.ceil(tail_seconds / h)) + 1, TAIL_MAX_SAMPLES)
        self.orientation = orientation
        self.tail_keys = TAIL_KEYS + ((ORIENTATION_TAIL_KEY,) if orientation is not None else ())
        self.tail = TailBuffer(self.tail_keys, capacity)
        self._orientation0 = math.nan
        # the last energy window from the tail when it holds the whole window, else from block maxima
        covered = capacity is None or math.ceil(window_seconds / h) + 1 <= capacity
        self._last_window = None if covered else LastWindowMax(h, window_seconds)
        self.n = 0
        self._tension = TensionStats(T_min, T_max)
        self._energy = EnergyStats()
        self._gamma = GammaStats(gamma_nominal)
        self._contact = ContactRise()
        self._status = BitCounts({"energy_excess_samples": STATUS_ENERGY_EXCESS})
        self._removed_total, self._removed_max = CompensatedSum(), None
        self._added_total = CompensatedSum()
        self._E_aug0 = self._E_aug_final = self._E_wall_max = None
        self._d0 = None
        self._positions_finite = True
        self._t0 = None
        self._first_window_max = None

    @property
    def tail_capacity(self) -> int | None:
        """Samples the tail buffer holds at most (None: unbounded)."""
        return self.tail.capacity

    def update(self, chunk: Mapping[str, np.ndarray]) -> None:
        """Feed the next consecutive samples (every key one row per sample; at least one sample)."""
        required = REQUIRED_KEYS + (("q",) if self.orientation is not None else ())
        missing = [k for k in required if k not in chunk]
        if missing:
            raise KeyError(f"chunk lacks {', '.join(missing)}")
        c = {k: np.asarray(chunk[k]) for k in required}
        n = c["t"].shape[0] if c["t"].ndim == 1 else -1
        if n < 1:
            raise ValueError("a chunk needs a 1-D t with at least one sample")
        bad = [k for k, v in c.items() if v.ndim < 1 or v.shape[0] != n]
        removed = chunk.get("E_removed")
        if removed is not None:
            removed = np.asarray(removed)
            if removed.ndim != 1 or removed.shape[0] != n:
                bad.append("E_removed")
        if bad:
            raise ValueError(f"chunk arrays {', '.join(bad)} do not have one row per sample ({n})")
        t, E = c["t"], c["E_stored"]
        if self.n == 0:
            self._t0, self._E_aug0, self._d0 = t[0], c["E_aug"][0], abs(c["path_distance"][0])
        self._tension.update(t, c["T"])
        self._energy.update(t, E)
        self._E_aug_final = c["E_aug"][-1]
        self._E_wall_max = _max(self._E_wall_max, c["E_wall"].max())
        self._gamma.update(c["gamma"], c["gamma_min"], c["gamma_max"], c["gamma_paper"], c["gamma_ball"],
                           c["status"])
        self._status.update(c["status"])
        self._contact.update(t, E, c["E_wall"])
        if t[0] < self._t0 + self.window_seconds:
            first = t < self._t0 + self.window_seconds
            self._first_window_max = _max(self._first_window_max, E[first].max())
        added = chunk.get("E_added")
        if added is not None:
            self._added_total.add(np.asarray(added).sum())
        if removed is not None:
            self._removed_total.add(removed.sum())
            self._removed_max = _max(self._removed_max, removed.max())
        else:
            self._removed_max = _max(self._removed_max, 0.0)
        if self._positions_finite:
            self._positions_finite = bool(np.all(np.isfinite(c["x"])) and np.all(np.isfinite(c["y"])))
        tail = {k: c[k] for k in TAIL_KEYS}
        if self.orientation is not None:
            tail[ORIENTATION_TAIL_KEY] = err = self.orientation.error(c["q"])
            if self.n == 0:
                self._orientation0 = float(err[0])
        self.tail.append(tail)
        if self._last_window is not None:
            self._last_window.update(t, E)
        self.n += n

    def result(self) -> dict:
        """Every metric of the samples fed so far (the keys of compute_metrics)."""
        if self.n == 0:
            raise ValueError("no samples fed")
        out: dict = {}
        out.update(self._tension.result())
        out.update(self._energy.result())
        out["energy_augmented_drift"] = float(self._E_aug_final - self._E_aug0)
        out["energy_wall_max"] = float(self._E_wall_max)
        tail = self.tail.arrays()
        t = tail["t"]
        if self._positions_finite:
            mask, full = last_revolution(tail["x"], tail["y"], self.center)
        else:  # a non-finite position anywhere in the run, even before the tail: no revolution
            mask, full = np.ones(t.size, dtype=bool), False
        out.update(revolution_tracking(t, np.abs(tail["path_distance"]), mask, full, self._d0))
        out.update(alignment_metrics(tail["alignment"], mask))
        if self.orientation is not None:
            out.update(orientation_metrics(tail[ORIENTATION_TAIL_KEY], mask, self._orientation0))
        out.update(self._gamma.result())
        # Max of E_stored over the first window (t < t0 + window) and over the last (t > t_end - window,
        # from the tail); growth = last - first. A run shorter than two windows has overlapping windows.
        last_max = (tail["E_stored"][t > t[-1] - self.window_seconds].max() if self._last_window is None
                    else self._last_window.result())
        out["energy_window_first_max"] = float(self._first_window_max)
        out["energy_window_last_max"] = float(last_max)
        out["energy_growth"] = float(last_max - self._first_window_max)
        # Wall contact: time of the first sample with E_wall > 0 (NaN if none); the largest rise of E_stored
        # above its running min since then (0 without contact, NaN if E_stored is non-finite after it), and its time.
        out.update(self._contact.result())
        # Energy guard: total and largest single-sample energy removed (E_removed, J; absent = 0), and the
        # number of samples with the energy-excess status bit (64) set.
        out["energy_removed_total"] = self._removed_total.value
        out["energy_removed_max"] = float(self._removed_max)
        # Refill: total energy put back into the flywheel (E_added, J; absent = 0)
        out["energy_added_total"] = self._added_total.value
        out.update(self._status.result())
        return out
