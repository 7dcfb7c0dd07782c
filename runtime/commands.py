"""`pvfc verify`: co-simulate the controller against the plant in every scenario, check the verdicts,
write summary.json, one CSV per scenario, PNG plots and report.md. Exit status 1 when a scenario
misses its expected verdict (so users can gate their CI on it), 2 on a bad spec or scenario file."""
from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from pvfc.buildcache import default_cache_dir
from pvfc.modeling.spec import SpecError, load_spec
from pvfc.paths import output_dir

from .run import BACKENDS, PLANTS, Runner, RunOptions
from .scenario import default_scenario_path, load_scenarios
from .verdicts import VERDICTS

DEFAULT_OUT = Path("build/verify")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})")
    p.add_argument("--scenarios", type=Path, default=None, metavar="FILE",
                   help="scenario file (default: <robot>_scenarios.toml next to the spec)")
    p.add_argument("--scenario", action="append", default=None, metavar="NAME",
                   help="run only this scenario (repeatable; default: all of the file)")
    p.add_argument("--backend", choices=BACKENDS, default="fmu",
                   help="controller: the controller FMU through fmpy (fmu, the default) or the generated C "
                        "through ctypes (c)")
    p.add_argument("--plant", choices=PLANTS, default="c",
                   help="plant RK4 step: compiled C (c, the default), CasADi in process (casadi) or the plant "
                        "FMU (fmu)")
    p.add_argument("--fmu", type=Path, default=None, metavar="FILE",
                   help="controller FMU for --backend fmu (default: built from the spec)")
    p.add_argument("--sweep", type=int, default=0, metavar="N",
                   help="also run N Monte-Carlo runs around the scenario file's [sweep] base")
    p.add_argument("--seed", type=int, default=0, help="seed of the sweep (default 0)")
    p.add_argument("--sweep-run", type=int, action="append", default=None, metavar="RUN_SEED",
                   help="rerun one sweep run from its seed (as listed in summary.json) with full outputs")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the sweep's runs on a Dask cluster: a scheduler address (tcp://host:8786), or 'local' "
                        "for a LocalCluster of --jobs worker processes (needs pvfc[dask])")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes for the sweep (default: CPU count; 1 = serial)")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    p.add_argument("--plot-format", choices=("png", "svg", "pdf"), default="png",
                   help="file format of the plots (default: png)")
    p.add_argument("--csv-every", type=int, default=None, metavar="N",
                   help="keep every N-th sample for the CSV and the plots (default: every sample up to "
                        "20,001 samples, then thinned to about 20,000 rows; metrics always use every sample)")
    p.add_argument("--no-csv", action="store_true", help="write no <scenario>.csv")
    p.add_argument("--quiet", action="store_true", help="no progress bars or table (CI)")
    p.add_argument("--list", action="store_true", help="list the scenarios and the known verdicts, then exit")
    p.add_argument("--build-dir", type=Path, default=None,
                   help="the build cache (default: $PVFC_BUILD_CACHE, else ~/.cache/pvfc)")
    p.add_argument("--cc", default="cc", help="C compiler (default: cc)")


def _progress(total: int, desc: str, quiet: bool, unit: str = "step"):
    from tqdm import tqdm

    # delay: only runs longer than a second show a bar; runs of a sweep are counted in whole numbers. A bar
    # only on a terminal: in a log file each redraw would be one more long line.
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=unit == "step", delay=1.0,
                disable=quiet or not sys.stderr.isatty(), leave=False, file=sys.stderr)


# the results table: (heading, summary key, format); each column as wide as its widest cell
TABLE_COLUMNS = (("T min", "tension_min", ".4f"), ("T max", "tension_max", ".4f"),
                 ("viol.", "tension_violations", "d"), ("E init", "energy_initial", ".6f"),
                 ("E max", "energy_max", ".6f"), ("E final", "energy_final", ".6f"),
                 ("rise", "passivity_margin", ".2e"), ("track.", "tracking_error_final", ".2e"))


def table_text(data: dict) -> str:
    def cell(s: dict, key: str, fmt: str) -> str:
        return format(s[key], fmt) if s[key] is not None else "n/a"  # a diverged run's metrics are None

    names = list(data["scenarios"])
    cells = [[cell(s, key, fmt) for _, key, fmt in TABLE_COLUMNS] for s in data["scenarios"].values()]
    name_w = max([len("scenario"), *map(len, names)])
    widths = [max([len(head), *(len(row[j]) for row in cells)]) for j, (head, _, _) in enumerate(TABLE_COLUMNS)]
    head = " ".join([f"{'scenario':<{name_w}}", *(f"{h:>{w}}" for (h, _, _), w in zip(TABLE_COLUMNS, widths))])
    head += "  verdict"
    rows = [head, "-" * len(head)]
    for name, row, s in zip(names, cells, data["scenarios"].values()):
        rows.append(" ".join([f"{name:<{name_w}}", *(f"{c:>{w}}" for c, w in zip(row, widths))])
                    + f"  {'pass' if s['passed'] else 'FAIL'} ({', '.join(s['expect'])})")
    return "\n".join(rows)


