"""`pvfc bench`: speed and size of the generated controller, all on one recorded closed-loop run of a robot.

Figures (bench.json, plus a table on stdout):
- c_step_ns: median per-step time of the generated C (x86, -O2) in a C timing harness (bench/c/pvfc_timing.c),
  batches of 1000 steps timed with CLOCK_MONOTONIC after a warm-up pass; the median over rounds that alternate
  with the QP's timing (timing_rounds), so that the ratios compare times taken under the same load, and (where the
  platform sets CPU affinity) this process and the harness on one CPU (timing_cpu) for the C, QP and CasADi timings;
- casadi_python_step_ns: the same controller as a CasADi Function called from Python, median per call;
- qp_step_ns: the tension problem min |T - T0|^2 s.t. A T = tau_m, T_min <= T <= T_max solved per sample by
  quadprog through qpsolvers (A and tau_m handed to it, so the QP figure leaves out their cost), with its
  agreement with the closed form on the samples where the closed form is inside the box (there, being the
  minimum-norm solution of A T = tau_m, it is the QP optimum); ratios.qp_over_c and qp_direct_over_c are the
  medians of the rounds' ratios;
- callgrind_instructions_per_step: valgrind's instruction count, (Ir(n2) - Ir(n1)) / (n2 - n1), and
  callgrind.callgrind_by_function the same per function (its own instructions: kernels, API glue, libm);
- real_time_factor: the co-simulation master of `pvfc verify` on the spec's first scenario (its default
  controller FMU, and the generated C through ctypes; compiled C plant), and the Python loop (ctypes
  controller + CasADi RK4 plant) that recorded the states;
- cortex_m4: sizes and step stack of the firmware image (double and float), from pvfc.bench.embedded;
- armhf: the replay under qemu-arm against the host build (double) and the float error;
- qemu_mps2_an386_cortex_m4: the replay as bare-metal firmware on an emulated Cortex-M4 (qemu-system-arm
  -M mps2-an386), float and double: instructions per step counted by the emulator (-icount) and max |dT|
  against the x86 build of the same precision (pvfc.bench.embedded.m4_emulation).
- targets: the project's development goals for the shipped robots (GOALS), each with its figure and whether
  it is met.
Benchmarks are measurements, not tests: nothing here asserts a duration.
"""
from __future__ import annotations

import json
import math
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvfc import __version__
from pvfc.bench import embedded
from pvfc.bench.bench_trajectory import Trajectory, host_library, record_closed_loop, write_states
from pvfc.bench.embedded_build import (
    HOST,
    BuildRequest,
    EmbeddedError,
    ToolMissing,
    bench_c_files,
    build,
    require_tool,
    robot_defines,
)
from pvfc.bench.embedded_build import run as run_tool
from pvfc.buildcache import default_cache_dir
from pvfc.modeling.controller import Controller, matrix_kernel
from pvfc.modeling.robot import robot_model
from pvfc.modeling.spec import BUILTIN_ROBOTS, RobotSpec, SpecError, load_spec
from pvfc.modeling.variables import BAD_SAMPLE_MASK, parameter_vector_default
from pvfc.paths import output_dir

TIMING_FILES = ["pvfc_robot.h", "pvfc_states.h", "pvfc_timing.c"]
C_BATCH = 1000
# The project's own development goals for its shipped robots (bench.json "targets", README "Benchmark"): not
# printed beside the figures, where they would read as a verdict on the user's build. The 6-DOF platform's are
# what a rigid body with 8 cables needs; the seed and the 3-joint arm keep at least the figures they had before
# that platform's step was rebuilt (the seed's step at most 2,500 instructions: about what its law costs).
# A goal: (figure, "<=" or ">=", value); the figures are the paths into bench.json that _figure reads.
GOALS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "spatial8": (("law_operations", "<=", 3000), ("instructions_per_step", "<=", 6000),
                 ("instructions_clipped_line", "<=", 12000), ("qp_direct_over_c", ">=", 10),
                 ("m4_float_instructions_per_step", "<=", 6000), ("m4_float_text", "<=", 48 * 1024),
                 ("m4_float_stack", "<=", 1024), ("m4_double_text", "<=", 96 * 1024)),
    "seed": (("law_operations", "<=", 1560), ("instructions_per_step", "<=", 2500),
             ("instructions_clipped_line", "<=", 7869), ("qp_direct_over_c", ">=", 35), ("qp_over_c", ">=", 135),
             ("m4_float_instructions_per_step", "<=", 4436), ("m4_float_text", "<=", 30700),
             ("m4_float_stack", "<=", 920), ("m4_double_text", "<=", 59400)),
    "arm3c8": (("law_operations", "<=", 2849), ("instructions_per_step", "<=", 6042),
               ("instructions_clipped_line", "<=", 7998), ("qp_direct_over_c", ">=", 27), ("qp_over_c", ">=", 85)),
}


def is_shipped(spec: RobotSpec) -> bool:
    """Whether the spec is one of the package's robots exactly as shipped."""
    return spec.name in BUILTIN_ROBOTS and spec == load_spec(spec.name)


def _figure(result: dict, name: str) -> float | None:
    """A goal's figure in the bench result (None where that part did not run)."""
    m4 = result.get("cortex_m4") or {}
    emu = result.get(embedded.EMULATION_KEY) or {}
    where = {
        "law_operations": (result.get("casadi_instructions") or {}).get("law"),
        "instructions_per_step": result.get("callgrind_instructions_per_step"),
        "instructions_clipped_line": result.get("callgrind_instructions_per_step_clipped_line"),
        "qp_direct_over_c": (result.get("ratios") or {}).get("qp_direct_over_c"),
        "qp_over_c": (result.get("ratios") or {}).get("qp_over_c"),
        "m4_float_instructions_per_step": (emu.get("float") or {}).get("instructions_per_step"),
        "m4_float_text": (m4.get("float") or {}).get("text"),
        "m4_float_stack": (m4.get("float") or {}).get("stack_step"),
        "m4_double_text": (m4.get("double") or {}).get("text"),
    }
    return where[name]


