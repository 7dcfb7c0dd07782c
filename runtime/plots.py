"""PNG plots of one run, mirroring the paper's figures (matplotlib, Agg: no display needed).

- path: end-effector trajectory over the task-space field and the circle (Fig. 5-6; with the wall, Fig. 11);
- gamma: the three gamma intervals over time and the gamma used (Fig. 7-8);
- tensions: every cable tension with its limits (Fig. 9-10; with the wall, Fig. 12);
- energy: robot, flywheel, wall and stored energy (Fig. 13).
"""
from __future__ import annotations

import gc
from pathlib import Path

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402

from pvfc.modeling.controller import unpack_parameters  # noqa: E402
from pvfc.modeling.fields import field_class  # noqa: E402
from pvfc.modeling.plant import wall_values  # noqa: E402
from pvfc.modeling.spec import RobotSpec  # noqa: E402
from pvfc.modeling.variables import GAMMA_UNBOUNDED, parameter_size  # noqa: E402

# No software, date or random ids in the files, so the same run writes the same bytes.
PLOT_FORMATS = ("png", "svg", "pdf")
_METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
             "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}}
matplotlib.rcParams["svg.hashsalt"] = "pvfc"
PLOT_KINDS = ("path", "gamma", "tensions", "energy")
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


def plot_path(spec: RobotSpec, sig, p, wall, title: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 5.6))
    x, y = sig["x"], sig["y"]
    path_pts = field_class(spec.field.kind).path_points(
        {v: float(np.asarray(p)[i]) for i, v in _field_indices(spec)}, 400)
    pad = 0.25
    # limits from the finite samples only: a diverged run ends in NaN, which matplotlib refuses as a limit
    finite = np.isfinite(x) & np.isfinite(y)
    pts = np.vstack([path_pts, np.column_stack([x[finite], y[finite]])])
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 21), np.linspace(lo[1], hi[1], 21))
    pts = np.vstack([gx.ravel(), gy.ravel()])
    V = np.array(task_field(spec).map(pts.shape[1])(pts, p))
    ax.quiver(gx, gy, V[0].reshape(gx.shape), V[1].reshape(gx.shape), color="0.6", width=0.003)
    closed = np.vstack([path_pts, path_pts[:1]])
    ax.plot(closed[:, 0], closed[:, 1], "k--", lw=1, label="desired path")
    ax.plot(x, y, "C0", lw=1.5, label="end effector")
    ax.plot(x[0], y[0], "o", color="C2", label="start")
    ax.plot(x[-1], y[-1], "s", color="C3", label="end")
    w = wall_values(wall)
    if w["wall_enabled"] > 0.5:
        nx, ny, off = w["wall_nx"], w["wall_ny"], w["wall_offset"]
        n = np.array([nx, ny]) / np.hypot(nx, ny)
        t = np.array([-n[1], n[0]])
        base = n * off
        s = np.linspace(-3, 3, 2)
        ax.plot(base[0] + s * t[0], base[1] + s * t[1], color="C1", lw=2, label="wall")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def _field_indices(spec: RobotSpec):
    from pvfc.modeling.variables import parameter_slices

    sl = parameter_slices(spec)
    return [(sl[fp.name].start, fp.name) for fp in field_class(spec.field.kind).params]


