"""PNG plots of one run, mirroring the paper's figures (matplotlib, Agg: no display needed).

- path: end-effector (a platform's reference point) trajectory over the task-space field and the target path
  (Fig. 5-6; with the wall, Fig. 11); a spatial robot's in three projections x-y, x-z, y-z;
- gamma: the three gamma intervals over time and the gamma used (Fig. 7-8);
- tensions: every cable tension with its limits (Fig. 9-10; with the wall, Fig. 12); a long run's as a min/max
  envelope per time bin, with a zoom on the first violation and the first wall contact;
- energy: robot, flywheel, wall and stored energy (Fig. 13);
- orientation (platforms): the orientation coordinates and their targets, and the orientation error.
Every line is thinned to a few thousand points (thin_index, envelope): a 3600-s run plots as fast as a 10-s one.
"""
from __future__ import annotations

import gc
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402

from pvfc.modeling.controller import unpack_parameters  # noqa: E402
from pvfc.modeling.fields import field_class, field_params  # noqa: E402
from pvfc.modeling.plant import wall_values  # noqa: E402
from pvfc.modeling.spec import RobotSpec  # noqa: E402
from pvfc.modeling.variables import GAMMA_UNBOUNDED, parameter_size  # noqa: E402

from .orientation import Orientation, orientation_of  # noqa: E402

# No software, date or random ids in the files, so the same run writes the same bytes.
PLOT_FORMATS = ("png", "svg", "pdf")
_METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
             "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}}
matplotlib.rcParams["svg.hashsalt"] = "pvfc"
PLOT_KINDS = ("path", "gamma", "tensions", "energy", "orientation")  # orientation: platforms only
ZOOM = 0.1  # s: the gamma plot's first panel, where gamma = 5 leaves the box and adaptive gamma clamps


def task_field(spec: RobotSpec) -> ca.Function:
    """(x[2], p) -> V_xy: the task-space field, for the quiver plot."""
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", parameter_size(spec))
    v = field_class(spec.field.kind).velocity(x, unpack_parameters(spec, p))
    return ca.Function("task_field", [x, p], [v])


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110, metadata=_METADATA[path.suffix.lstrip(".")])
    plt.close(fig)
    gc.collect()  # figures hold reference cycles: without this a 13-scenario report grows by ~100 MB
    return path


# --- thinning: no plot draws more than about MAX_LINE_POINTS points per line ----------------------------
MAX_LINE_POINTS = 4000     # points of a decimated line (a path trace, an energy curve)
ENVELOPE_BINS = 600        # time bins of a min/max envelope
LONG_RUN = 300.0           # s: runs at least this long get envelopes for the tensions and the drift plots
EVENT_ZOOM = 0.1           # s: width of the zoom on a verdict's event (a first violation, a first contact)


def thin_index(n: int, max_points: int = MAX_LINE_POINTS) -> np.ndarray:
    """Indices of at most max_points + 1 evenly spaced samples of n, the first and the last included."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.append(np.linspace(0, n - 1, max_points).astype(np.int64), n - 1))


def envelope(t: np.ndarray, v: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, ...]:
    """(bin centres, min, max) of v over equal time bins; bins without samples are left out, NaN samples
    ignored (a bin of NaN only is NaN), so a long run is drawn with 2 x bins points whatever its length."""
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    edges = np.linspace(t[0], t[-1], bins + 1)
    start = np.searchsorted(t, edges[:-1], side="left")
    start[-1:] = np.minimum(start[-1:], t.size - 1)
    start = np.unique(start)  # drops empty bins
    with np.errstate(invalid="ignore"):
        lo, hi = np.fmin.reduceat(v, start), np.fmax.reduceat(v, start)
    ends = np.append(start[1:], t.size) - 1
    return 0.5 * (t[start] + t[ends]), lo, hi


def _is_long(t: np.ndarray) -> bool:
    return t.size > 2 * ENVELOPE_BINS and (t[-1] - t[0] >= LONG_RUN or t.size > 5 * MAX_LINE_POINTS)


# --- the path ------------------------------------------------------------------------------------------
_TASK_POINT = {"serial": "end-effector", "point_mass": "point-mass", "planar_platform": "platform reference point",
               "spatial_platform": "platform reference point"}
_AXES = "xyz"


def task_point_name(spec: RobotSpec) -> str:
    """What the path plot draws: the end effector of an arm, a platform's reference point."""
    return _TASK_POINT.get(spec.kind, "end-effector")