def targets(result: dict, shipped: bool) -> dict:
    """{figure: {"goal": "<= 6000", "value": measured or None, "met": bool or None}} of a shipped robot's goals;
    {} for any other robot (shipped: the spec is one of the package's robots as shipped, not a copy that changed
    it under its name: the goals are the project's, not a user's)."""
    out = {}
    for name, op, goal in (GOALS.get(result["robot"], ()) if shipped else ()):
        value = _figure(result, name)
        met = None if value is None else (value <= goal if op == "<=" else value >= goal)
        out[name] = {"goal": f"{op} {goal:g}", "value": value, "met": met}
    return out


def add_arguments(p) -> None:
    p.add_argument("--out", default="build/bench", help="output directory for bench.json (default: build/bench)")
    p.add_argument("--steps", type=int, default=200_000,
                   help="timed C steps (>= 1e5 for the reported figure; default 200000)")
    p.add_argument("--duration", type=float, default=10.0, help="length of the recorded run [s] (default 10)")
    p.add_argument("--samples", type=int, default=None,
                   help="recorded samples used by the Python and QP timings (default: all)")
    p.add_argument("--no-cross", action="store_true", help="skip the Cortex-M4 and armhf builds")
    p.add_argument("--no-callgrind", action="store_true", help="skip the valgrind instruction count")
    p.add_argument("--no-master", action="store_true", help="skip the `pvfc verify` master's real-time factor")
    embedded.budget_arguments(p)


# --- C timing harness ------------------------------------------------------------------------------

def timing_harness(spec: RobotSpec, files: dict[str, str], cache_dir: Path | None = None) -> Path:
    req = BuildRequest(HOST, tuple(sorted({**files, **bench_c_files(TIMING_FILES)}.items())),
                       robot_defines(spec.name), link="pvfc_timing")
    return build(req, cache_dir).executable


def c_step_timing(harness: Path, states: Path, steps: int, h: float, start: int = 0) -> dict:
    """The harness's timing of `steps` steps in batches of C_BATCH, from the recorded sample `start` on."""
    out = run_tool([str(harness), str(states), str(steps), repr(h), f"{C_BATCH},{start}"], what="C timing harness")
    fields = dict(zip(out.split()[::2], out.split()[1::2]))
    return {"c_step_ns": float(fields["median_ns"]), "c_step_min_ns": float(fields["min_ns"]),
            "c_step_max_ns": float(fields["max_ns"]), "c_steps": int(fields["steps"]),
            "c_batches": int(fields["batches"]), "c_batch": C_BATCH}


# The kernels the C API runs as a rows kernel, middle ones (most in loops) and an end kernel (the Controller's
# "<kernel>_rows", "_<middle>", "_end"; the minimax gamma makes its rows in a loop, its line kernel): the middle ones
LOOPED = {"interval": ("support",), "distribute": ("support", "choose", "mid", "last"), "minimax": ("line", "row")}


def kernel_instructions(spec: RobotSpec) -> dict:
    """CasADi scalar instructions of the step's kernels (the law runs every sample; the others only on the
    samples that need them) and of the one-piece step they replace."""
    from pvfc.modeling.controller import Controller

    ctl = Controller(spec)
    k = ctl.kernels
    out = {name: f.n_instructions() for name, f in k.items()}
    # what a call executes where the C runs a kernel as three or four, the middle ones in a loop (the interval over
    # its supports, the distribution over a platform's first coordinate's or an arm's free cables' supports, the
    # minimax gamma once per cable; Controller.loop_runs); "<kernel>_unrolled" keeps the one-piece kernel's count
    for kernel, middles in LOOPED.items():
        runs = ctl.loop_runs.get(kernel, {})
        if runs and kernel in out:  # a build without the null-space search has no interval or distribute kernel
            out[f"{kernel}_unrolled"] = out[kernel]
            # (a loop that makes its rows in the loop, the minimax gamma's line kernel, has no rows kernel)
            out[kernel] = (out.get(f"{kernel}_rows", 0) + out[f"{kernel}_end"]
                           + sum(runs[part] * out[f"{kernel}_{part}"] for part in middles if part in runs))
    # a platform's structure in C: A, A A^T and W a cable at a time around the basis kernel, then the column kernel
    # once per column and the pivot kernel once (the pass at the fixed pivots; where they collapse a second
    # pass runs r columns and r pivots more)
    if "basis_column" in out:
        if "pose" in out:  # a platform's A in C: the pose kernel, then the column kernel once per cable
            out["matrix_unrolled"] = out["matrix"]
            out["matrix"] = out["pose"] + spec.nt * out["cable_column"]
        out["structure_unrolled"] = out["structure"]
        out["structure"] = (out["matrix"] + spec.nt * (out["basis_gram"] + out["basis_whiten"]) + out["basis"]
                            + (spec.nt - spec.nq) * out["basis_column"] + out["basis_pivot"])
    out["one_piece_step"] = ctl.step.n_instructions()
    return out


_ANNOTATE_ROW = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+\S*?:(\S+)")


def self_cost_by_function(annotate_output: str) -> dict[str, int]:
    """{function: its own instructions} from `callgrind_annotate --inclusive=no` (a function listed under
    several source files, as glibc's are, is summed)."""
    out: dict[str, int] = {}
    for line in annotate_output.splitlines():
        m = _ANNOTATE_ROW.match(line)
        if m and m.group(2) != "PROGRAM":
            out[m.group(2)] = out.get(m.group(2), 0) + int(m.group(1).replace(",", ""))
    return out


_NAMED = re.compile(r"^\((\d+)\)(?:\s+(.*))?$")


