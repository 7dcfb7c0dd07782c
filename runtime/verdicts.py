"""Named verdicts a scenario can expect; each is a check on the scenario's metrics (metrics.py keys)."""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Verdict:
    name: str
    meaning: str
    check: Callable[[Mapping[str, float], Callable[[str], float]], tuple[bool, str]]


def _inside(m, tol):
    # a bad sample's tension is the safe fallback, inside the box by construction: it proves nothing
    n, bad = int(m["tension_violations"]), int(m["bad_samples"])
    return n == 0 and bad == 0, (f"{n} samples outside, T in [{m['tension_min']:.4g}, {m['tension_max']:.4g}] N; "
                                 f"{bad} bad samples (fallback tensions, must be 0)")


def _violates_at_start(m, tol):
    ok = bool(m["tension_violates_at_start"])
    return ok, (f"outside at t = 0 (max excess {m['tension_excess_at_start']:.4g} N)" if ok
                else "inside the limits at t = 0")


def _passive(m, tol):
    rise, lim = m["passivity_margin"], tol("passivity")
    contact = m.get("first_contact_time")
    if contact is None or not math.isfinite(contact):
        return rise <= lim, f"stored energy rises at most {rise:.3g} J above its start (allowed {lim:.3g}); no contact"
    after = m["energy_rise_after_contact"]
    drop = m["energy_initial"] - m["energy_final"]
    ok = rise <= lim and after <= lim and drop > 0
    return ok, (f"stored energy rises at most {rise:.3g} J above its start and {after:.3g} J above its running "
                f"minimum after the first contact at t = {contact:.3g} s (allowed {lim:.3g}); ends {drop:.3g} J "
                f"below the start")


def _gains_energy(m, tol):
    rise, lim = m["passivity_margin"], tol("passivity")
    if rise is None or not math.isfinite(rise):
        return True, "the stored energy grew without bound: the run diverged"
    return rise > lim, f"stored energy rises {rise:.3g} J above its start (the passivity tolerance is {lim:.3g})"


def _no_growth(m, tol):
    g, lim = m["energy_growth"], tol("energy_growth")
    return g <= lim, (f"max stored energy over the last window {m['energy_window_last_max']:.9g} J, over the first "
                      f"{m['energy_window_first_max']:.9g} J: growth {g:+.3g} J (allowed {lim:.3g})")


def _tracks(m, tol):
    e, lim = m["tracking_error_final"], tol("tracking")
    if not m.get("completed_revolution", False):
        # a robot that stopped on the path is close to it but does not track it
        return False, (f"final distance to the path {e:.3g} m (allowed {lim:.3g}), but no full revolution at "
                       f"the end of the run: the robot stopped, strayed, or the run is shorter than a revolution")
    rms = m["tracking_error_rms_last_revolution"]
    ok = e <= lim and rms <= lim
    detail = f"final distance to the path {e:.3g} m, RMS over the last revolution {rms:.3g} m (allowed {lim:.3g})"
    if "orientation_error_final" not in m:  # a serial arm or a point mass: no orientation to hold
        return ok, detail
    # a platform tracks the path only at its target orientation (NaN, a diverged pose, fails)
    a, a_rms, a_lim = m["orientation_error_final"], m["orientation_error_rms_last_revolution"], tol("orientation")
    a_ok = a is not None and a_rms is not None and a <= a_lim and a_rms <= a_lim
    return ok and a_ok, (f"{detail}; final orientation error {_num(a)} rad, RMS over the last revolution "
                         f"{_num(a_rms)} rad (allowed {a_lim:.3g})")


def _num(v) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _conserved(m, tol):
    drift, lim = m["energy_final"] - m["energy_initial"], tol("energy_drift")
    return abs(drift) <= lim, f"stored energy drifts by {drift:+.3g} J (allowed +-{lim:.3g})"


def _adapted(m, tol):
    n = int(m["gamma_saturated_samples"])
    return n > 0, f"gamma moved off gamma_nominal in {n} samples"


def _no_bad(m, tol):
    n = int(m["bad_samples"])
    return n == 0, f"{n} bad samples (invalid input, singular A or Ebar too small)"


VERDICTS: dict[str, Verdict] = {v.name: v for v in (
    Verdict("tensions inside limits", "no sample has a cable outside [T_min, T_max], and no bad sample "
            "(whose fallback tensions are inside by construction)", _inside),
    Verdict("violates at t = 0", "the first sample already has a cable outside its limits", _violates_at_start),
    Verdict("passive", "the plant's true stored energy (robot kinetic + flywheel + wall potential) never rises "
            "above its start by more than the passivity tolerance at any sample; after a wall contact, never "
            "above its running minimum by more than the tolerance, and it ends below its start", _passive),
    Verdict("no energy growth", "the maximum stored energy over the last minute is not above its maximum over "
            "the first minute by more than the energy-growth tolerance", _no_growth),
    Verdict("gains energy", "the stored energy rises above its start by more than the passivity tolerance "
            "(what a run without the energy books and guard shows)", _gains_energy),
    Verdict("tracks the path", "a full revolution round the path at the end of the run, and the final "
            "end-effector (reference point) distance to the path and its RMS over that revolution within the tracking "
            "tolerance; for a platform also its orientation error, final and RMS over that revolution, within the "
            "orientation tolerance [rad]",
            _tracks),
    Verdict("energy conserved", "|stored energy final - initial| within the energy-drift tolerance", _conserved),
    Verdict("gamma adapted", "adaptive mode moved gamma off gamma_nominal at least once", _adapted),
    Verdict("no bad samples", "no sample flagged invalid input, singular A or Ebar too small", _no_bad),
)}


def evaluate(expect: tuple[str, ...], metrics: Mapping[str, float],
             tolerance: Callable[[str], float]) -> list[dict]:
    """One row per expected verdict: name, ok, detail."""
    rows = []
    for name in expect:
        ok, detail = VERDICTS[name].check(metrics, tolerance)
        rows.append({"verdict": name, "ok": bool(ok), "detail": detail})
    return rows
