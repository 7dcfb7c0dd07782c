"""Scalar metrics of one run, from its per-sample signals (plain numpy, so they can be checked on
synthetic traces with known answers).

The implementation is runtime/streaming.py (chunk by chunk, bounded memory): `compute_metrics` feeds the
whole arrays to StreamingMetrics as one chunk with a tail covering the whole run, and the helpers below
are its pieces applied to whole arrays."""
from __future__ import annotations

import math

import numpy as np

from .orientation import Orientation
from .streaming import (
    LIMIT_TOL,
    EnergyStats,
    GammaStats,
    StreamingMetrics,
    TensionStats,
    alignment_metrics,
    last_revolution,
    orientation_metrics,
    revolution_tracking,
)

__all__ = ["LIMIT_TOL", "compute_metrics", "tension_metrics", "energy_metrics", "last_revolution",
           "tracking_metrics", "alignment_metrics", "gamma_metrics", "orientation_metrics"]


def tension_metrics(t: np.ndarray, T: np.ndarray, T_min: np.ndarray, T_max: np.ndarray,
                    tol: float = LIMIT_TOL) -> dict[str, float]:
    acc = TensionStats(T_min, T_max, tol)
    acc.update(t, T)
    return acc.result()


def energy_metrics(t: np.ndarray, E: np.ndarray) -> dict[str, float]:
    """Passivity margin = largest rise of the stored energy E above its initial value (0 if it never rises)."""
    acc = EnergyStats()
    acc.update(t, E)
    return acc.result()


def tracking_metrics(t: np.ndarray, x: np.ndarray, y: np.ndarray, distance: np.ndarray,
                     center: tuple[float, float]) -> dict[str, float]:
    """Distance of the end effector to the path: final, max, and RMS over the last revolution."""
    mask, full = last_revolution(x, y, center)
    d = np.abs(distance)
    return revolution_tracking(t, d, mask, full, d[0])


def gamma_metrics(gamma: np.ndarray, box: tuple[np.ndarray, np.ndarray], paper: np.ndarray, ball: np.ndarray,
                  status: np.ndarray, gamma_nominal: float) -> dict[str, float]:
    acc = GammaStats(gamma_nominal)
    acc.update(gamma, box[0], box[1], paper, ball, status)
    return acc.result()


def compute_metrics(sig: dict[str, np.ndarray], T_min: np.ndarray, T_max: np.ndarray,
                    center: tuple[float, float], gamma_nominal: float,
                    window_seconds: float = 60.0, orientation: Orientation | None = None) -> dict[str, float]:
    """All metrics of a whole run (StreamingMetrics over one chunk; the tail is the whole run). orientation: a
    platform's (sig then needs "q"; the result gets the orientation_error_* keys)."""
    t = np.asarray(sig["t"])
    h = float(t[1] - t[0]) if t.size > 1 else 1.0  # only sizes a finite tail: irrelevant here
    acc = StreamingMetrics(h if h > 0 and math.isfinite(h) else 1.0, T_min, T_max, center, gamma_nominal,
                           tail_seconds=math.inf, window_seconds=window_seconds, orientation=orientation)
    acc.update(sig)
    return acc.result()