def calls_by_function(callgrind_out: str) -> dict[str, tuple[int, int]]:
    """{function: (calls, the instructions of those calls, callees included)} from a callgrind output file: the
    cost line under each `calls=` line is the inclusive cost of those calls (function names may be compressed as
    "(id) name", later "(id)")."""
    names: dict[str, str] = {}
    ir_column = 0
    out: dict[str, list[int]] = {}
    callee, pending = None, 0
    for line in callgrind_out.splitlines():
        if line.startswith("events:"):
            ir_column = line.split()[1:].index("Ir")
        elif line.startswith(("fn=", "cfn=")):
            spec = line.split("=", 1)[1].strip()
            m = _NAMED.match(spec)
            name = spec
            if m:
                if m.group(2):
                    names[m.group(1)] = m.group(2)
                name = names.get(m.group(1), m.group(1))
            callee = name if line.startswith("cfn=") else None
        elif line.startswith("calls="):
            pending = int(line[6:].split()[0])
        elif pending and callee is not None and line[:1] in "0123456789+-*":
            tokens = line.split()
            entry = out.setdefault(callee, [0, 0])
            entry[0] += pending
            entry[1] += int(tokens[1 + ir_column]) if len(tokens) > 1 + ir_column else 0
            pending = 0
    return {fn: (c, ir) for fn, (c, ir) in out.items()}


def callgrind_instructions(harness: Path, states: Path, h: float, n1: int = 1000, n2: int = 3000,
                           mode: tuple[str, ...] = ()) -> dict:
    """Instructions per step: the difference of two callgrind runs cancels start-up and file reading; the
    same difference per function says where they go (functions of at least 1 instruction per step), and the
    longer run's calls what each function costs per call, callees included (callgrind_per_call).
    mode: the harness's ("clipped", WIDTH) (adaptive mode in a box WIDTH as wide: the rare kernels), ("clipped",
    WIDTH, "line") (the same with the paper's distribution) or ("bad",) (every sample refused: the safe kernel)."""
    valgrind = require_tool("valgrind")
    annotate = require_tool("callgrind_annotate")
    counts, by_function = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (n1, n2):
            out_file = Path(tmp, f"callgrind.{n}")
            run_tool([valgrind, "--tool=callgrind", f"--callgrind-out-file={out_file}", str(harness), str(states),
                      str(n), repr(h), "count", *mode], what="valgrind --tool=callgrind")
            text = out_file.read_text()
            m = re.search(r"^(?:summary|totals):\s+(\d+)", text, re.MULTILINE)
            if not m:
                raise EmbeddedError(f"no instruction total in {out_file}")
            counts.append(int(m.group(1)))
            by_function.append(self_cost_by_function(
                run_tool([annotate, "--inclusive=no", "--threshold=100", str(out_file)], what="callgrind_annotate")))
        calls = calls_by_function(text)
    per_step = {fn: (by_function[1].get(fn, 0) - by_function[0].get(fn, 0)) / (n2 - n1) for fn in by_function[1]}
    return {"callgrind_instructions_per_step": (counts[1] - counts[0]) / (n2 - n1),
            "callgrind_runs": {str(n1): counts[0], str(n2): counts[1]},
            "callgrind_by_function": dict(sorted(((fn, round(x, 1)) for fn, x in per_step.items() if x >= 1.0),
                                                 key=lambda kv: -kv[1])),
            "callgrind_per_call": {fn: round(ir / c, 1) for fn, (c, ir) in sorted(calls.items()) if c > 0},
            "callgrind_calls": {fn: c for fn, (c, _) in sorted(calls.items())},
            "callgrind_self": by_function[1]}


# The rare paths' boxes: 2 % of the width leaves no gamma >= 0 (the minimax path), 30 % usually one (the
# distribution's); "clipped_line": the 2 % box with the paper's distribution (tension_distribution = 0: the law, the
# minimax gamma, the finish kernel, the rare path before the whole null space was searched); "bad": every sample refused
# (the safe kernel's)
PATH_RUNS = {"clipped": ("clipped", "0.02"), "clipped_line": ("clipped", "0.02", "line"),
             "distributed": ("clipped", "0.3"), "bad": ("bad",)}


_CLONE_SUFFIX = re.compile(r"(\.(constprop|isra|part|cold)\.\d+)+$")


def _basis_second_pass(name: str, runs: dict[str, dict]) -> float:
    """What a platform's basis helper adds where the fixed pivots' basis is not orthonormal and it makes the basis
    again at chosen pivots (no bench run need reach it): r more column kernels, r more pivot kernels and its own
    loop once more, r the columns a call made in the runs (at least one pass each). 0 without the helper's kernels."""
    column, pivot, helper = (f"{name}_pvfc_basis_column_raw", f"{name}_pvfc_basis_pivot_raw", f"{name}_basis")
    extra = 0.0
    for r in runs.values():
        calls = {_CLONE_SUFFIX.sub("", fn): c for fn, c in (r.get("callgrind_calls") or {}).items()}
        per = {_CLONE_SUFFIX.sub("", fn): x for fn, x in (r.get("callgrind_per_call") or {}).items()}
        own = {_CLONE_SUFFIX.sub("", fn): x for fn, x in (r.get("callgrind_self") or {}).items()}
        made = calls.get(helper) or calls.get(pivot, 0)  # the helper's calls (inlined: one pivot kernel a pass)
        if not made or not calls.get(column):
            continue
        columns = round(calls[column] / made)
        loop = own.get(helper, 0.0) / calls[helper] if calls.get(helper) else 0.0
        extra = max(extra, columns * (per.get(column, 0.0) + per.get(pivot, 0.0)) + loop)
    return extra