def task_points(spec: RobotSpec, sig) -> np.ndarray:
    """The task point per sample (n x space): x, y and, in space, z (a "z" signal, else q3)."""
    cols = [np.asarray(sig["x"], dtype=float), np.asarray(sig["y"], dtype=float)]
    if spec.space == 3:
        cols.append(np.asarray(sig["z"] if "z" in sig else np.asarray(sig["q"])[:, 2], dtype=float))
    return np.column_stack(cols)


def _field_values(spec: RobotSpec, p) -> dict[str, float]:
    from pvfc.modeling.variables import parameter_slices

    sl = parameter_slices(spec)
    return {fp.name: float(np.asarray(p)[sl[fp.name].start]) for fp in field_params(spec)}


def _draw_markers(ax, a: np.ndarray, b: np.ndarray) -> None:
    """Start: a large hollow circle drawn on top; end: a smaller filled square under it (both visible when
    the run ends where it started)."""
    ax.plot(a[-1], b[-1], "s", color="C3", ms=6, zorder=5, label="end")
    ax.plot(a[0], b[0], "o", mfc="none", mec="C2", mew=2, ms=12, zorder=6, label="start")


def _wall_line(ax, normal: np.ndarray, offset: float, label: str | None) -> None:
    """The wall n . (a, b) = offset as a line across the axes' view."""
    n = normal / np.linalg.norm(normal)
    base, along = n * offset, np.array([-n[1], n[0]])
    s = np.array([-1e3, 1e3])
    ax.plot(base[0] + s * along[0], base[1] + s * along[1], color="C1", lw=2, label=label)


def _wall_trace(ax, wall_nd: tuple[np.ndarray, float], view: tuple[int, int], target: np.ndarray,
                space: int) -> None:
    """The wall in a view: its line in the plane, or for a spatial robot the plane's trace in the plane of
    the projection through the target path's mean of the dropped coordinate (a tilted plane is no line in
    a projection); nothing where the plane is parallel to the view."""
    n_hat = wall_nd[0] / np.linalg.norm(wall_nd[0])  # the offset is along the unit normal
    offset = wall_nd[1]
    label = "wall"
    for d in (d for d in range(space) if d not in view):
        level = float(np.mean(target[:, d]))
        offset -= n_hat[d] * level
        if abs(n_hat[d]) > 1e-9:
            label = f"wall at {_AXES[d]} = {level:.3g} m"
    in_view = n_hat[list(view)]
    norm = float(np.linalg.norm(in_view))
    if norm > 1e-9:
        _wall_line(ax, in_view, offset / norm, label)


def _wall_normal(spec: RobotSpec, wall) -> tuple[np.ndarray, float] | None:
    """(normal in the robot's space, offset) of an enabled wall, None without one."""
    w = wall_values(wall)
    if w["wall_enabled"] <= 0.5:
        return None
    n = [w["wall_nx"], w["wall_ny"]] + ([w.get("wall_nz", 0.0)] if spec.space == 3 else [])
    return np.array(n, dtype=float), w["wall_offset"]


def _limits(pts: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    # finite samples only: a diverged run ends in NaN, which matplotlib refuses as a limit
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    return pts.min(axis=0) - pad, pts.max(axis=0) + pad


def _quiver(spec: RobotSpec, ax, p, lo, hi) -> None:
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 21), np.linspace(lo[1], hi[1], 21))
    grid = np.vstack([gx.ravel(), gy.ravel()])
    V = np.array(task_field(spec).map(grid.shape[1])(grid, p))
    ax.quiver(gx, gy, V[0].reshape(gx.shape), V[1].reshape(gx.shape), color="0.6", width=0.003)