def _list(sf) -> int:
    print(f"scenarios in {sf.source}:")
    for s in sf.scenarios:
        print(f"  {s.name}: {s.description}\n      expect: {', '.join(s.expect)}")
    print("verdicts:")
    for v in VERDICTS.values():
        print(f"  {v.name!r}: {v.meaning}")
    return 0


def run(args: argparse.Namespace) -> int:
    from pvfc.codegen.cbuild import BuildError

    from .backends import BackendError
    from .fmi import FmiError

    try:
        return _run(args)
    except (BackendError, FmiError, BuildError) as exc:
        print(f"pvfc verify: error: {exc}", file=sys.stderr)
        return 2


def _design_check(spec, scenarios, quiet: bool, source: str) -> None:
    """Refuse an Ebar at or below the field energy on the path or at a scenario's start. An error at a
    scenario's start names the scenario and its file (its overrides are at fault), one on the path the spec."""
    from pvfc.modeling.checks import DesignError, design_report

    starts = [(sc.name, sc.initial_state(spec)[0], sc.parameter_vector(spec)) for sc in scenarios]
    report = design_report(spec, starts=starts)
    if not quiet:
        print(report.text())
    names = {sc.name for sc in scenarios}
    at_start = [e for e in report.errors if e.split(" ")[:1] == ["start"] and e.split(" ")[1] in names]
    if at_start and len(at_start) == len(report.errors):
        raise DesignError(f"{source}: " + "; ".join(f"scenario.{e.split(' ')[1]}: {e}" for e in at_start))
    report.raise_if_failed()


def check_options(args: argparse.Namespace) -> None:
    """Refuse bad option values before any work (SpecError: exit status 2 with the option and the value)."""
    if args.sweep < 0:
        raise SpecError(f"--sweep must be >= 0, got {args.sweep}")
    if args.seed < 0:
        raise SpecError(f"--seed must be >= 0 (a numpy SeedSequence entropy), got {args.seed}")
    for seed in args.sweep_run or ():
        if seed < 0:
            raise SpecError(f"--sweep-run must be a run seed >= 0 as listed in summary.json, got {seed}")
    if args.jobs is not None and args.jobs < 1:
        raise SpecError(f"--jobs must be >= 1, got {args.jobs}")
    if args.dask is not None and not args.sweep:
        raise SpecError("--dask runs a sweep's runs: give --sweep N")
    if args.csv_every is not None and args.csv_every < 1:
        raise SpecError(f"--csv-every must be >= 1, got {args.csv_every}")
    if args.fmu is not None:
        if args.backend != "fmu":
            raise SpecError(f"--fmu {args.fmu} needs --backend fmu, got --backend {args.backend}")
        if not Path(args.fmu).is_file():
            raise SpecError(f"--fmu {args.fmu}: no such file")