def longest_path(name: str, runs: dict[str, dict], search: bool = True, matrix: bool = True) -> dict:
    """The step's longest path, for a worst-case budget, as the sum of what its parts cost per call in the runs
    (each kernel's code is straight-line, so its cost per call is fixed up to libm): the step's own code and the
    parameters' compare, the law and its finish kernel (the gamma-dependent part once gamma is known), the structure
    and the interval kernel, then the minimax gamma and the safe tension of a sample refused after all, or the
    distribution (a distributed sample is a good one); on the paper's line the matrix kernel (A for the finish
    kernel) instead of the interval. A part
    run as three kernels in a loop (the minimax gamma; a platform's interval and distribution) costs what the API's
    helper that runs them does, loop included (under its name or as a GCC clone of it, name.constprop.0), or where
    the compiler folded the helper into the step, its kernels' calls per call of the first. A platform's structure
    includes its basis helper's second pass (_basis_second_pass), which the runs need not reach. Parts no run called are
    named in "missing" and left out. search: False for a build without the null-space search (no structure
    kernel before the minimax, no interval or distribution kernel to miss). matrix: False where no matrix kernel
    is built (controller.matrix_kernel: the structure is A alone and gives the finish kernel its A)."""
    per_call: dict[str, float] = {}
    own: list[float] = []
    loops = {kernel: [f"{name}_pvfc_{kernel}_{part}_raw" for part in ("rows", *middles, "end")]
             for kernel, middles in LOOPED.items()}
    for r in runs.values():
        for fn, x in (r.get("callgrind_per_call") or {}).items():
            # GCC's specialised copies (seed_minimax.constprop.0: the step passes no work arrays) are the helper
            fn = _CLONE_SUFFIX.sub("", fn)
            per_call[fn] = max(per_call.get(fn, 0.0), x)
        calls = r.get("callgrind_calls") or {}
        steps = calls.get(f"{name}_pvfc_step", 0)
        if steps:
            own.append(r["callgrind_self"].get(f"{name}_pvfc_step", 0) / steps)
        # the minimax gamma, a platform's interval and distribution: a rows kernel (the minimax gamma's in C: its line
        # kernel once per cable), the middle ones once per cable or support, the end kernel once per call
        for kernel, loop_parts in loops.items():
            if calls.get(loop_parts[-1], 0):
                whole = sum(r["callgrind_per_call"].get(fn, 0.0) * calls.get(fn, 0) for fn in loop_parts)
                key = f"{name}_pvfc_{kernel}_raw"
                per_call[key] = max(per_call.get(key, 0.0), whole / calls[loop_parts[-1]])
    parts = {"step": max(own, default=0.0)}
    # the API's helpers where the compiler kept them, else the kernels
    for key, fns in (("repack", ("repack",)), ("law", ("law", "pvfc_law_raw")), ("finish", ("pvfc_finish_raw",)),
                     ("structure", ("structure", "pvfc_structure_raw")), ("matrix", ("matrix", "pvfc_matrix_raw")),
                     ("interval", ("gamma_box", "pvfc_interval_raw")), ("minimax", ("minimax", "pvfc_minimax_raw")),
                     ("safe", ("pvfc_safe_raw",)), ("distribute", ("distribute", "pvfc_distribute_raw"))):
        found = [per_call[f"{name}_{fn}"] for fn in fns if f"{name}_{fn}" in per_call]
        if found:
            parts[key] = found[0]
    # a platform's structure where the compiler folded its helper into the callers: A, then the basis from it (the
    # basis helper, its column loop included)
    if "structure" not in parts and f"{name}_basis" in per_call and "matrix" in parts:
        parts["structure"] = parts["matrix"] + per_call[f"{name}_basis"]
    if "structure" in parts:
        parts["structure"] += _basis_second_pass(name, runs)
    # the parameters' compare (repack) is the step's own where gcc inlines it into the step, as it does for the
    # seed: then no function of that name ran and its instructions are in parts["step"]
    every = ("law", "finish", "structure", "matrix", "interval", "minimax", "safe", "distribute")
    missing = [k for k in every
               if k not in parts and (search or k not in ("interval", "distribute")) and (matrix or k != "matrix")]
    g = parts.get
    law, structure, rare = g("law", 0.0), g("structure", 0.0), g("minimax", 0.0) + g("safe", 0.0)
    # the paper's line: the minimax gamma, the matrix kernel for the finish kernel's A, then the structure kernel for
    # the safe tension; without a matrix kernel the structure kernel (A alone) for both
    line = rare + (g("matrix", 0.0) if matrix else 0.0) + structure
    # over the whole null space: the structure and interval kernels, then the minimax gamma and the safe tension, or
    # the distribution
    between = max(structure + g("interval", 0.0) + max(rare, g("distribute", 0.0)), line) if search else line
    total = parts["step"] + g("repack", 0.0) + law + g("finish", 0.0) + between
    return {"instructions": round(total), "parts_per_call": parts, "missing": missing}


# --- CasADi from Python ----------------------------------------------------------------------------

def casadi_python_timing(spec: RobotSpec, traj: Trajectory) -> dict:
    """Per-call time of Controller.step (CasADi SX Function, virtual machine) called from Python."""
    ctl = Controller(spec)
    step, init = ctl.step, ctl.init
    p = np.asarray(parameter_vector_default(spec), dtype=float)
    h = traj.h
    start = init(q=traj.q[0], dq=traj.dq[0], p=p)
    state = {"qf": start["qf"], "Ef": start["Ef"], "l_prev": start["l_prev"],
             "T_hold": (np.asarray(spec.T_min, dtype=float) + np.asarray(spec.T_max, dtype=float)) / 2}
    times, T = np.empty(traj.samples), np.empty((traj.samples, spec.nt))
    clock = time.perf_counter_ns
    for k in range(traj.samples):
        q, dq = traj.q[k], traj.dq[k]
        t0 = clock()
        res = step(q=q, dq=dq, h=h, p=p, **state)
        times[k] = clock() - t0
        T[k] = np.asarray(res["T"]).ravel()
        state.update(qf=res["qf_next"], Ef=res["Ef_next"], l_prev=res["l_next"])
        if int(float(res["status"])) & BAD_SAMPLE_MASK == 0:
            state["T_hold"] = T[k]
    return {"casadi_python_step_ns": float(np.median(times)), "casadi_python_samples": traj.samples,
            "casadi_vs_c_max_abs_T": float(np.max(np.abs(T - traj.T)))}


