"""`pvfc workspace`: the workspace map of a spec (modeling.workspace) as a plot and a JSON summary."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pvfc.paths import output_dir


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("build/workspace"), help="output directory")
    p.add_argument("--grid", type=int, default=41, help="grid points per side (default 41)")
    p.add_argument("--plot-format", choices=("png", "svg", "pdf"), default="png")


def margin_name(spec) -> str:
    """What the map shows: the margin of holding the robot at rest (under gravity: holding its weight)."""
    return "tension margin holding the weight" if spec.has_gravity else "zero-wrench tension margin"


def plot(spec, wm, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import patheffects

    from pvfc.runtime.plots import _save

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 6.0), width_ratios=(1.2, 1))
    X, Y = np.meshgrid(wm.xs, wm.ys)
    levels = np.linspace(0.0, max(float(np.nanmax(wm.margin)), 1e-6), 11)
    cf = ax.contourf(X, Y, np.where(wm.margin > 0, wm.margin, np.nan), levels=levels, cmap="viridis")
    fig.colorbar(cf, ax=ax, label=f"{margin_name(spec)} [N]")
    if np.nanmin(wm.margin) < 0 < np.nanmax(wm.margin):
        ax.contour(X, Y, wm.margin, levels=[0.0], colors="C3", linewidths=1.5)
    lost = np.where(wm.margin <= 0, 1.0, np.nan)
    ax.contourf(X, Y, lost, levels=[0.5, 1.5], colors=["0.85"])
    closed = np.vstack([wm.path, wm.path[:1]])
    # white over the colour map, with a dark outline so its legend entry shows on the legend's white too
    ax.plot(closed[:, 0], closed[:, 1], "w--", lw=1.5, label="path",
            path_effects=[patheffects.Stroke(linewidth=3.0, foreground="0.15"), patheffects.Normal()])
    for a, b in zip(wm.anchors, wm.attachments):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.3", lw=0.8)
    ax.plot(wm.anchors[:, 0], wm.anchors[:, 1], "k^", ms=7, label="cable anchors")
    for i, a in enumerate(wm.anchors):
        ax.annotate(str(i + 1), a, textcoords="offset points", xytext=(4, 4), fontsize=8)
    body = "platform at the start" if spec.parallel else "arm at the start"
    ax.plot(wm.links[:, 0], wm.links[:, 1], "o-", color="C1", lw=2, ms=4, label=body)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{spec.name}: wrench closure (grey: lost, blank: unreachable)")
    # below the map, not over it: a legend inside would hide an anchor or part of the path
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, frameon=False)
    s = np.linspace(0.0, 360.0, wm.path.shape[0], endpoint=False)
    bx.fill_between(s, wm.gamma_lo, wm.gamma_hi, where=wm.gamma_lo <= wm.gamma_hi, color="C0", alpha=0.25,
                    label="exact box interval")
    bx.plot(s, wm.gamma_lo, "C0", lw=1)
    bx.plot(s, wm.gamma_hi, "C0", lw=1)
    bx.axhline(spec.controller.gamma, color="k", lw=1.2, label=f"gamma = {spec.controller.gamma:g} (spec)")
    lo, hi = wm.gamma_range
    if lo <= hi:
        bx.axhspan(lo, hi, color="C2", alpha=0.2, label=f"fixed gamma inside everywhere: [{lo:.3g}, {hi:.3g}]")
    finite = np.concatenate([wm.gamma_lo, wm.gamma_hi])
    finite = finite[np.abs(finite) < 1e29]
    if finite.size:
        span = float(finite.max() - finite.min()) or 1.0
        bx.set_ylim(finite.min() - 0.1 * span, finite.max() + 0.1 * span)
    bx.set_xlabel("position along the path [deg from its first point]")
    bx.set_ylabel("gamma")
    bx.set_title("gamma inside the box, from rest on the path")
    bx.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False)
    fig.tight_layout()
    return _save(fig, path)


def run(args: argparse.Namespace) -> int:
    from pvfc.modeling.controller import Controller
    from pvfc.modeling.spec import SpecError, load_spec
    from pvfc.modeling.workspace import workspace_map

    if args.grid < 3 or args.grid > 400:
        raise SpecError(f"--grid must be from 3 to 400, got {args.grid}")
    spec = load_spec(args.robot)
    out = output_dir(args.out, "--out")
    wm = workspace_map(spec, Controller(spec), grid=args.grid)
    figure = plot(spec, wm, out / f"{spec.name}_workspace.{args.plot_format}")
    lo, hi = wm.gamma_range
    summary = {"robot": spec.name, "grid": args.grid,
               "path_margin_min": float(np.nanmin(wm.path_margin)),
               "path_margin_argmin": [float(v) for v in wm.path[int(np.nanargmin(wm.path_margin))]],
               "gamma_fixed_range_on_path": [lo, hi] if lo <= hi else None,
               "grid_points_with_closure": int(np.sum(wm.margin > 0)),
               "grid_points_reached": int(np.sum(np.isfinite(wm.margin)))}
    (out / f"{spec.name}_workspace.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(f"{spec.name}: {margin_name(spec)} along the path >= {summary['path_margin_min']:.3f} N "
          f"(smallest at ({', '.join(f'{v:.3f}' for v in summary['path_margin_argmin'])}) m); "
          + (f"a fixed gamma in [{lo:.3g}, {hi:.3g}] keeps the box from a start at rest anywhere on the path"
             if lo <= hi else "no fixed gamma keeps the box from every start on the path (gamma_mode = adaptive "
             "clamps it)"))
    print(f"wrote {figure} and {out / (spec.name + '_workspace.json')}")
    return 0