def _run(args: argparse.Namespace) -> int:
    from . import outputs
    from .plots import plot_energy_drift, plot_run, plot_sweep

    check_options(args)
    spec = load_spec(args.robot)
    path = args.scenarios or default_scenario_path(spec, args.robot)
    sf = load_scenarios(spec, path)
    if args.list:
        return _list(sf)
    selected = sf.select(args.scenario)
    if args.sweep_run:
        from . import sweep as sw

        if sf.sweep is None:
            raise SpecError(f"{sf.source}: --sweep-run needs a [sweep] table in the scenario file")
        base = sf.select([sf.sweep.base])[0]
        check = sw.field_energy_check(spec, base)
        runs = [sw.draw_scenario(spec, base, sf.sweep, seed, check) for seed in args.sweep_run]
        selected = (selected if args.scenario else []) + runs
    _design_check(spec, selected, args.quiet, sf.source)
    out = output_dir(args.out, "--out")
    build_dir = output_dir(args.build_dir, "--build-dir") if args.build_dir else default_cache_dir()
    options = RunOptions(backend=args.backend, plant=args.plant, build_dir=build_dir.resolve(),
                         cc=args.cc, fmu_path=args.fmu, record_every=args.csv_every)
    runner = Runner(spec, options)
    runner.prepare(selected)
    results, plots, timing = [], {}, {}
    for sc in selected:
        with _progress(sc.n_steps, sc.name, args.quiet) as bar:
            res = runner.run(sc, bar.update)
        results.append(res)
        timing[sc.name] = {"wall_time": res.metrics["wall_time"], "real_time_factor": res.metrics["real_time_factor"],
                           "simulated": sc.duration}
        if not args.no_csv:
            (out / f"{sc.name}.csv").write_text(outputs.csv_text(spec, res), encoding="utf-8")
        if not args.no_plots:
            T_min, T_max = runner.analyzer.limits(res.p)
            plots[sc.name] = plot_run(spec, sc.name, res.signals, res.p, res.wall, T_min, T_max, out,
                                      args.plot_format, res.metrics, res.tolerances)
        # the kept samples are written: keep only what the cross-scenario energy plot needs
        res.signals = {key: res.signals[key] for key in ("t", "E_stored", "E_removed_total")}
    if not args.no_plots:
        drift = plot_energy_drift(spec, results, out, args.plot_format)
        if drift:
            plots["energy drift"] = drift

    sweep_data = None
    if args.sweep:
        sweep_data = _run_sweep(spec, sf, selected, options, args)
        if not args.no_plots:
            sweep_plot = plot_sweep(sweep_data, float(min(spec.T_min)), float(max(spec.T_max)), out,
                                    args.plot_format)
            if sweep_plot is not None:
                plots["sweep"] = {"sweep": sweep_plot}

    data = outputs.summary(spec, results, args.backend, args.plant, sf.source, sweep_data)
    (out / "summary.json").write_text(outputs.summary_text(data), encoding="utf-8")
    (out / "report.md").write_text(outputs.render_report(spec, data, plots, out), encoding="utf-8")
    (out / "timing.json").write_text(json.dumps({"backend": args.backend, "plant": args.plant,
                                                 "scenarios": timing}, indent=2) + "\n", encoding="utf-8")
    if not args.quiet:
        print(table_text(data))
        for name, tm in timing.items():
            print(f"{name}: {tm['simulated']:g} s simulated in {tm['wall_time']:.3f} s of loop wall time "
                  f"({tm['real_time_factor']:.0f}x real time, {args.backend} controller, {args.plant} plant)")
        if sweep_data:
            print(f"sweep: {sweep_data['runs']} runs around {sweep_data['base']}, "
                  f"{sweep_data['failed']} missed its verdicts; worst cases in summary.json")
    print(f"wrote {out / 'summary.json'}, {out / 'report.md'} ({len(results)} scenarios): "
          f"{'all at their expected verdicts' if data['all_passed'] else 'SOME SCENARIOS MISSED THEIR VERDICTS'}")
    failed = [name for name, s in data["scenarios"].items() if not s["passed"]]
    if failed:
        for name in failed:
            for v in data["scenarios"][name]["verdicts"]:
                if not v["ok"]:
                    print(f"pvfc verify: {name}: expected {v['verdict']!r}: {v['detail']}", file=sys.stderr)
        return 1
    return 0


def _run_sweep(spec, sf, selected, options, args) -> dict:
    from . import sweep as sw

    if sf.sweep is None:
        raise SpecError(f"{sf.source}: --sweep needs a [sweep] table in the scenario file")
    base = sf.select([sf.sweep.base])[0]
    tasks = sw.plan(spec, base, sf.sweep, args.sweep, args.seed, options)
    jobs = args.jobs or os.cpu_count() or 1
    with _progress(len(tasks), "sweep", args.quiet, unit="run") as bar:
        if args.dask is not None:
            results = _run_on_dask(args.dask, jobs, tasks, bar.update)
        elif jobs == 1:
            results = sw.execute(tasks, None, bar.update)
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                results = sw.execute(tasks, pool, bar.update)
    return sw.sweep_summary(base, sf.sweep, args.seed, results)


DASK_CONNECT_TIMEOUT = 20.0  # s: a scheduler that does not answer by then is an error, not a hang


def _run_on_dask(address: str, jobs: int, tasks, progress) -> list:
    """The runs on a Dask cluster (its client's Executor): merged as the process pool's, by each run's seed."""
    from . import sweep as sw

    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise SpecError("--dask needs Dask's distributed scheduler: pip install 'pvfc[dask]'") from exc
    try:
        if address == "local":
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster, timeout=DASK_CONNECT_TIMEOUT)
        else:
            cluster, client = None, Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SpecError(f"--dask {address}: cannot reach the scheduler ({exc})") from exc
    try:
        return sw.execute(tasks, client.get_executor(), progress)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
