"""Embedded deployment proof: the generated controller cross-built for a Cortex-M4F and for armhf Linux.

- Cortex-M4F (arm-none-eabi-gcc, hard float, FPv4-SP): the firmware example (package data, bench/firmware)
  linked
  into a bare-metal image, double and float builds; text/data/bss, the step's worst-case stack, and a
  check that no heap or stdio symbol is in the image.
- armhf Linux (arm-linux-gnueabihf-gcc -static, run under qemu-arm): the recorded seed states replayed
  through the controller, compared with the same replay built for the host.

`pvfc embedded [--robot SPEC] [--out DIR]` prints the sizes and writes embedded.json.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from dataclasses import dataclass
from importlib.resources import files as package_files
from pathlib import Path

import numpy as np

from pvfc.bench.bench_trajectory import Trajectory, read_replay, write_states
from pvfc.bench.embedded_build import (
    ARMHF_LINUX,
    CORTEX_M4,
    HOST,
    BuildRequest,
    BuildResult,
    EmbeddedError,
    Target,
    bench_c_files,
    build,
    float_define,
    read_files,
    require_tool,
    robot_defines,
)
from pvfc.bench.embedded_build import run as run_tool
from pvfc.codegen.generate import render_controller
from pvfc.modeling.spec import RobotSpec, load_spec
from pvfc.paths import output_dir

TEXT_BUDGET = 32 * 1024    # bytes of flash for the Cortex-M4 image
STACK_BUDGET = 2 * 1024    # bytes of stack for one step, worst call path

FIRMWARE_DIR = Path(str(package_files("pvfc.bench") / "firmware"))
FIRMWARE_COMMON = ["firmware.c", "firmware.h", "board.h"]
M4_STARTUP = ["startup_cortex_m4.c", "cortex_m4.ld"]
FIRMWARE_BOARD = {CORTEX_M4.name: ["board_cortex_m4.c", *M4_STARTUP], ARMHF_LINUX.name: ["board_linux.c"],
                  HOST.name: ["board_linux.c"]}
M4_IMAGE_FILES = ["pvfc_robot.h", "m4_image.c"]
REPLAY_FILES = ["pvfc_robot.h", "pvfc_states.h", "pvfc_replay.c"]

# Symbols that mean the image pulls in the heap or stdio (newlib names included: _*_r, _sbrk...).
FORBIDDEN_SYMBOLS = frozenset({
    "malloc", "free", "calloc", "realloc", "sbrk", "_sbrk", "_sbrk_r", "_malloc_r", "_free_r", "_calloc_r",
    "_realloc_r", "printf", "fprintf", "sprintf", "snprintf", "vprintf", "vfprintf", "puts", "fputs", "putchar",
    "fputc", "fwrite", "_printf_r", "_fprintf_r", "_vfprintf_r", "_puts_r", "_fwrite_r", "__sfvwrite_r",
    "_write", "_write_r", "fopen", "_fopen_r", "stdout", "stderr",
})


def controller_files(spec: RobotSpec) -> dict[str, str]:
    """The generated controller sources (render_controller), without its documentation."""
    return {k: v for k, v in render_controller(spec).items() if k.endswith((".c", ".h"))}


def _example_files(names: list[str]) -> dict[str, str]:
    if not FIRMWARE_DIR.is_dir():
        raise EmbeddedError(f"firmware example not found at {FIRMWARE_DIR} (a broken installation: it is package data)")
    return read_files(FIRMWARE_DIR, names)


def firmware_files(target: Target) -> dict[str, str]:
    return _example_files(FIRMWARE_COMMON + FIRMWARE_BOARD[target.name])


def build_firmware(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool,
                   cache_dir: Path | None = None) -> BuildResult:
    """The firmware example + controller, linked for `target` (written for the seed robot's API)."""
    if spec.name != "seed":
        raise EmbeddedError(f"the firmware example is written for the seed robot's API, not {spec.name!r}")
    extra = ("-T", "cortex_m4.ld") if target is CORTEX_M4 else ()
    req = BuildRequest(target, tuple(sorted({**files, **firmware_files(target)}.items())),
                       float_define(spec.name, use_float), link="firmware.elf", link_flags=extra)
    return build(req, cache_dir)


def build_m4_image(spec: RobotSpec, files: dict[str, str], use_float: bool,
                   cache_dir: Path | None = None) -> tuple[BuildResult, str]:
    """The Cortex-M4 image sizes are measured on: the firmware example for seed, else a minimal
    init + step loop (bench/c/m4_image.c) on the same start-up code and memory map."""
    if spec.name == "seed":
        return build_firmware(spec, files, CORTEX_M4, use_float, cache_dir), "bench/firmware"
    sources = {**files, **bench_c_files(M4_IMAGE_FILES), **_example_files(M4_STARTUP)}
    req = BuildRequest(CORTEX_M4, tuple(sorted(sources.items())),
                       (*robot_defines(spec.name), *float_define(spec.name, use_float)), link="firmware.elf",
                       link_flags=("-T", "cortex_m4.ld"))
    return build(req, cache_dir), "bench/c/m4_image.c + bench/firmware start-up"


def build_replay(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool,
                 cache_dir: Path | None = None) -> BuildResult:
    req = BuildRequest(target, tuple(sorted({**files, **bench_c_files(REPLAY_FILES)}.items())),
                       (*robot_defines(spec.name), *float_define(spec.name, use_float)), link="pvfc_replay")
    return build(req, cache_dir)


def build_objects(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool,
                  cache_dir: Path | None = None) -> BuildResult:
    return build(BuildRequest(target, tuple(sorted(files.items())), float_define(spec.name, use_float)), cache_dir)


# --- sizes, symbols, stack -------------------------------------------------------------------------

def image_size(target: Target, path: Path) -> dict[str, int]:
    """Berkeley text/data/bss of an ELF image (text includes read-only data and the vector table)."""
    out = run_tool([target.tool("size"), str(path)], what="size")
    fields = out.splitlines()[1].split()
    return {"text": int(fields[0]), "data": int(fields[1]), "bss": int(fields[2])}


def symbols(target: Target, path: Path) -> set[str]:
    """Every symbol name nm lists, defined or undefined."""
    out = run_tool([target.tool("nm"), str(path)], what="nm")
    return {line.split()[-1] for line in out.splitlines() if line.strip() and not line.endswith(":")}


def forbidden_symbols(target: Target, path: Path) -> list[str]:
    return sorted(symbols(target, path) & FORBIDDEN_SYMBOLS)


def _base(name: str) -> str:
    # .su says "f0.constprop", the ELF "f0.constprop.0": compare by the C name.
    return name.split(".")[0]


def read_stack_usage(su_files: list[Path]) -> dict[str, tuple[int, str]]:
    """{function: (bytes, qualifier)} from gcc's -fstack-usage files."""
    usage = {}
    for path in su_files:
        for line in path.read_text().splitlines():
            loc, size, qualifier = line.rsplit("\t", 2)
            name = _base(loc.rsplit(":", 1)[-1])
            # f0 and its clone f0.constprop share a base name: keep the larger frame (an upper bound).
            if name not in usage or int(size) > usage[name][0]:
                usage[name] = (int(size), qualifier)
    return usage


_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
# Any branch (bl, b, b.w, beq.w...) to the start of another function is a call or a tail call.
_CALL = re.compile(r"\sb[a-z]*(?:\.[wn])?\s+[0-9a-f]+ <([^>+]+)>$")
_INDIRECT = re.compile(r"\sblx\s+r\d+")
_STR_PUSH = re.compile(r"\sstr(?:\.w)?\s+\w+,\s*\[sp,\s*#-(\d+)\]!")
_PUSH = re.compile(r"\s(push|stmdb|vpush)(?:\.w)?\s+(?:sp!,\s*)?\{([^}]*)\}")
_SUB_SP = re.compile(r"\s(?:sub|subw|sub\.w)\s+sp,\s*(?:sp,\s*)?#(\d+)")


def _reg_bytes(regs: str) -> int:
    total = 0
    for part in regs.split(","):
        part = part.strip()
        names = part.split("-")
        width = 8 if part.startswith("d") else 4
        if len(names) == 2:
            total += width * (int(names[1][1:]) - int(names[0][1:]) + 1)
        elif part:
            total += width
    return total


INDIRECT_CALL = "<indirect call>"


def disassembly_frames(target: Target, elf: Path) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Per-function frame bytes (all push/vpush/sub sp in the body: an upper bound) and direct callees."""
    out = run_tool([target.tool("objdump"), "-d", "--no-show-raw-insn", str(elf)], what="objdump")
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    current = None
    for line in out.splitlines():
        m = _FUNC.match(line)
        if m:
            current = _base(m.group(2))
            frames.setdefault(current, 0)
            calls.setdefault(current, set())
            continue
        if current is None:
            continue
        if (p := _PUSH.search(line)):
            frames[current] += _reg_bytes(p.group(2))
        elif (s := _SUB_SP.search(line)) or (s := _STR_PUSH.search(line)):
            frames[current] += int(s.group(1))
        if _INDIRECT.search(line):
            calls[current].add(INDIRECT_CALL)
        if (c := _CALL.search(line)) and _base(c.group(1)) != current:
            calls[current].add(_base(c.group(1)))
    return frames, calls


@dataclass(frozen=True)
class StackReport:
    chain: tuple[tuple[str, int, str], ...]   # worst call path: (function, bytes, where the figure is from)
    total: int
    su_chain: int                             # the generated code's share (step -> step_raw -> kernels), from .su
    dynamic: tuple[str, ...]                  # functions gcc marked dynamic (none expected)

    def as_dict(self) -> dict:
        return {"total": self.total, "generated_code": self.su_chain, "library": self.total - self.su_chain,
                "chain": [{"function": f, "bytes": b, "source": s} for f, b, s in self.chain],
                "dynamic": list(self.dynamic)}


def step_stack(target: Target, result: BuildResult, robot: str) -> StackReport:
    """Worst-case stack of one <robot>_pvfc_step call, by the deepest path of the static call graph.

    Frames of code compiled here come from gcc's .su files (exact); library code (libm, libgcc's soft
    double) has no .su, so its frames come from the prologues in the disassembly (push/vpush/sub sp,
    summed over the whole function: an upper bound). A tail call is counted as a call (also an upper bound).
    """
    su = read_stack_usage(result.stack_files())
    frames, calls = disassembly_frames(target, result.executable)
    memo: dict[str, tuple[int, tuple]] = {}

    def frame(fn: str) -> tuple[int, str]:
        return (su[fn][0], "su") if fn in su else (frames.get(fn, 0), "objdump")

    def deepest(fn: str, path: frozenset) -> tuple[int, tuple]:
        if fn in memo:
            return memo[fn]
        size, source = frame(fn)
        best: tuple[int, tuple] = (0, ())
        for callee in sorted(calls.get(fn, ())):
            if callee == INDIRECT_CALL:     # a function pointer: the static bound does not cover it
                raise EmbeddedError(f"{fn} makes an indirect call: no static stack bound")
            if callee in path:          # recursion would make the bound infinite: none in this code
                raise EmbeddedError(f"recursive call {fn} -> {callee}: no static stack bound")
            cand = deepest(callee, path | {callee})
            if cand[0] > best[0]:
                best = cand
        memo[fn] = (size + best[0], ((fn, size, source),) + best[1])
        return memo[fn]

    root = f"{robot}_pvfc_step"
    if root not in frames:
        raise EmbeddedError(f"{root} not in {result.executable}")
    total, chain = deepest(root, frozenset({root}))
    su_chain = sum(b for _, b, s in chain if s == "su")
    dynamic = tuple(sorted(f for f, (_, q) in su.items() if "dynamic" in q))
    return StackReport(chain, total, su_chain, dynamic)


def m4_report(spec: RobotSpec, files: dict[str, str], use_float: bool, cache_dir: Path | None = None) -> dict:
    """Sizes, stack and forbidden symbols of the Cortex-M4 firmware image of one precision."""
    fw, image = build_m4_image(spec, files, use_float, cache_dir)
    size = image_size(CORTEX_M4, fw.executable)
    stack = step_stack(CORTEX_M4, fw, spec.name)
    kernel_text = sum(image_size(CORTEX_M4, fw.objects[n])["text"] for n in files if n.endswith(".c"))
    return {
        "precision": "float" if use_float else "double",
        "image": image,
        **size,
        "controller_objects_text": kernel_text,
        "stack_step": stack.total,
        "stack": stack.as_dict(),
        "forbidden_symbols": forbidden_symbols(CORTEX_M4, fw.executable),
        "text_budget": TEXT_BUDGET,
        "stack_budget": STACK_BUDGET,
        "text_within_budget": size["text"] <= TEXT_BUDGET,
        "stack_within_budget": stack.total <= STACK_BUDGET,
    }


# --- replay and comparison ---------------------------------------------------------------------------

def replay(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool, states: Path, out: Path,
           cache_dir: Path | None = None):
    """Run the replay driver built for `target` (under its emulator) on a state file; parse its output."""
    exe = build_replay(spec, files, target, use_float, cache_dir).executable
    runner = [require_tool(r) for r in target.runner]
    run_tool([*runner, str(exe), str(states), str(out), repr(float(spec.controller.period))],
        what=f"replay on {target.name}")
    return read_replay(out, spec)


def compare_replays(spec: RobotSpec, files: dict[str, str], traj: Trajectory, cache_dir: Path | None = None) -> dict:
    """armhf double vs host double (bit-level agreement expected), float vs double (precision cost)."""
    with tempfile.TemporaryDirectory() as tmp:
        states = write_states(Path(tmp, "states.bin"), traj)
        host = replay(spec, files, HOST, False, states, Path(tmp, "host.bin"), cache_dir)
        arm = replay(spec, files, ARMHF_LINUX, False, states, Path(tmp, "arm.bin"), cache_dir)
        arm_f = replay(spec, files, ARMHF_LINUX, True, states, Path(tmp, "arm_f.bin"), cache_dir)
    return {
        "samples": traj.samples,
        "host_vs_ctypes_max_abs_T": float(np.max(np.abs(host.T - traj.T))),
        "armhf_double_vs_host_max_abs_T": float(np.max(np.abs(arm.T - host.T))),
        "armhf_double_vs_host_max_abs_tau": float(np.max(np.abs(arm.tau - host.tau))),
        "armhf_double_status_equal": bool(np.array_equal(arm.status, host.status)),
        "float_vs_double_max_abs_T": float(np.max(np.abs(arm_f.T - host.T))),
        "float_vs_double_rms_T": float(np.sqrt(np.mean((arm_f.T - host.T) ** 2))),
        "float_vs_double_max_abs_tau": float(np.max(np.abs(arm_f.tau - host.tau))),
        "float_status_equal": bool(np.array_equal(arm_f.status, host.status)),
    }


def run_firmware_linux(spec: RobotSpec, files: dict[str, str], iterations: int = 5, use_float: bool = False,
                       cache_dir: Path | None = None) -> str:
    """The firmware example built for armhf Linux, run under qemu-arm for a few ticks; its stdout."""
    exe = build_firmware(spec, files, ARMHF_LINUX, use_float, cache_dir).executable
    return run_tool([require_tool("qemu-arm"), str(exe), str(iterations)], what="firmware under qemu-arm")


def format_m4(report: dict) -> str:
    st = report["stack"]
    return (f"Cortex-M4F {report['precision']:6s}: text {report['text']} B (budget {TEXT_BUDGET}), "
            f"data {report['data']} B, bss {report['bss']} B, step stack {report['stack_step']} B "
            f"(generated {st['generated_code']} + library {st['library']}; budget {STACK_BUDGET}), "
            f"heap/stdio symbols: {', '.join(report['forbidden_symbols']) or 'none'}")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=None, help="write embedded.json here")


def run(args: argparse.Namespace) -> int:
    """Exit status 0: both images built without heap or stdio; 1: a build failed or the image allocates."""
    spec = load_spec(args.robot)
    files = controller_files(spec)
    report = {}
    for use_float in (False, True):
        key = "float" if use_float else "double"
        try:
            report[key] = m4_report(spec, files, use_float)
            print(format_m4(report[key]))
        except EmbeddedError as exc:
            report[key] = {"error": str(exc)}
            print(f"Cortex-M4F {key}: build failed:\n{exc}", file=sys.stderr)
    if args.out:
        out = output_dir(args.out, "--out")
        (out / "embedded.json").write_text(json.dumps(report, indent=2) + "\n")
    # Heap or stdio in the image is a hard failure; the budget is reported (the double build exceeds it).
    bad = [k for k, r in report.items() if "error" in r or r["forbidden_symbols"]]
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pvfc embedded", description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default=None)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