# --- the QP baseline -------------------------------------------------------------------------------

@dataclass(frozen=True)
class QPProblems:
    """The tension QP of every sample, min 1/2 |T - T0|^2 s.t. A(q) T = tau_m, T_min <= T <= T_max: A(q) and tau_m
    per sample (evaluated once, outside the timings), the box and its middle."""
    T0: np.ndarray
    T_min: np.ndarray
    T_max: np.ndarray
    A: list[np.ndarray]
    tau: list[np.ndarray]


def qp_problems(spec: RobotSpec, traj: Trajectory) -> QPProblems:
    structure = robot_model(spec).functions()["structure"]
    T_min, T_max = np.asarray(spec.T_min, dtype=float), np.asarray(spec.T_max, dtype=float)
    A_all, tau_all = [], []
    for k in range(traj.samples):
        A = np.asarray(structure(traj.q[k]))
        A_all.append(A)
        # tau_m = A T of the closed form: exact in fixed mode when nothing was clipped (status 0).
        tau_all.append(A @ traj.T[k])
    return QPProblems((T_min + T_max) / 2, T_min, T_max, A_all, tau_all)


def _qp_solvers():
    try:
        import quadprog
        from qpsolvers import solve_qp
    except ImportError as exc:
        raise EmbeddedError(f"the QP baseline needs qpsolvers and quadprog (pip install 'pvfc[bench]'): {exc}") from exc
    return quadprog, solve_qp


def time_qp(pr: QPProblems, ks: range, times: np.ndarray, direct_times: np.ndarray, T_qp: np.ndarray,
            solvers: tuple) -> None:
    """Solve the samples ks through qpsolvers and straight into quadprog (solvers: _qp_solvers' pair), writing their
    times and solutions."""
    quadprog, solve_qp = solvers
    n = pr.T0.shape[0]
    P, box = np.eye(n), np.vstack([np.eye(n), -np.eye(n)])
    b_box = np.concatenate([pr.T_min, -pr.T_max])
    clock = time.perf_counter_ns
    for k in ks:
        A, tau = pr.A[k], pr.tau[k]
        t0 = clock()
        sol = solve_qp(P, -pr.T0, A=A, b=tau, lb=pr.T_min, ub=pr.T_max, solver="quadprog")
        times[k] = clock() - t0
        if sol is not None:
            T_qp[k] = sol
        # the same problem straight into quadprog: equalities first, then the box as C^T x >= b (made untimed)
        C, b = np.vstack([A, box]).T, np.concatenate([tau, b_box])
        t0 = clock()
        try:
            quadprog.solve_qp(P, pr.T0, C, b, A.shape[0])
        except ValueError:      # quadprog's "constraints are inconsistent": no feasible T here
            pass
        direct_times[k] = clock() - t0


# The C step and the QP are timed in alternating rounds, each ratio within one round: a change in the machine's
# load between two long timings moved the ratio by up to 25 % from run to run (arm3c8: 21.6x to 27.7x)
TIMING_ROUNDS = 10