def plot_path(spec: RobotSpec, sig, p, wall, title: str, path: Path) -> Path:
    """The task point's path with the target path: x-y for a planar robot (over its field), the three
    projections x-y, x-z, y-z for a spatial one."""
    pts = task_points(spec, sig)[thin_index(len(sig["t"]))]
    target = field_class(spec.field.kind).path_points(_field_values(spec, p), 400)
    closed = np.vstack([target, target[:1]])
    views = [(0, 1)] if spec.space == 2 else [(0, 1), (0, 2), (1, 2)]
    fig, axes = plt.subplots(1, len(views), figsize=(6, 5.9) if len(views) == 1 else (14, 5.2), squeeze=False)
    lo, hi = _limits(np.vstack([target, pts]), 0.25 if spec.space == 2 else 0.1)
    wall_nd = _wall_normal(spec, wall)
    name = task_point_name(spec)
    for ax, (i, j) in zip(axes[0], views):
        if spec.space == 2:
            _quiver(spec, ax, p, lo, hi)
        ax.plot(pts[:, i], pts[:, j], "C0", lw=1.5, label=name)
        # the target on top, thin and dashed: a run that tracks it does not hide it
        ax.plot(closed[:, i], closed[:, j], "k--", lw=0.9, zorder=4, label="target path")
        _draw_markers(ax, pts[:, i], pts[:, j])
        if wall_nd is not None:
            _wall_trace(ax, wall_nd, (i, j), target, spec.space)
        ax.set_xlim(lo[i], hi[i])
        ax.set_ylim(lo[j], hi[j])
        ax.set_aspect("equal")
        ax.set_xlabel(f"{_AXES[i]} [m]")
        ax.set_ylabel(f"{_AXES[j]} [m]")
        if len(views) > 1:
            ax.set_title(f"{_AXES[i]}-{_AXES[j]} projection", fontsize=9)
    fig.suptitle(title)
    handles, labels = axes[0][0].get_legend_handles_labels()
    seen = dict(zip(labels, handles))  # one entry per label, below the axes: it hides no sample
    fig.legend(seen.values(), seen.keys(), fontsize=8, loc="lower center", ncol=len(seen), frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, path)


