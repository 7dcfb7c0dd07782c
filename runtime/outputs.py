"""What `pvfc verify` writes: summary.json, <scenario>.csv and report.md (rendering returns strings).

No timings in these files (they go to timing.json), so the same run writes the same bytes.
"""
from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from pvfc.codegen.generate import banner
from pvfc.modeling import interface as itf
from pvfc.modeling.spec import RobotSpec

from .run import ScenarioResult

# Keys summary.json promises (docs/verify.md), first in every scenario entry.
SUMMARY_KEYS = ("tension_min", "tension_max", "tension_violations", "energy_initial", "energy_max",
                "energy_final", "tracking_error_final", "passed")
TIMING_KEYS = ("wall_time", "real_time_factor")


def number_text(value: Any, fmt: str) -> str:
    """`fmt % value`, or "n/a" for a metric a diverged run left undefined (None in summary.json, or NaN)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return fmt % value


def template_env() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("pvfc.runtime", "templates"),
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["num"] = number_text
    return env


# Signals of a run that are not controller outputs (runtime.analysis and the collector), in CSV order; the
# task point's z only on a spatial robot (SPATIAL_COLUMNS).
DERIVED_COLUMNS = (("x", "1", "m"), ("y", "1", "m"), ("z", "1", "m"), ("E_robot", "1", "J"), ("E_wall", "1", "J"),
                   ("E_stored", "1", "J"), ("E_removed_total", "1", "J"), ("path_distance", "1", "m"),
                   ("alignment", "1", "1"))
SPATIAL_COLUMNS = ("z",)


def _names(name: str, width: int) -> list[str]:
    if width == 1:
        return [name]
    if width == 2 and name.startswith("gamma_"):  # an interval
        return [f"{name}_lo", f"{name}_hi"]
    return [f"{name}{i + 1}" for i in range(width)]


def csv_layout(spec: RobotSpec) -> list[tuple[str, int]]:
    """(signal, width) per CSV block: time, the joint state, every controller output port of
    modeling.interface (status last), then the derived signals."""
    dims = {"1": 1, "2": 2, "nq": spec.nq, "nt": spec.nt, "nf": spec.nf}
    ports = [p for p in itf.output_ports() if not p.flags]
    flags = [p for p in itf.output_ports() if p.flags]
    return ([("t", 1), ("q", spec.nq), ("dq", spec.nq)] + [(p.name, dims[p.size]) for p in ports]
            + [(name, dims[size]) for name, size, _ in DERIVED_COLUMNS
               if spec.space == 3 or name not in SPATIAL_COLUMNS]
            + [(p.name, 1) for p in flags])


def csv_columns(spec: RobotSpec) -> list[str]:
    return [col for name, width in csv_layout(spec) for col in _names(name, width)]


def csv_text(spec: RobotSpec, result: ScenarioResult) -> str:
    s = result.signals
    layout = csv_layout(spec)
    table = np.hstack([np.asarray(s[name], dtype=float).reshape(len(s["t"]), width) for name, width in layout])
    buf = io.StringIO()
    every = f"; every {result.record_every}th sample" if result.record_every > 1 else ""
    buf.write(f"# {banner(spec)}; scenario {result.scenario.name}{every}\n")
    buf.write(",".join(csv_columns(spec)) + "\n")
    fmt = ["%.10g"] * (table.shape[1] - 1) + ["%d"]
    np.savetxt(buf, table, fmt=fmt, delimiter=",")
    return buf.getvalue()


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/Inf -> None, numpy scalars -> Python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def scenario_entry(result: ScenarioResult) -> dict[str, Any]:
    m = {k: v for k, v in result.metrics.items() if k not in TIMING_KEYS}
    entry = {k: m[k] for k in SUMMARY_KEYS if k in m}
    entry["passed"] = result.passed
    entry["description"] = result.scenario.description
    entry["expect"] = list(result.scenario.expect)
    entry["verdicts"] = result.verdicts
    names = ("passivity", "tracking", "energy_drift", "energy_growth") + (
        ("orientation",) if "orientation_error_final" in m else ())  # only a platform has an orientation
    entry["tolerances"] = {name: result.tolerances.get(name, result.scenario.tolerance(name)) for name in names}
    entry["record_every"] = result.record_every
    entry["duration"] = result.scenario.duration
    entry["period"] = result.scenario.period
    entry["init_status"] = result.init_status
    entry.update({k: v for k, v in m.items() if k not in entry})
    return entry


def summary(spec: RobotSpec, results: list[ScenarioResult], backend: str, plant: str, source: str,
            sweep: dict | None = None) -> dict[str, Any]:
    out = {
        "generator": banner(spec), "robot": spec.name, "backend": backend, "plant": plant,
        "scenario_file": source, "all_passed": all(r.passed for r in results),
        "scenarios": {r.scenario.name: scenario_entry(r) for r in results},
    }
    if sweep is not None:
        out["sweep"] = sweep
    return _clean(out)


def summary_text(data: dict[str, Any]) -> str:
    return json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n"


class _ScenarioView:
    def __init__(self, name: str, entry: dict, plots: dict[str, Path], out_dir: Path):
        self.name = name
        self.m = _Attr(entry)
        self.description = entry["description"]
        self.expect = entry["expect"]
        self.passed = entry["passed"]
        self.verdicts = entry["verdicts"]
        self.record_every = entry.get("record_every", 1)
        self.has_orientation = "orientation_error_final" in entry  # a platform
        self.plots = [(k, Path(p).relative_to(out_dir).as_posix() if Path(p).is_absolute() else Path(p).name)
                      for k, p in plots.items()]

    @staticmethod
    def interval(iv) -> str:
        lo, hi = (math.nan if v is None else v for v in iv)
        if math.isnan(lo) or math.isnan(hi):
            return "n/a"
        if lo > hi:
            return "empty"
        def fmt(v: float) -> str:
            return "-inf" if v <= -1e29 else "+inf" if v >= 1e29 else f"{v:.4g}"

        return f"[{fmt(lo)}, {fmt(hi)}]"

    @staticmethod
    def number(v) -> str:
        return number_text(v, "%.6f")


class _Attr:
    def __init__(self, d: dict):
        self._d = d

    def __getattr__(self, name: str):
        try:
            return self._d[name]
        except KeyError as exc:
            raise AttributeError(name) from exc


def render_report(spec: RobotSpec, data: dict[str, Any], plots: dict[str, dict[str, Path]], out_dir: Path) -> str:
    out_dir = Path(out_dir).resolve()
    views = [_ScenarioView(name, entry, {k: Path(p).resolve() for k, p in plots.get(name, {}).items()}, out_dir)
             for name, entry in data["scenarios"].items()]
    sweep = data.get("sweep")
    sweep_view = None
    if sweep is not None:
        sweep_view = dict(sweep)
        sweep_view["worst_rows"] = [dict(metric=k, **v) for k, v in sweep["worst"].items()
                                    if v.get("value") is not None]
    drift_plots = [(kind, Path(p).name) for kind, p in plots.get("energy drift", {}).items()]
    sweep_plot = Path(plots["sweep"]["sweep"]).name if "sweep" in plots else None
    orientation = any(v.has_orientation for v in views)
    return template_env().get_template("report.md.j2").render(orientation=orientation,
        banner=data["generator"], robot=spec.name, description=spec.description, backend=data["backend"],
        plant=data["plant"], scenario_source=data["scenario_file"], scenarios=views,
        all_passed=data["all_passed"], sweep=sweep_view, drift_plots=drift_plots, sweep_plot=sweep_plot)