def interleaved_timing(harness: Path, states: Path, recorded: int, steps: int, h: float, spec: RobotSpec,
                       traj: Trajectory, rounds: int = TIMING_ROUNDS) -> dict:
    """The C step's time and the QP's, alternating in up to `rounds` rounds, and the QP over C ratios as the median
    over the rounds of each round's ratio of medians. The steps' whole batches are shared out between the rounds,
    round r starting at the r-th part of the `recorded` samples of the states file (so the rounds together cover
    it, as one long run did); round r solves the QP of every rounds-th sample of traj from the r-th."""
    solvers = _qp_solvers()  # before any timing: a missing solver is an error, not a partial result
    batches = steps // C_BATCH
    rounds = max(1, min(rounds, batches, traj.samples))
    pr = qp_problems(spec, traj)
    n = spec.nt
    times, direct_times = np.empty(traj.samples), np.empty(traj.samples)
    T_qp = np.full((traj.samples, n), np.nan)
    per_round: dict[str, list[float]] = {"c_step_ns": [], "qp_step_ns": [], "qp_quadprog_direct_ns": []}
    c_runs = []
    for r in range(rounds):
        own = batches // rounds + (1 if r < batches % rounds else 0)
        c = c_step_timing(harness, states, own * C_BATCH, h, start=(r * recorded) // rounds)
        c_runs.append(c)
        time_qp(pr, range(r, traj.samples, rounds), times, direct_times, T_qp, solvers)
        per_round["c_step_ns"].append(c["c_step_ns"])
        per_round["qp_step_ns"].append(float(np.median(times[r::rounds])))
        per_round["qp_quadprog_direct_ns"].append(float(np.median(direct_times[r::rounds])))
    c_med = np.asarray(per_round["c_step_ns"])
    per_round["qp_over_c"] = list(np.asarray(per_round["qp_step_ns"]) / c_med)
    per_round["qp_direct_over_c"] = list(np.asarray(per_round["qp_quadprog_direct_ns"]) / c_med)
    inside = np.all((traj.T >= pr.T_min) & (traj.T <= pr.T_max), axis=1) & (traj.status == 0)
    solved = ~np.isnan(T_qp[:, 0])
    both = inside & solved
    agree = float(np.max(np.abs(T_qp[both] - traj.T[both]))) if both.any() else None
    return {"c_step_ns": float(np.median(c_med)), "c_step_min_ns": min(c["c_step_min_ns"] for c in c_runs),
            "c_step_max_ns": max(c["c_step_max_ns"] for c in c_runs), "c_steps": sum(c["c_steps"] for c in c_runs),
            "c_batches": sum(c["c_batches"] for c in c_runs), "c_batch": C_BATCH,
            "qp_step_ns": float(np.median(times)), "qp_quadprog_direct_ns": float(np.median(direct_times)),
            "qp_solver": "quadprog via qpsolvers", "qp_samples": traj.samples,
            "qp_solved": int(solved.sum()), "closed_form_inside_box": int(inside.sum()),
            "qp_vs_closed_form_max_abs_T": agree,
            "timing_rounds": {"rounds": rounds, **{k: [float(x) for x in v] for k, v in per_round.items()}}}


@contextmanager
def one_cpu() -> Iterator[int | None]:
    """This process (and the timing harness it starts, which inherits the mask) on one CPU, for the timings: the C
    harness, a process of its own, could otherwise run on another core than the QP, and what else runs there slows
    only one of them (in one run without this arm3c8's C step took 1,055 ns against its usual 580 while its QP took
    its usual time: 14x instead of 25x). Where the platform has no CPU affinity or refuses
    to set it, as it is (yields None, else the CPU)."""
    if not (hasattr(os, "sched_getaffinity") and hasattr(os, "sched_setaffinity")):
        yield None
        return
    before = os.sched_getaffinity(0)
    cpu = min(before)
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError:  # a sandbox that refuses affinity: timed as it is
        yield None
        return
    try:
        yield cpu
    finally:
        os.sched_setaffinity(0, before)


# --- real-time factors -------------------------------------------------------------------------------

def master_real_time_factor(spec: RobotSpec, robot_arg: str | None, build_dir: Path, backend: str) -> dict:
    """The `pvfc verify` co-simulation master (streamed, C loop) on the spec's first scenario, compiled C
    plant; backend "fmu" is what `pvfc verify` runs by default, "c" the generated C."""
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    scenario = load_scenarios(spec, default_scenario_path(spec, robot_arg)).scenarios[0]
    runner = Runner(spec, RunOptions(backend=backend, plant="c", build_dir=build_dir))
    runner.prepare([scenario])
    wall = runner.run(scenario).metrics["wall_time"]
    return {"scenario": scenario.name, "duration_s": scenario.duration, "wall_time_s": wall,
            "real_time_factor": scenario.duration / wall, "backend": backend, "plant": "c",
            "loop": f"pvfc verify master: {backend} controller + compiled C RK4 plant"}


def long_run(spec: RobotSpec, robot_arg: str | None, build_dir: Path) -> dict:
    """`pvfc verify` on the spec's longest scenario, in a child process: wall time and peak resident memory
    of the whole command (plots and CSV included), as a user runs it."""
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    path = default_scenario_path(spec, robot_arg)
    scenarios = load_scenarios(spec, path).scenarios
    scenario = max(scenarios, key=lambda s: s.duration)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "pvfc.cli", "verify", "--robot", robot_arg or spec.name, "--scenario",
               scenario.name, "--out", str(Path(tmp) / "out"), "--build-dir", str(build_dir), "--quiet"]
        if path is not None:
            cmd += ["--scenarios", str(path)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        timing = json.loads((Path(tmp) / "out" / "timing.json").read_text()) if proc.returncode in (0, 1) else {}
    if proc.returncode not in (0, 1):
        return {"error": f"pvfc verify exited {proc.returncode}: {proc.stderr[-500:]}"}
    loop = timing.get("scenarios", {}).get(scenario.name, {})
    # ru_maxrss of the children: kilobytes on Linux; the largest child so far, and the bench starts none bigger
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return {"scenario": scenario.name, "duration_s": scenario.duration, "command_wall_time_s": wall,
            "loop_wall_time_s": loop.get("wall_time"), "real_time_factor": scenario.duration / wall,
            "peak_rss_mb": rss, "backend": "fmu", "plant": "c", "verdicts_met": proc.returncode == 0}


# --- report -----------------------------------------------------------------------------------------

def _fmt(x, unit: str = "", digits: int = 1) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:,.{digits}f}{unit}"
    return f"{x}{unit}"


def _sci(x, unit: str = "") -> str:
    return "n/a" if x is None else f"{x:.1e}{unit}"


def emulation_rows(emu: dict) -> list[tuple[str, str, str]]:
    """Rows of the emulated Cortex-M4 replay (m4_emulation's dict, or {"error": ...})."""
    rows = []
    for prec in ("float", "double"):
        label = f"Cortex-M4 (QEMU mps2-an386) {prec}"
        entry = emu.get(prec) or {}
        if "instructions_per_step" not in entry:
            why = entry.get("error") or emu.get("error") or "skipped"
            rows.append((label, "n/a", why.splitlines()[0][:70]))
            continue
        note = f"per step (icount); max |dT| vs x86 {prec} {entry['max_abs_dT_vs_x86']:.1e} N"
        if "same_libm" in entry:
            note += f" (same libm: {entry['same_libm']['max_abs_dT_vs_x86']:.1e} N)"
        rows.append((label, f"{entry['instructions_per_step']:,.0f} instr", note))
    return rows


def _rounds_note(r: dict, ratio: str = "qp_over_c") -> str:
    """The spread of a QP ratio over the alternating timing rounds."""
    rounds = r.get("timing_rounds") or {}
    values = rounds.get(ratio) or []
    if len(values) < 2:
        return ""
    return f" (median of {rounds['rounds']} rounds, {min(values):.1f}x to {max(values):.1f}x)"


