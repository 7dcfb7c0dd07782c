"""How the step's cost grows with the robot: docs/c-api.md's cost-growth table.

    python -m pvfc.bench.growth [--out DIR] [--duration S] [SPEC ...]

For every robot (default: the shipped ones and examples/growth/spatial12.toml, a synthetic 6-DOF platform with
12 cables) it prints one markdown row: DOF, cables, the CasADi operations of the law, interval and distribute
kernels (with the structure kernel's, which both read), the x86 instructions per step (callgrind: the ordinary
path on a recorded closed-loop run, and the longest, the per-call sum of pvfc.bench.bench.longest_path) and the
Cortex-M4F float image's text. The same measurements as `pvfc bench`
(its functions), without the timings, the QP and the co-simulation master; a short recorded run (--duration,
default 2 s) keeps it quick. Writes DIR/growth.json as well.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from pvfc.bench import embedded
from pvfc.bench.bench import PATH_RUNS, callgrind_instructions, kernel_instructions, longest_path, timing_harness
from pvfc.bench.bench_trajectory import host_library, record_closed_loop, write_states
from pvfc.bench.embedded_build import EmbeddedError
from pvfc.modeling.controller import matrix_kernel
from pvfc.modeling.spec import load_spec

SHIPPED = ["pointmass4", "planar4", "seed", "arm3c8", "spatial8"]
SYNTHETIC = str(Path(__file__).resolve().parents[1] / "examples" / "growth" / "spatial12.toml")


def measure(spec_arg: str, out: Path, duration: float) -> dict:
    spec = load_spec(spec_arg)
    files = embedded.controller_files(spec)
    row: dict = {"robot": spec.name, "dof": spec.nq, "cables": spec.nt}
    ops = kernel_instructions(spec)
    row.update({f"ops_{k}": ops.get(k, 0) for k in ("law", "structure", "interval", "distribute")})
    traj = record_closed_loop(spec, host_library(spec, files), duration)
    states = write_states(out / f"{spec.name}_states.bin", traj)
    harness = timing_harness(spec, files)
    row["x86_per_step"] = callgrind_instructions(harness, states, traj.h, 200, 600)["callgrind_instructions_per_step"]
    paths = {key: callgrind_instructions(harness, states, traj.h, 200, 600, mode) for key, mode in PATH_RUNS.items()}
    longest = longest_path(spec.name, paths, spec.controller.null_space_search, matrix_kernel(spec))
    row["x86_longest"], row["x86_longest_missing"] = longest["instructions"], longest["missing"]
    try:
        row["m4_float_text"] = embedded.m4_report(spec, files, True)["text"]
    except EmbeddedError as exc:  # spatial12's law: "conditional branch out of range" (one function too large)
        row["m4_float_text"] = None
        row["m4_error"] = str(exc).splitlines()[-1] if str(exc) else type(exc).__name__
    return row


def _text(row: dict) -> str:
    return f"{row['m4_float_text']:,}" if row["m4_float_text"] is not None else "does not build"


def table(rows: list[dict]) -> str:
    head = ("| robot | DOF | cables | CasADi ops law / structure / interval / distribute | x86 instr. per step "
            "| x86 longest path | M4F float text [B] |\n|---|---|---|---|---|---|---|")
    lines = [f"| {r['robot']} | {r['dof']} | {r['cables']} | {r['ops_law']:,} / {r['ops_structure']:,} / "
             f"{r['ops_interval']:,} / {r['ops_distribute']:,} "
             f"| {r['x86_per_step']:,.0f} | {r['x86_longest']:,.0f} | {_text(r)} |" for r in rows]
    return "\n".join([head, *lines])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pvfc.bench.growth", description=__doc__.splitlines()[0])
    p.add_argument("specs", nargs="*", help="robot specs (default: the shipped robots and spatial12)")
    p.add_argument("--out", default="build/growth")
    p.add_argument("--duration", type=float, default=2.0, help="length of the recorded run [s]")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for spec_arg in args.specs or [*SHIPPED, SYNTHETIC]:
        rows.append(measure(spec_arg, out, args.duration))
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    (out / "growth.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