# --- gamma ---------------------------------------------------------------------------------------------
def _finite(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[np.abs(a) >= GAMMA_UNBOUNDED * 0.5] = np.nan
    return a


# Percentiles of the finite values of gamma used and the exact box interval that the whole-run panel shows:
# rare spikes (a diverging run's +-600) fall outside and are marked at the axis edge instead of setting the scale.
GAMMA_PERCENTILES = (1.0, 99.0)
SYMLOG_ABOVE = 100.0  # a range reaching past this many units of gamma is drawn symlog (linear up to 10)


def gamma_range(values: np.ndarray) -> tuple[float, float]:
    """A y range for gamma: the GAMMA_PERCENTILES of the finite values, padded by 10 % (at least 0.1)."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if not v.size:
        return -1.0, 1.0
    lo, hi = np.percentile(v, GAMMA_PERCENTILES)
    pad = 0.1 * max(hi - lo, 1.0)
    return float(lo - pad), float(hi + pad)


def mark_clipped(ax, t: np.ndarray, v: np.ndarray, lo: float, hi: float, color: str, what: str) -> int:
    """Markers at the axis edge where v leaves [lo, hi] (at most MAX_LINE_POINTS drawn), with the count of
    such samples in the legend; returns the count."""
    v = np.asarray(v, dtype=float)
    total = 0
    for side, edge, marker in (("above", hi, "^"), ("below", lo, "v")):
        out = v > hi if side == "above" else v < lo
        n = int(np.count_nonzero(out))
        if n:
            idx = np.nonzero(out)[0][thin_index(n)]
            ax.plot(t[idx], np.full(idx.size, edge), marker, color=color, ms=5, ls="none", clip_on=False,
                    zorder=6, label=f"{what}: {n} samples {side} the axis")
        total += n
    return total


def _gamma_panel(ax, sig, idx: np.ndarray, ylim: tuple[float, float] | None = None) -> None:
    t = sig["t"][idx]
    lo, hi = _finite(sig["gamma_min"][idx]), _finite(sig["gamma_max"][idx])
    big = 1e6 if ylim is None else 10.0 * max(abs(ylim[0]), abs(ylim[1]), 1.0)
    ax.fill_between(t, np.nan_to_num(lo, nan=-big), np.nan_to_num(hi, nan=big), where=lo <= hi,
                    color="C0", alpha=0.15, label="exact box interval")
    ax.plot(t, lo, "C0", lw=1)
    ax.plot(t, hi, "C0", lw=1)
    for key, color, style, label in (("gamma_ball", "C2", "--", "inscribed-ball interval"),
                                     ("gamma_paper", "C3", ":", "paper's eq. (34) interval")):
        g = _finite(sig[key][idx])
        ax.plot(t, g[:, 0], color=color, lw=1.4, ls=style, label=label)
        ax.plot(t, g[:, 1], color=color, lw=1.4, ls=style)
    ax.plot(t, np.asarray(sig["gamma"], dtype=float)[idx], "k", lw=1.5, label="gamma used")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("gamma")


def _clip_gamma_panel(ax, sig) -> tuple[float, float]:
    """The whole-run panel's y range (gamma_range of gamma used and the box bounds; symlog when it is wide)
    and the markers of every kept sample of them outside it."""
    t = np.asarray(sig["t"], dtype=float)
    gamma, lo, hi = (np.asarray(sig["gamma"], dtype=float), _finite(sig["gamma_min"]), _finite(sig["gamma_max"]))
    ylim = gamma_range(np.concatenate([gamma, lo, hi]))
    if max(abs(ylim[0]), abs(ylim[1])) > SYMLOG_ABOVE:
        ax.set_yscale("symlog", linthresh=10.0)
    ax.set_ylim(*ylim)
    mark_clipped(ax, t, gamma, *ylim, color="k", what="gamma used")
    mark_clipped(ax, t, np.where(lo <= hi, lo, np.nan), *ylim, color="C0", what="box lower end")
    mark_clipped(ax, t, np.where(lo <= hi, hi, np.nan), *ylim, color="C0", what="box upper end")
    return ylim


def plot_gamma(sig, title: str, path: Path) -> Path:
    """Left: the first 0.1 s on a linear scale (the paper's point: gamma = 5 is outside the box at the
    start, the adaptive gain is clamped into it, the ball interval inside the box, eq. (34) around it);
    right: the whole run, clipped to the 1st-99th percentile of gamma used and the box bounds (_clip_gamma_panel):
    the clipped samples of those are marked at the edge and counted in the legend."""
    t = sig["t"]
    fig, (zx, ax) = plt.subplots(1, 2, figsize=(11, 4.4), width_ratios=(1, 1.4))
    head = np.nonzero(t <= t[0] + ZOOM)[0]
    _gamma_panel(zx, sig, head)
    g_used = np.asarray(sig["gamma"], dtype=float)[head]
    box = np.concatenate([_finite(sig["gamma_min"][head]), _finite(sig["gamma_max"][head]), g_used])
    box = box[np.isfinite(box)]
    if box.size:
        lo, hi = float(box.min()), float(box.max())
        pad = 0.15 * max(hi - lo, 1.0)
        zx.set_ylim(lo - pad, hi + pad)
    zx.set_title(f"first {ZOOM:g} s")
    _gamma_panel(ax, sig, thin_index(t.size))
    ylim = _clip_gamma_panel(ax, sig)
    ax.set_title(f"whole run, y clipped to [{ylim[0]:.3g}, {ylim[1]:.3g}]", fontsize=10)
    fig.suptitle(title)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    return _save(fig, path)


# --- tensions ------------------------------------------------------------------------------------------
def verdict_events(metrics: Mapping[str, Any] | None) -> list[tuple[str, float]]:
    """(what, t) of the events a verdict turns on that a reader must be able to see: the first tension
    violation and the first wall contact (finite times only)."""
    out = []
    for key, what in (("tension_first_violation_time", "first tension violation"),
                      ("first_contact_time", "first wall contact")):
        value = None if metrics is None else metrics.get(key)
        if value is not None and np.isfinite(value):
            out.append((what, float(value)))
    return out


def zoom_width(t: np.ndarray, when: float) -> float:
    """EVENT_ZOOM, or 40 kept samples where a long run keeps only every N-th sample around `when`."""
    k = int(np.clip(np.searchsorted(t, when), 1, t.size - 1))
    return max(EVENT_ZOOM, 40.0 * float(t[k] - t[k - 1]))


def _tension_lines(ax, t: np.ndarray, T: np.ndarray, idx: np.ndarray) -> None:
    for i in range(T.shape[1]):
        ax.plot(t[idx], T[idx, i], lw=1, color=f"C{i % 10}", label=f"T{i + 1}")


def _tension_envelopes(ax, t: np.ndarray, T: np.ndarray) -> float:
    """Min/max of every cable per time bin (a long run's lines would be a solid band); returns the bin width."""
    for i in range(T.shape[1]):
        tb, lo, hi = envelope(t, T[:, i])
        ax.fill_between(tb, lo, hi, color=f"C{i % 10}", alpha=0.45, lw=0.6, label=f"T{i + 1}")
    return (t[-1] - t[0]) / ENVELOPE_BINS


def _limit_lines(ax, T_min, T_max, label: bool) -> None:
    for value, name in ((float(np.min(T_min)), "T_min"), (float(np.max(T_max)), "T_max")):
        ax.axhline(value, color="k", ls="--", lw=1, label="limits" if label and name == "T_min" else None)


def plot_tensions(sig, T_min, T_max, title: str, path: Path, metrics: Mapping[str, Any] | None = None) -> Path:
    """Every cable's tension with the limits: lines, or for a long run (_is_long) a min/max envelope per
    time bin; one zoom panel of EVENT_ZOOM s on each verdict event (verdict_events), the event marked."""
    t, T = np.asarray(sig["t"], dtype=float), np.asarray(sig["T"], dtype=float)
    events = verdict_events(metrics)
    fig, axes = plt.subplots(1, 1 + len(events), figsize=(8 + 3.6 * len(events), 4.2), squeeze=False,
                             width_ratios=[2.2] + [1] * len(events))
    ax = axes[0][0]
    if _is_long(t):
        width = _tension_envelopes(ax, t, T)
        ax.set_title(f"{title} (min-max per {width:.3g} s)", fontsize=10)
    else:
        _tension_lines(ax, t, T, thin_index(t.size, 20 * MAX_LINE_POINTS))
        ax.set_title(title, fontsize=10)
    _limit_lines(ax, T_min, T_max, label=True)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tension [N]")
    for zx, (what, when) in zip(axes[0][1:], events):
        width = zoom_width(t, when)
        lo_t = max(t[0], when - 0.25 * width)
        window = np.nonzero((t >= lo_t) & (t <= lo_t + width))[0]
        _tension_lines(zx, t, T, window)
        _limit_lines(zx, T_min, T_max, label=False)
        for a in (ax, zx):
            a.axvline(when, color="C3", lw=1, ls=":")
        zx.set_title(f"{what}, t = {when:.4g} s", fontsize=9)
        zx.set_xlabel("t [s]")
    handles, labels = ax.get_legend_handles_labels()
    # outside the axes: a legend never hides a limit line
    fig.legend(handles, labels, fontsize=8, loc="center right", frameon=False)
    fig.tight_layout(rect=(0, 0, 0.92, 1))
    return _save(fig, path)


# --- energy and orientation ----------------------------------------------------------------------------
def plot_energy(sig, title: str, path: Path) -> Path:
    idx = thin_index(len(sig["t"]))
    t = np.asarray(sig["t"])[idx]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, height_ratios=(2, 1))
    ax.plot(t, sig["E_robot"][idx], label="robot kinetic")
    ax.plot(t, sig["E_flywheel"][idx], label="flywheel m_f |q_f'|^2 / 2")
    ax.plot(t, sig["E_wall"][idx], label="wall potential")
    ax.plot(t, sig["E_stored"][idx], "k", lw=1.5, label="stored total")
    ax.set_ylabel("energy [J]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    rise = sig["E_stored"][idx] - sig["E_stored"][0]
    ax2.plot(t, rise * 1e3, "k", lw=1)
    ax2.axhline(0.0, color="0.5", lw=0.8)
    ax2.set_ylabel("stored - initial [mJ]")
    ax2.set_xlabel("t [s]")
    return _save(fig, path)


_ANGLE_NAMES = {"planar_platform": ("theta",), "spatial_platform": ("alpha", "beta", "gamma")}
ERROR_FLOOR = 1e-12  # rad: where the log axis of the orientation error stops (an exact pose is 0)


def plot_orientation(orientation: Orientation, sig, title: str, path: Path, tolerance: float | None = None) -> Path:
    """A platform's orientation coordinates with their targets (top), and its orientation error, the real
    rotation angle from the target (runtime/orientation.py), on a log axis with the tolerance (bottom)."""
    idx = thin_index(len(sig["t"]))
    t, q = np.asarray(sig["t"], dtype=float)[idx], np.asarray(sig["q"], dtype=float)[idx]
    fig, (ax, ex) = plt.subplots(2, 1, figsize=(8, 5.8), sharex=True, height_ratios=(1, 1))
    for k, (name, angles) in enumerate(zip(_ANGLE_NAMES[orientation.kind], orientation.angles(q).T)):
        ax.plot(t, angles, color=f"C{k}", lw=1.2, label=name)
        ax.axhline(orientation.target[k], color=f"C{k}", ls="--", lw=0.9, label=f"{name} target")
    ax.set_ylabel("angle [rad]")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    err = orientation.error(q)
    ex.semilogy(t, np.maximum(err, ERROR_FLOOR), "k", lw=1.2, label="rotation angle from the target")
    if tolerance is not None:
        ex.axhline(tolerance, color="C3", ls="--", lw=1, label=f"orientation tolerance {tolerance:g} rad")
    ex.set_ylabel(f"orientation error [rad] (floor {ERROR_FLOOR:g})")
    ex.set_xlabel("t [s]")
    ex.grid(True, which="both", alpha=0.3)
    ex.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    return _save(fig, path)


def plot_run(spec: RobotSpec, name: str, sig, p, wall, T_min, T_max, out_dir: Path,
             fmt: str = "png", metrics: Mapping[str, Any] | None = None,
             tolerances: Mapping[str, float] | None = None) -> dict[str, Path]:
    """Every plot of one run; metrics (for the tension zooms on the verdicts' events) and tolerances (the
    orientation tolerance line) are optional."""
    out_dir = Path(out_dir)
    plots = {
        "path": plot_path(spec, sig, p, wall, f"{name}: {task_point_name(spec)} path"
                          + (" over the field" if spec.space == 2 else ""), out_dir / f"{name}_path.{fmt}"),
        "gamma": plot_gamma(sig, f"{name}: gamma intervals", out_dir / f"{name}_gamma.{fmt}"),
        "tensions": plot_tensions(sig, T_min, T_max, f"{name}: cable tensions", out_dir / f"{name}_tensions.{fmt}",
                                  metrics),
        "energy": plot_energy(sig, f"{name}: energies", out_dir / f"{name}_energy.{fmt}"),
    }
    orientation = orientation_of(spec.kind, _field_values(spec, p))
    if orientation is not None:
        plots["orientation"] = plot_orientation(orientation, sig, f"{name}: platform orientation",
                                                out_dir / f"{name}_orientation.{fmt}",
                                                None if tolerances is None else tolerances.get("orientation"))
    return plots


def plot_energy_drift(spec: RobotSpec, results, out_dir: Path, fmt: str = "png") -> dict[str, Path]:
    """For the long runs: |E(t) - E(0)| of the stored energy on a log scale for those with ideal sensors and no
    wall (the paper's discrete law drifts, the energy books and guard do not), and the energy the guard
    removed over time, one panel per run (each on its own time axis: a 600-s run is not squeezed into the
    first sixth of a 3600-s one)."""
    long_runs = [r for r in results if r.scenario.duration >= LONG_RUN]
    ideal = [r for r in long_runs if r.scenario.wall is None and r.scenario.ideal_io and r.scenario.mismatch is None]
    out: dict[str, Path] = {}
    floor = 1e-16
    if ideal:
        fig, ax = plt.subplots(figsize=(8, 4.2))
        for i, r in enumerate(ideal):
            idx = thin_index(len(r.signals["t"]))
            t, E = r.signals["t"][idx], r.signals["E_stored"][idx]
            ax.semilogy(t, np.maximum(np.abs(E - r.signals["E_stored"][0]), floor), color=f"C{i}", lw=1,
                        label=r.scenario.name)
        ax.set_ylabel("|E(t) - E(0)| [J]")
        ax.set_xlabel("t [s]")
        ax.set_title(f"{spec.name}: drift of the stored energy, ideal sensors (floor {floor:g} J)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="center right")
        fig.tight_layout()
        out["stored energy drift"] = _save(fig, Path(out_dir) / f"energy_drift.{fmt}")
    if long_runs:
        out["energy removed by the guard"] = _plot_energy_removed(spec, long_runs, floor,
                                                                  Path(out_dir) / f"energy_removed.{fmt}")
    return out


def _plot_energy_removed(spec: RobotSpec, runs, floor: float, path: Path) -> Path:
    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 1.2 + 1.7 * len(runs)), squeeze=False)
    for i, (ax, r) in enumerate(zip(axes[:, 0], runs)):
        idx = thin_index(len(r.signals["t"]))
        ax.semilogy(r.signals["t"][idx], np.maximum(r.signals["E_removed_total"][idx], floor), color=f"C{i % 10}",
                    lw=1)
        total = float(r.signals["E_removed_total"][-1])
        ax.set_title(f"{r.scenario.name} ({r.scenario.duration:g} s): {total:.3g} J in all", fontsize=9)
        ax.set_ylabel("removed [J]", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{spec.name}: what the energy guard took out, total so far (floor {floor:g} J)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


# Sweep plot: worst-case metrics of every run against each swept parameter.
SWEEP_METRICS = (("tension_min", "T min [N]"), ("tension_max", "T max [N]"),
                 ("passivity_margin", "largest energy rise [J]"),
                 ("tracking_error_rms_last_revolution", "RMS tracking, last rev. [m]"))
SWEEP_PARAMS = (("gamma", "gamma"), ("wall_k", "wall k [N/m]"), ("wall_d", "wall d [N s/m]"),
                ("start_offset", "start offset [m]"))


def plot_sweep(sweep: dict, T_min: float, T_max: float, out_dir: Path, fmt: str = "png") -> Path | None:
    runs = sweep.get("runs_detail") or []
    if not runs:
        return None
    starts = np.array([r["start_position"] for r in runs], dtype=float)
    centre = starts.mean(axis=0)
    columns = {"gamma": [r["gamma"] for r in runs], "wall_k": [r["wall_k"] for r in runs],
               "wall_d": [r["wall_d"] for r in runs], "start_offset": list(np.linalg.norm(starts - centre, axis=1))}
    params = [(k, label) for k, label in SWEEP_PARAMS if all(v is not None for v in columns[k])]
    fig, axes = plt.subplots(len(SWEEP_METRICS), len(params), figsize=(3.1 * len(params), 2.4 * len(SWEEP_METRICS)),
                             squeeze=False, sharex="col")
    failed = np.array([not r["passed"] for r in runs])
    for i, (metric, mlabel) in enumerate(SWEEP_METRICS):
        y = np.array([np.nan if r["metrics"].get(metric) is None else r["metrics"][metric] for r in runs])
        for j, (key, plabel) in enumerate(params):
            ax = axes[i][j]
            x = np.array(columns[key], dtype=float)
            ax.scatter(x[~failed], y[~failed], s=12, color="C0", label="met its verdicts")
            if failed.any():
                ax.scatter(x[failed], y[failed], s=18, color="C3", marker="x", label="missed")
            if metric == "tension_min":
                ax.axhline(T_min, color="k", ls="--", lw=0.8)
            if metric == "tension_max":
                ax.axhline(T_max, color="k", ls="--", lw=0.8)
            if j == 0:
                ax.set_ylabel(mlabel, fontsize=8)
            if i == len(SWEEP_METRICS) - 1:
                ax.set_xlabel(plabel, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
    fig.suptitle(f"sweep around {sweep['base']}: {sweep['runs']} runs (seed {sweep['seed']}), "
                 f"{sweep['failed']} missed their verdicts", fontsize=10)
    fig.tight_layout()
    return _save(fig, Path(out_dir) / f"sweep.{fmt}")