def format_table(r: dict) -> str:
    rows = [
        ("C step (x86 -O2, median)", _fmt(r["c_step_ns"], " ns"), f"median of {r['c_steps']:,} calls"),
        ("CasADi Function from Python", _fmt(r["casadi_python_step_ns"], " ns"),
         f"{_fmt(r['ratios']['casadi_over_c'], 'x')} the C step"),
        ("QP per step (quadprog/qpsolvers)", _fmt(r["qp_step_ns"], " ns"),
         f"{_fmt(r['ratios']['qp_over_c'], 'x')} the C step{_rounds_note(r)}"),
        ("QP, quadprog called directly", _fmt(r["qp_quadprog_direct_ns"], " ns"),
         f"{_fmt(r['ratios']['qp_direct_over_c'], 'x')} the C step{_rounds_note(r, 'qp_direct_over_c')}"),
        ("QP vs closed form (inside box)", _sci(r["qp_vs_closed_form_max_abs_T"], " N"),
         f"max |dT| on {r['closed_form_inside_box']} of {r['qp_samples']} samples"),
        ("callgrind instructions / step", _fmt(r["callgrind_instructions_per_step"], "", 0),
         "deterministic (valgrind), the ordinary path"),
        ("callgrind, every sample clipped", _fmt(r.get("callgrind_instructions_per_step_clipped"), "", 0),
         "a box 2 % as wide: law, structure, interval, minimax, finish" if r.get("null_space_search", True)
         else "a box 2 % as wide: law, minimax, structure, finish (built without the null-space search)"),
        ("callgrind, clipped, the paper's line", _fmt(r.get("callgrind_instructions_per_step_clipped_line"), "", 0),
         "the same box, tension_distribution = 0: law, minimax, A, finish"),
        ("longest path, per-call sum", _fmt((r.get("longest_path") or {}).get("instructions"), "", 0),
         "law, finish, structure, interval, max(minimax + safe, distribute)"),
    ]
    by_fn = (r.get("callgrind") or {}).get("callgrind_by_function") or {}
    if by_fn:
        top = ", ".join(f"{fn} {x:,.0f}" for fn, x in list(by_fn.items())[:4])
        rows.append(("callgrind, where they go", f"{len(by_fn)} fns", top[:90]))
    k = r.get("casadi_instructions") or {}
    if k:
        rare = (f"interval {k['interval']}, minimax {k['minimax']}, distribute {k['distribute']}"
                if "interval" in k else f"minimax {k['minimax']}")
        rows.append(("CasADi instructions, law kernel", _fmt(k["law"], "", 0),
                     f"every sample; {rare}, safe {k['safe']} when needed (as executed, loops counted per run); "
                     f"one piece {k['one_piece_step']}"))
    for key, label in (("master", "RTF, pvfc verify (FMU ctl, C plant)"),
                       ("master_c", "RTF, verify master (C ctl, C plant)"),
                       ("own_loop", "RTF, ctypes C + CasADi RK4 loop")):
        rtf = r["real_time_factor"].get(key) or {}
        note = rtf.get("error") or f"{rtf.get('duration_s')} s simulated in {rtf.get('wall_time_s', 0):.2f} s"
        rows.append((label, _fmt(rtf.get("real_time_factor"), "x"), note[:70]))
    for prec in ("double", "float"):
        m4 = (r["cortex_m4"] or {}).get(prec) or {}
        if "text" in m4:
            rows.append((f"Cortex-M4F {prec}: text/data/bss",
                         f"{m4['text']}/{m4['data']}/{m4['bss']} B",
                         f"text budget {m4['text_budget']} B: {'ok' if m4['text_within_budget'] else 'OVER'}"))
            rows.append((f"Cortex-M4F {prec}: step stack", f"{m4['stack_step']} B",
                         f"generated {m4['stack']['generated_code']} + library {m4['stack']['library']}; "
                         f"budget {m4['stack_budget']} B: {'ok' if m4['stack_within_budget'] else 'OVER'}"))
        else:
            rows.append((f"Cortex-M4F {prec}", "n/a", (m4.get("error") or "skipped").splitlines()[0][:60]))
    arm = r["armhf"] or {}
    if "armhf_double_vs_host_max_abs_T" in arm:
        rows.append(("armhf (qemu) double vs x86", f"{arm['armhf_double_vs_host_max_abs_T']:.1e} N",
                     f"max |dT| over {arm['samples']} samples"))
        rows.append(("float vs double (armhf)", f"{arm['float_vs_double_max_abs_T']:.1e} N",
                     f"max |dT|; rms {arm['float_vs_double_rms_T']:.1e} N"))
    rows += emulation_rows(r.get(embedded.EMULATION_KEY) or {})
    lr = r.get("verify_long_run") or {}
    if "peak_rss_mb" in lr:
        rows.append((f"pvfc verify {lr['scenario']}", f"{lr['command_wall_time_s']:.1f} s",
                     f"{lr['duration_s']:g} s simulated, {lr['real_time_factor']:.0f}x real time, "
                     f"peak RSS {lr['peak_rss_mb']:.0f} MB (whole command)"))
    width = max(len(a) for a, _, _ in rows)
    vwidth = max(len(b) for _, b, _ in rows)
    lines = [f"pvfc bench: {r['robot']} ({r['samples']} recorded samples, h = {r['h']} s)"]
    lines += [f"  {a:<{width}}  {b:>{vwidth}}  {c}" for a, b, c in rows]
    return "\n".join(lines)


def _try(fn, *args) -> dict:
    try:
        return fn(*args)
    except EmbeddedError as exc:
        return {"error": str(exc)[:2000]}


def emulation_report(spec: RobotSpec, files: dict[str, str], traj: Trajectory, cache_dir: Path | None = None,
                     cross: bool = True) -> dict:
    """The bench.json entry of the emulated Cortex-M4 replay; {"error": ...} without qemu-system-arm (or
    the cross compiler), on a failed run, or with --no-cross."""
    if not cross:
        return {"error": "skipped (--no-cross)"}
    return _try(embedded.m4_emulation, spec, files, traj, cache_dir)