def _finite(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[np.abs(a) >= GAMMA_UNBOUNDED * 0.5] = np.nan
    return a


def _gamma_panel(ax, sig, mask, log: bool) -> None:
    t = sig["t"][mask]
    lo, hi = _finite(sig["gamma_min"][mask]), _finite(sig["gamma_max"][mask])
    big = 1e3 if log else 1e6
    ax.fill_between(t, np.nan_to_num(lo, nan=-big), np.nan_to_num(hi, nan=big), where=lo <= hi,
                    color="C0", alpha=0.15, label="exact box interval")
    ax.plot(t, lo, "C0", lw=1)
    ax.plot(t, hi, "C0", lw=1)
    for key, color, style, label in (("gamma_ball", "C2", "--", "inscribed-ball interval"),
                                     ("gamma_paper", "C3", ":", "paper's eq. (34) interval")):
        g = _finite(sig[key][mask])
        ax.plot(t, g[:, 0], color=color, lw=1.4, ls=style, label=label)
        ax.plot(t, g[:, 1], color=color, lw=1.4, ls=style)
    ax.plot(t, sig["gamma"][mask], "k", lw=1.5, label="gamma used")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("gamma")
    if log:
        # The intervals widen by orders of magnitude once q' aligns with V (R qbar' -> 0): symlog keeps
        # both the start and the converged phase readable.
        ax.set_yscale("symlog", linthresh=10.0)
        ax.set_ylim(-1e3, 1e3)


def plot_gamma(sig, title: str, path: Path) -> Path:
    """Left: the first 0.1 s on a linear scale (the paper's point: gamma = 5 is outside the box at the
    start, the adaptive gain is clamped into it, the ball interval inside the box, eq. (34) around it);
    right: the whole run."""
    t = sig["t"]
    fig, (zx, ax) = plt.subplots(1, 2, figsize=(11, 4), width_ratios=(1, 1.4))
    head = t <= t[0] + ZOOM
    _gamma_panel(zx, sig, head, log=False)
    g_used = sig["gamma"][head]
    box = np.concatenate([_finite(sig["gamma_min"][head]), _finite(sig["gamma_max"][head]), g_used])
    box = box[np.isfinite(box)]
    if box.size:
        lo, hi = float(box.min()), float(box.max())
        pad = 0.15 * max(hi - lo, 1.0)
        zx.set_ylim(lo - pad, hi + pad)
    zx.set_title(f"first {ZOOM:g} s")
    _gamma_panel(ax, sig, np.ones(t.size, dtype=bool), log=True)
    ax.set_title("whole run (symlog)")
    fig.suptitle(title)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return _save(fig, path)


def plot_tensions(sig, T_min, T_max, title: str, path: Path) -> Path:
    t, T = sig["t"], sig["T"]
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(T.shape[1]):
        ax.plot(t, T[:, i], lw=1, label=f"T{i + 1}")
    for value, name in ((np.min(T_min), "T_min"), (np.max(T_max), "T_max")):
        ax.axhline(value, color="k", ls="--", lw=1)
        ax.annotate(name, (t[-1], value), fontsize=8, ha="right", va="bottom")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tension [N]")
    ax.set_title(title)
    # outside the axes: a legend never hides a limit line
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    return _save(fig, path)


def plot_energy(sig, title: str, path: Path) -> Path:
    t = sig["t"]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, height_ratios=(2, 1))
    ax.plot(t, sig["E_robot"], label="robot kinetic")
    ax.plot(t, sig["E_flywheel"], label="flywheel m_f |q_f'|^2 / 2")
    ax.plot(t, sig["E_wall"], label="wall potential")
    ax.plot(t, sig["E_stored"], "k", lw=1.5, label="stored total")
    ax.set_ylabel("energy [J]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    rise = sig["E_stored"] - sig["E_stored"][0]
    ax2.plot(t, rise * 1e3, "k", lw=1)
    ax2.axhline(0.0, color="0.5", lw=0.8)
    ax2.set_ylabel("stored - initial [mJ]")
    ax2.set_xlabel("t [s]")
    return _save(fig, path)


def plot_run(spec: RobotSpec, name: str, sig, p, wall, T_min, T_max, out_dir: Path,
             fmt: str = "png") -> dict[str, Path]:
    out_dir = Path(out_dir)
    return {
        "path": plot_path(spec, sig, p, wall, f"{name}: end-effector path over the field",
                          out_dir / f"{name}_path.{fmt}"),
        "gamma": plot_gamma(sig, f"{name}: gamma intervals", out_dir / f"{name}_gamma.{fmt}"),
        "tensions": plot_tensions(sig, T_min, T_max, f"{name}: cable tensions",
                                  out_dir / f"{name}_tensions.{fmt}"),
        "energy": plot_energy(sig, f"{name}: energies", out_dir / f"{name}_energy.{fmt}"),
    }


# Runs at least this long get the energy-drift comparison.
LONG_RUN = 300.0


def plot_energy_drift(spec: RobotSpec, results, out_dir: Path, fmt: str = "png") -> dict[str, Path]:
    """For the long runs: |E(t) - E(0)| of the stored energy on a log scale for those with ideal sensors and no
    wall (the paper's discrete law drifts, the energy books and guard do not), and the energy the guard
    removed over time for all of them."""
    long_runs = [r for r in results if r.scenario.duration >= LONG_RUN]
    ideal = [r for r in long_runs if r.scenario.wall is None and r.scenario.ideal_io and r.scenario.mismatch is None]
    out: dict[str, Path] = {}
    floor = 1e-16
    if ideal:
        fig, ax = plt.subplots(figsize=(8, 4.2))
        for i, r in enumerate(ideal):
            t, E = r.signals["t"], r.signals["E_stored"]
            ax.semilogy(t, np.maximum(np.abs(E - E[0]), floor), color=f"C{i}", lw=1, label=r.scenario.name)
        ax.set_ylabel("|E(t) - E(0)| [J]")
        ax.set_xlabel("t [s]")
        ax.set_title(f"{spec.name}: drift of the stored energy, ideal sensors (floor {floor:g} J)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="center right")
        fig.tight_layout()
        out["stored energy drift"] = _save(fig, Path(out_dir) / f"energy_drift.{fmt}")
    if long_runs:
        fig, ax = plt.subplots(figsize=(8, 4.2))
        for i, r in enumerate(long_runs):
            ax.semilogy(r.signals["t"], np.maximum(r.signals["E_removed_total"], floor), color=f"C{i % 10}",
                        lw=1, label=r.scenario.name)
        ax.set_ylabel("energy removed by the guard, total [J]")
        ax.set_xlabel("t [s]")
        ax.set_title(f"{spec.name}: what the energy guard took out (floor {floor:g} J)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
        fig.tight_layout()
        out["energy removed by the guard"] = _save(fig, Path(out_dir) / f"energy_removed.{fmt}")
    return out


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
