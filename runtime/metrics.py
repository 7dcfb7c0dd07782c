"""Scalar metrics of one run, from its per-sample signals (plain numpy, so they can be checked on
synthetic traces with known answers)."""
from __future__ import annotations

import math

import numpy as np

from pvfc.modeling.variables import BAD_SAMPLE_MASK, STATUS_GAMMA_SATURATED, STATUS_TENSION_CLIPPED

# Tension excess (N) that counts as outside the limits rather than round-off; matches the controller's clip_tol.
LIMIT_TOL = 1e-9


def tension_metrics(t: np.ndarray, T: np.ndarray, T_min: np.ndarray, T_max: np.ndarray,
                    tol: float = LIMIT_TOL) -> dict[str, float]:
    excess = np.maximum(np.asarray(T_min)[None, :] - T, T - np.asarray(T_max)[None, :]).max(axis=1)
    outside = ~(excess <= tol)  # a NaN tension (diverged run) counts as outside
    first = float(t[np.argmax(outside)]) if outside.any() else math.nan
    return {
        "tension_min": float(T.min()), "tension_max": float(T.max()),
        "tension_violations": int(outside.sum()),
        "tension_violates_at_start": bool(outside[0]),
        "tension_excess_at_start": float(max(excess[0], 0.0)),
        "tension_excess_max": float(max(excess.max(), 0.0)),
        "tension_first_violation_time": first,
    }


def energy_metrics(t: np.ndarray, E: np.ndarray) -> dict[str, float]:
    """Passivity margin = largest rise of the stored energy E above its initial value (0 if it never rises)."""
    rise = E - E[0]
    k = int(np.argmax(rise))
    return {
        "energy_initial": float(E[0]), "energy_max": float(E.max()), "energy_final": float(E[-1]),
        "energy_min": float(E.min()),
        "passivity_margin": float(max(rise[k], 0.0)), "passivity_margin_time": float(t[k]),
    }


def last_revolution(x: np.ndarray, y: np.ndarray, center: tuple[float, float]) -> tuple[np.ndarray, bool]:
    """Mask of the samples within the last full turn around `center` (all samples, False, if the path
    never completes one, or if any position is not finite: a diverged run has no revolution to measure)."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return np.ones(x.size, dtype=bool), False
    phi = np.unwrap(np.arctan2(y - center[1], x - center[0]))
    travel = np.abs(phi - phi[-1])
    if travel.max() < 2.0 * math.pi:
        return np.ones(x.size, dtype=bool), False
    start = np.nonzero(travel >= 2.0 * math.pi)[0][-1]
    mask = np.zeros(x.size, dtype=bool)
    mask[start:] = True
    return mask, True


def tracking_metrics(t: np.ndarray, x: np.ndarray, y: np.ndarray, distance: np.ndarray,
                     center: tuple[float, float]) -> dict[str, float]:
    """Distance of the end effector to the path: final, max, and RMS over the last revolution."""
    mask, full = last_revolution(x, y, center)
    d = np.abs(distance)
    return {
        "tracking_error_final": float(d[-1]), "tracking_error_initial": float(d[0]),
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


def gamma_metrics(gamma: np.ndarray, box: tuple[np.ndarray, np.ndarray], paper: np.ndarray, ball: np.ndarray,
                  status: np.ndarray, gamma_nominal: float) -> dict[str, float]:
    lo, hi = box
    inside = (gamma >= lo - 1e-12) & (gamma <= hi + 1e-12)
    status = status.astype(np.int64)
    return {
        "gamma_used_min": float(gamma.min()), "gamma_used_max": float(gamma.max()),
        "gamma_nominal": float(gamma_nominal),
        "gamma_box_initial": [float(lo[0]), float(hi[0])],
        "gamma_paper_initial": [float(paper[0, 0]), float(paper[0, 1])],
        "gamma_ball_initial": [float(ball[0, 0]), float(ball[0, 1])],
        "gamma_box_lo_max": float(lo.max()), "gamma_box_hi_min": float(hi.min()),
        "gamma_outside_box_samples": int((~inside).sum()),
        "gamma_saturated_samples": int(((status & STATUS_GAMMA_SATURATED) != 0).sum()),
        "tension_clipped_samples": int(((status & STATUS_TENSION_CLIPPED) != 0).sum()),
        "bad_samples": int(((status & BAD_SAMPLE_MASK) != 0).sum()),
    }


def compute_metrics(sig: dict[str, np.ndarray], T_min: np.ndarray, T_max: np.ndarray,
                    center: tuple[float, float], gamma_nominal: float) -> dict[str, float]:
    t = sig["t"]
    out: dict[str, float] = {}
    out.update(tension_metrics(t, sig["T"], T_min, T_max))
    out.update(energy_metrics(t, sig["E_stored"]))
    out["energy_augmented_drift"] = float(sig["E_aug"][-1] - sig["E_aug"][0])
    out["energy_wall_max"] = float(sig["E_wall"].max())
    out.update(tracking_metrics(t, sig["x"], sig["y"], sig["path_distance"], center))
    mask, _ = last_revolution(sig["x"], sig["y"], center)
    out.update(alignment_metrics(sig["alignment"], mask))
    out.update(gamma_metrics(sig["gamma"], (sig["gamma_min"], sig["gamma_max"]), sig["gamma_paper"],
                             sig["gamma_ball"], sig["status"], gamma_nominal))
    return out