def run_bench(spec: RobotSpec, out: Path, steps: int = 200_000, duration: float = 10.0, samples: int | None = None,
              cross: bool = True, callgrind: bool = True, master: bool = True, robot_arg: str | None = None,
              cache_dir: Path | None = None, budgets: embedded.Budgets | None = None) -> dict:
    check_options(spec, steps, duration, samples)
    budgets = budgets or embedded.Budgets()
    out = output_dir(out, "--out")
    files = embedded.controller_files(spec)
    lib = host_library(spec, files, cache_dir)
    traj = record_closed_loop(spec, lib, duration)
    states = write_states(out / f"{spec.name}_states.bin", traj)
    sub = traj if samples is None else traj.head(min(samples, traj.samples))
    h = traj.h

    harness = timing_harness(spec, files, cache_dir)
    result: dict = {"pvfc_version": __version__, "robot": spec.name, "h": h, "samples": traj.samples,
                    "states_file": states.name, "machine": platform.machine(), "python": platform.python_version()}
    with one_cpu() as cpu:  # the C harness, the QP and the CasADi Function timed on the same core
        result["timing_cpu"] = cpu
        result.update(interleaved_timing(harness, states, traj.samples, steps, h, spec, sub))
        result.update(casadi_python_timing(spec, sub))
    cg = _try(callgrind_instructions, harness, states, h) if callgrind else {"error": "skipped (--no-callgrind)"}
    result["callgrind_instructions_per_step"] = cg.get("callgrind_instructions_per_step")
    result["callgrind"] = cg
    paths = ({key: _try(callgrind_instructions, harness, states, h, 1000, 3000, mode)
              for key, mode in PATH_RUNS.items()} if callgrind else {})
    # every sample in adaptive mode in a box 2 % as wide: law, structure, interval, minimax, finish
    result["callgrind_instructions_per_step_clipped"] = (paths.get("clipped") or {}).get(
        "callgrind_instructions_per_step")
    # the same box with the paper's distribution: law, minimax, A (matrix or structure kernel), finish
    result["callgrind_instructions_per_step_clipped_line"] = (paths.get("clipped_line") or {}).get(
        "callgrind_instructions_per_step")
    result["callgrind_paths"] = {key: {k: v for k, v in r.items() if k != "callgrind_self"} for key, r in paths.items()}
    search = spec.controller.null_space_search
    result["null_space_search"] = search
    result["longest_path"] = (longest_path(spec.name, {k: r for k, r in paths.items() if "callgrind_per_call" in r},
                                           search, matrix_kernel(spec))
                              if paths else {"error": "skipped (--no-callgrind)"})
    result["casadi_instructions"] = kernel_instructions(spec)

    rtf = {"own_loop": {"duration_s": duration, "wall_time_s": traj.loop_seconds,
                        "real_time_factor": duration / traj.loop_seconds,
                        "loop": "Python loop: C controller (ctypes) + CasADi RK4 plant (records the states)"}}
    for key, backend in (("master", "fmu"), ("master_c", "c")):
        if not master:
            rtf[key] = {"error": "skipped (--no-master)"}
            continue
        try:
            rtf[key] = master_real_time_factor(spec, robot_arg, cache_dir or default_cache_dir(), backend)
        except (ImportError, RuntimeError, OSError, ValueError) as exc:
            rtf[key] = {"error": f"pvfc verify master ({backend} backend) unavailable: {exc}"}
    result["real_time_factor"] = rtf
    result["verify_long_run"] = (long_run(spec, robot_arg, cache_dir or default_cache_dir()) if master
                                 else {"error": "skipped (--no-master)"})

    if cross:
        result["cortex_m4"] = {("float" if f else "double"): _try(embedded.m4_report, spec, files, f, cache_dir,
                                                                    budgets)
                               for f in (False, True)}
        result["armhf"] = _try(embedded.compare_replays, spec, files, traj, cache_dir)
    else:
        result["cortex_m4"] = {"double": {"error": "skipped (--no-cross)"}, "float": {"error": "skipped (--no-cross)"}}
        result["armhf"] = {"error": "skipped (--no-cross)"}
    result[embedded.EMULATION_KEY] = emulation_report(spec, files, traj, cache_dir, cross)

    c = result["c_step_ns"]
    rounds = result["timing_rounds"]
    result["ratios"] = {"qp_over_c": float(np.median(rounds["qp_over_c"])),
                        "qp_direct_over_c": float(np.median(rounds["qp_direct_over_c"])),
                        "casadi_over_c": result["casadi_python_step_ns"] / c}
    result["targets"] = targets(result, is_shipped(spec))
    (out / "bench.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result


MAX_RECORDED_SAMPLES = 10_000_000  # the recorded run is held in memory, several arrays per sample


def check_options(spec: RobotSpec, steps: int, duration: float, samples: int | None) -> None:
    """Refuse bad option values before any work (SpecError: exit status 2, naming the option and the value)."""
    if steps < C_BATCH:
        raise SpecError(f"--steps must be at least {C_BATCH} (one timed batch), got {steps}")
    h = float(spec.controller.period)
    if not (math.isfinite(duration) and duration >= h):
        raise SpecError(f"--duration must be at least one control period ({h:g} s), got {duration:g}")
    if duration / h > MAX_RECORDED_SAMPLES:
        raise SpecError(f"--duration {duration:g} s is {duration / h:.3g} periods of {h:g} s; at most "
                        f"{MAX_RECORDED_SAMPLES:.0e} are recorded")
    if samples is not None and samples < 1:
        raise SpecError(f"--samples must be >= 1 (or left out for all), got {samples}")


def run(args) -> int:
    spec = load_spec(args.robot)
    out = Path(args.out)
    try:
        result = run_bench(spec, out, args.steps, args.duration, args.samples, not args.no_cross,
                           not args.no_callgrind, not args.no_master, args.robot, budgets=embedded.budgets_of(args))
    except ToolMissing:
        raise  # a missing tool: the bench could not run (exit 2, pvfc.cli)
    except (EmbeddedError, subprocess.CalledProcessError) as exc:
        print(f"pvfc bench: error: {exc}", file=sys.stderr)
        return 1
    print(format_table(result))
    print(f"wrote {out / 'bench.json'}")
    return 0
