"""Embedded deployment proof: the generated controller cross-built for a Cortex-M4F and for armhf Linux.

- Cortex-M4F (arm-none-eabi-gcc, hard float, FPv4-SP): the firmware example (package data, bench/firmware)
  linked
  into a bare-metal image, double and float builds; text/data/bss, the step's worst-case stack, and a
  check that no heap or stdio symbol is in the image.
- armhf Linux (arm-linux-gnueabihf-gcc -static, run under qemu-arm): the recorded seed states replayed
  through the controller, compared with the same replay built for the host.
- Cortex-M4 emulated (qemu-system-arm -M mps2-an386: Cortex-M4 + FPU, bare metal): the same replay as a
  firmware image (bench/c/m4_qemu_replay.c on the board support bench/c/mps2_an386.c, semihosting for the
  host files), compared with the x86 build of the same precision, and its instructions per step counted
  by the emulator (-icount shift=0 and the board's timer; see m4_emulation).

`pvfc embedded [--robot SPEC] [--out DIR]` prints the sizes and writes embedded.json.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import re
import subprocess
import sys
import tempfile
import time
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
    ToolMissing,
    bench_c_files,
    build,
    precision_defines,
    read_files,
    require_tool,
    robot_defines,
)
from pvfc.bench.embedded_build import run as run_tool
from pvfc.codegen.generate import render_controller
from pvfc.modeling.spec import RobotSpec, load_spec
from pvfc.paths import output_dir

# Bytes of flash and of stack (one step, worst call path) for the Cortex-M4 float image. The float build
# links no libm transcendental (it has its own sin, cos, exp), whose reduction tables cost about 3 KB of flash
# and 0.4 KB of stack: the seed's image is 30.8 KB with a 0.9 KB step stack. The 16 KiB would need a
# law kernel of half its size (13.9 KB alone at -Os).
TEXT_BUDGET = 32 * 1024
STACK_BUDGET = 1024


@dataclass(frozen=True)
class Budgets:
    """What the user's part can hold: the image's flash (text) and the step's worst-case stack, in bytes.
    Reported against, never a failure (the soft-float double build is over a small part's flash)."""
    flash: int = TEXT_BUDGET
    stack: int = STACK_BUDGET


def _bytes(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of bytes, got {text!r}")
    return value


def budget_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--flash-budget", type=_bytes, default=TEXT_BUDGET, metavar="BYTES",
                   help=f"flash the image may use (text), reported against (default {TEXT_BUDGET}: 32 KiB)")
    p.add_argument("--stack-budget", type=_bytes, default=STACK_BUDGET, metavar="BYTES",
                   help=f"worst-case stack of one step, reported against (default {STACK_BUDGET}: 1 KiB)")


def budgets_of(args: argparse.Namespace) -> Budgets:
    return Budgets(args.flash_budget, args.stack_budget)


FIRMWARE_DIR = Path(str(package_files("pvfc.bench") / "firmware"))
FIRMWARE_COMMON = ["firmware.c", "firmware.h", "board.h"]
M4_STARTUP = ["startup_cortex_m4.c", "cortex_m4.ld"]
FIRMWARE_BOARD = {CORTEX_M4.name: ["board_cortex_m4.c", *M4_STARTUP], ARMHF_LINUX.name: ["board_linux.c"],
                  HOST.name: ["board_linux.c"]}
M4_IMAGE_FILES = ["pvfc_robot.h", "m4_image.c"]
REPLAY_FILES = ["pvfc_robot.h", "pvfc_states.h", "pvfc_replay.c"]
# sinf, cosf, expf... evaluated in double and rounded: the same single-precision libm on every target. The
# float build computes sin, cos and exp itself (codegen/templates/float_math.c.j2); with this libm linked in,
# its replay must not change: the check that no libm function that rounds differently is on its path.
LIBM_DOUBLE = ("pvfc_libm_double.c",)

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
                       precision_defines(spec.name, use_float), link="firmware.elf", link_flags=extra)
    return build(req, cache_dir)


def build_m4_image(spec: RobotSpec, files: dict[str, str], use_float: bool,
                   cache_dir: Path | None = None) -> tuple[BuildResult, str]:
    """The Cortex-M4 image sizes are measured on: the firmware example for seed, else a minimal
    init + step loop (bench/c/m4_image.c) on the same start-up code and memory map."""
    if spec.name == "seed":
        return build_firmware(spec, files, CORTEX_M4, use_float, cache_dir), "bench/firmware"
    sources = {**files, **bench_c_files(M4_IMAGE_FILES), **_example_files(M4_STARTUP)}
    req = BuildRequest(CORTEX_M4, tuple(sorted(sources.items())),
                       (*robot_defines(spec.name), *precision_defines(spec.name, use_float)), link="firmware.elf",
                       link_flags=("-T", "cortex_m4.ld"))
    return build(req, cache_dir), "bench/c/m4_image.c + bench/firmware start-up"


def build_replay(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool,
                 cache_dir: Path | None = None, extra: tuple[str, ...] = ()) -> BuildResult:
    """bench/c/pvfc_replay.c + the controller (+ `extra` bench/c files, e.g. LIBM_DOUBLE) for `target`."""
    req = BuildRequest(target, tuple(sorted({**files, **bench_c_files([*REPLAY_FILES, *extra])}.items())),
                       (*robot_defines(spec.name), *precision_defines(spec.name, use_float)), link="pvfc_replay")
    return build(req, cache_dir)


def build_objects(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool,
                  cache_dir: Path | None = None) -> BuildResult:
    return build(BuildRequest(target, tuple(sorted(files.items())), precision_defines(spec.name, use_float)), cache_dir)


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


def largest_symbols(target: Target, path: Path, count: int = 12) -> dict[str, int]:
    """{symbol: bytes} of the `count` largest code and read-only data symbols of an image (nm -S): where
    the flash goes. Aliases (libgcc's __aeabi_dadd is __adddf3) are counted once, under one name."""
    out = run_tool([target.tool("nm"), "-S", "--size-sort", "-r", str(path)], what="nm -S")
    sizes: dict[str, int] = {}
    seen: set[str] = set()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTrRW" and parts[0] not in seen:
            seen.add(parts[0])
            sizes[parts[3]] = int(parts[1], 16)
    return dict(sorted(sizes.items(), key=lambda kv: -kv[1])[:count])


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


def m4_report(spec: RobotSpec, files: dict[str, str], use_float: bool, cache_dir: Path | None = None,
              budgets: Budgets | None = None) -> dict:
    """Sizes, stack and forbidden symbols of the Cortex-M4 firmware image of one precision."""
    budgets = budgets or Budgets()
    fw, image = build_m4_image(spec, files, use_float, cache_dir)
    size = image_size(CORTEX_M4, fw.executable)
    stack = step_stack(CORTEX_M4, fw, spec.name)
    kernel_text = sum(image_size(CORTEX_M4, fw.objects[n])["text"] for n in files if n.endswith(".c"))
    return {
        "precision": "float" if use_float else "double",
        "image": image,
        **size,
        "controller_objects_text": kernel_text,
        "largest_symbols": largest_symbols(CORTEX_M4, fw.executable),
        "stack_step": stack.total,
        "stack": stack.as_dict(),
        "forbidden_symbols": forbidden_symbols(CORTEX_M4, fw.executable),
        "text_budget": budgets.flash,
        "stack_budget": budgets.stack,
        "text_within_budget": size["text"] <= budgets.flash,
        "stack_within_budget": stack.total <= budgets.stack,
    }


# --- replay and comparison ---------------------------------------------------------------------------

def replay(spec: RobotSpec, files: dict[str, str], target: Target, use_float: bool, states: Path, out: Path,
           cache_dir: Path | None = None, extra: tuple[str, ...] = ()):
    """Run the replay driver built for `target` (under its emulator) on a state file; parse its output."""
    exe = build_replay(spec, files, target, use_float, cache_dir, extra).executable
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


# --- the replay on an emulated Cortex-M4 (QEMU mps2-an386) -----------------------------------------

QEMU_SYSTEM_ARM = "qemu-system-arm"
QEMU_MACHINE = "mps2-an386"           # ARM MPS2 + AN386 FPGA image: Cortex-M4 with FPv4-SP
QEMU_TIMEOUT_S = 300.0
EMULATION_KEY = "qemu_mps2_an386_cortex_m4"   # the key of bench.json
M4_QEMU_BOARD = ["mps2_an386.h", "mps2_an386.c", "mps2_an386.ld"]
M4_QEMU_REPLAY = ["pvfc_robot.h", "m4_qemu_replay.c"]
ICOUNT_SHIFT = 0                      # -icount shift=0: one guest instruction = 2**0 ns of virtual time
# Exit status of the board support (mps2_an386.h), for the error message.
MPS2_EXIT_MEANING = {2: "bad semihosting command line", 3: "a host file could not be opened",
                     4: "the state file is empty or not a whole number of rows", 5: "short read or write",
                     9: "fault exception (HardFault, BusFault...)"}
EMULATION_METHOD = (
    "qemu-system-arm -M mps2-an386 -icount shift=0 (every guest instruction advances virtual time by 1 ns); "
    "the CMSDK APB timer 0 (25 MHz of virtual time: 40 instructions per tick) is read before and after each "
    "chunk's step loop, with no semihosting inside it; the same loop without the step call is timed the same "
    "way and subtracted; instructions per step = (step ticks - loop ticks) * 40 / samples, so it includes the "
    "call and its argument set-up; a calibration loop of known length (2 instructions x 1e6) checks the 40. "
    "Debian's QEMU 7.2 ships no TCG plugins (no libinsn.so), hence the timer.")


def require_qemu_system() -> str:
    try:
        return require_tool(QEMU_SYSTEM_ARM)
    except ToolMissing:
        raise ToolMissing(f"{QEMU_SYSTEM_ARM} not found on PATH: the Cortex-M4 emulation needs QEMU's system "
                          f"emulator (Debian package qemu-system-arm, installed by .ci/run)") from None


def qemu_version(qemu: str | None = None) -> str:
    """First line of `qemu-system-arm --version`, e.g. 'QEMU emulator version 7.2.22 (Debian ...)'."""
    out = run_tool([qemu or require_qemu_system(), "--version"], what="qemu-system-arm --version")
    return out.splitlines()[0].strip() if out.strip() else "unknown"


def build_m4_qemu_image(sources: dict[str, str], defines: tuple[str, ...] = (), cache_dir: Path | None = None,
                        name: str = "image.elf") -> BuildResult:
    """A program (its own `int main(void)`) linked on the mps2-an386 board support: start-up with the FPU on,
    faults that end the emulation, semihosting I/O, the timer; main's return value is QEMU's exit status."""
    req = BuildRequest(CORTEX_M4, tuple(sorted({**sources, **bench_c_files(M4_QEMU_BOARD)}.items())), defines,
                       link=name, link_flags=("-T", "mps2_an386.ld"))
    return build(req, cache_dir)


def build_m4_qemu_replay(spec: RobotSpec, files: dict[str, str], use_float: bool,
                         cache_dir: Path | None = None, extra: tuple[str, ...] = ()) -> BuildResult:
    """bench/c/m4_qemu_replay.c + the controller (+ `extra` bench/c files), for any robot (the period is
    compiled in)."""
    defines = (*robot_defines(spec.name), *precision_defines(spec.name, use_float),
               f"-DPVFC_REPLAY_H={float(spec.controller.period)!r}")
    return build_m4_qemu_image({**files, **bench_c_files([*M4_QEMU_REPLAY, *extra])}, defines, cache_dir,
                               "m4_qemu_replay.elf")


def qemu_command(image: Path, args: list[str], qemu: str | None = None) -> list[str]:
    # The semihosting command line is IMAGE ARGS...; a comma inside an option value is written ",,".
    semi = ",".join(["enable=on", "target=native",
                     *(f"arg={a.replace(',', ',,')}" for a in [Path(image).name, *args])])
    return [qemu or require_qemu_system(), "-M", QEMU_MACHINE, "-nographic", "-monitor", "none",
            "-semihosting-config", semi, "-icount", f"shift={ICOUNT_SHIFT}", "-kernel", str(image)]


def run_m4_qemu(image: Path, args: list[str], cwd: Path, timeout: float = QEMU_TIMEOUT_S) -> tuple[str, float]:
    """Run a bare-metal image on qemu-system-arm -M mps2-an386 with semihosting (host files relative to
    `cwd`); returns (the console output, wall seconds). EmbeddedError when QEMU fails, the image exits
    non-zero (its message and what the status means) or it does not stop within `timeout` seconds."""
    cmd = qemu_command(image, args)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=timeout,
                              stdin=subprocess.DEVNULL, check=False)
    except subprocess.TimeoutExpired as exc:
        tail = (exc.stderr or b"")[-2000:]
        tail = tail.decode(errors="replace") if isinstance(tail, bytes) else tail
        raise EmbeddedError(f"{Path(image).name} on {QEMU_SYSTEM_ARM} -M {QEMU_MACHINE} did not stop within "
                            f"{timeout:g} s (a hung image: no semihosting exit): {' '.join(cmd)}\n{tail}") from None
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        if proc.returncode < 0:
            meaning = f"killed by signal {-proc.returncode}"
        else:
            meaning = MPS2_EXIT_MEANING.get(proc.returncode, "the image's own exit status, or QEMU's error")
        raise EmbeddedError(f"{Path(image).name} on {QEMU_SYSTEM_ARM} -M {QEMU_MACHINE} exited "
                            f"{proc.returncode} ({meaning}): {' '.join(cmd)}\n"
                            f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc.stdout + proc.stderr, wall


M4_REPORT_KEYS = ("samples", "chunks", "step_ticks", "loop_ticks", "timer_hz", "calibration_loops",
                  "calibration_ticks", "status_seen", "real_bytes")


def read_m4_report(path: Path) -> dict[str, int]:
    """The image's REPORT.txt: one line of "key value" pairs (unsigned integers), every M4_REPORT_KEYS."""
    try:
        words = path.read_text().split()
    except OSError as exc:
        raise EmbeddedError(f"the emulated replay wrote no report: {exc}") from None
    try:
        if len(words) % 2:
            raise ValueError("odd number of words")
        report = {k: int(v) for k, v in zip(words[::2], words[1::2])}
    except ValueError as exc:
        raise EmbeddedError(f"{path}: not a line of key value pairs ({exc}): {' '.join(words)[:200]!r}") from None
    missing = [k for k in M4_REPORT_KEYS if k not in report]
    if missing or report["samples"] <= 0 or report["calibration_ticks"] <= 0 or report["timer_hz"] <= 0:
        raise EmbeddedError(f"{path}: incomplete report (missing {missing}): {' '.join(words)[:200]!r}")
    return report


def emulated_replay(spec: RobotSpec, files: dict[str, str], use_float: bool, states: Path, work: Path,
                    cache_dir: Path | None = None, timeout: float = QEMU_TIMEOUT_S,
                    extra: tuple[str, ...] = ()) -> dict:
    """The replay image on the emulated Cortex-M4: its output (read_replay), the instruction counts, the run.
    `states` must be in `work`, where the image's output and report are written."""
    fw = build_m4_qemu_replay(spec, files, use_float, cache_dir, extra)
    tag = ("float" if use_float else "double") + ("_libm_double" if extra else "")
    out, report = f"m4_{tag}.bin", f"m4_{tag}.txt"
    work = Path(work)
    if Path(states).parent.resolve() != work.resolve():
        raise EmbeddedError(f"the state file must be in the emulation's directory {work}, not {states}")
    _, wall = run_m4_qemu(fw.executable, [Path(states).name, out, report], work, timeout)
    rep = read_m4_report(work / report)
    n = rep["samples"]
    expected_bytes = 4 if use_float else 8
    if rep.get("real_bytes") != expected_bytes:
        raise EmbeddedError(f"the {tag} image computes in {rep.get('real_bytes')}-byte reals")
    per_tick = 1e9 / (rep["timer_hz"] * 2 ** ICOUNT_SHIFT)
    calibrated = 2 * rep["calibration_loops"] / rep["calibration_ticks"]
    # Off by more than the timer reads around the calibration loop: -icount is not in effect.
    if abs(calibrated - per_tick) > 0.01 * per_tick:
        raise EmbeddedError(f"calibration: {calibrated:.3f} instructions per timer tick, expected {per_tick:g} "
                            f"(is -icount shift={ICOUNT_SHIFT} in effect?)")
    try:
        result = read_replay(work / out, spec)
    except (OSError, ValueError) as exc:
        raise EmbeddedError(f"the emulated {tag} replay's output: {exc}") from None
    if result.T.shape[0] != n:
        raise EmbeddedError(f"the emulated {tag} replay reports {n} samples but wrote {result.T.shape[0]} rows")
    size = image_size(CORTEX_M4, fw.executable)
    return {
        "replay": result,
        "samples": n,
        "instructions_per_step": (rep["step_ticks"] - rep["loop_ticks"]) * per_tick / n,
        "instructions_per_step_with_loop": rep["step_ticks"] * per_tick / n,
        "loop_overhead_per_step": rep["loop_ticks"] * per_tick / n,
        # each chunk's two timed loops are read to a tick: the per-step figure is exact to this
        "resolution_per_step": 2 * rep["chunks"] * per_tick / n,
        "step_ticks": rep["step_ticks"], "loop_ticks": rep["loop_ticks"], "chunks": rep["chunks"],
        "instructions_per_tick": per_tick, "calibration_instructions_per_tick": calibrated,
        "status_seen": rep["status_seen"],
        "image": {**size, "elf": fw.executable.name},
        "emulation_wall_s": wall,
    }


def agreement(m4, host, use_float: bool) -> dict:
    """How far an emulated replay is from the x86 one (both read_replay results)."""
    if m4.T.shape != host.T.shape:
        raise EmbeddedError(f"the emulated replay wrote {m4.T.shape[0]} rows, the x86 one {host.T.shape[0]}")
    dT = np.abs(m4.T - host.T)
    out = {"max_abs_dT_vs_x86": float(np.max(dT)),
           "max_abs_dtau_vs_x86": float(np.max(np.abs(m4.tau - host.tau))),
           "samples_T_bit_identical": int(np.sum(np.all(m4.T == host.T, axis=1))),
           "status_equal_x86": bool(np.array_equal(m4.status, host.status))}
    if use_float:   # in units in the last place of the x86 tension
        ulp = np.spacing(np.abs(host.T).astype(np.float32)).astype(np.float64)
        out["max_dT_in_float_ulps"] = float(np.max(dT / ulp))
    return out


def m4_emulation(spec: RobotSpec, files: dict[str, str], traj: Trajectory, cache_dir: Path | None = None,
                 precisions: tuple[str, ...] = ("float", "double"), timeout: float = QEMU_TIMEOUT_S) -> dict:
    """The recorded states replayed on an emulated Cortex-M4 (QEMU mps2-an386), float (on the FPU) and double
    (soft-float: over the 32 KiB flash budget of a real part, but the emulator's 4 MiB hold it), each compared
    with the x86 build of the same replay and precision (bench/c/pvfc_replay.c), with the instructions per
    step the emulator counts (EMULATION_METHOD).

    The float build computes sin, cos and exp itself in IEEE float arithmetic (libm's sinf/cosf/expf round
    differently on newlib and glibc), so with each target's own libm the two float replays agree bit for
    bit. The float replay is also run with one libm on both sides (LIBM_DOUBLE, "same_libm"): its
    "own_libm_bit_identical" says the float replays did not change with it (no libm function that rounds
    differently from target to target is on the float path); should the targets ever differ again, its
    figure tells whether libm is the cause. The float run is the required one: its failure raises; a
    failed double run is reported as an error."""
    qemu = require_qemu_system()
    result: dict = {"emulator": f"{QEMU_SYSTEM_ARM} -M {QEMU_MACHINE} (Cortex-M4 + FPv4-SP, bare metal)",
                    "qemu": qemu_version(qemu), "samples": traj.samples, "method": EMULATION_METHOD}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        states = write_states(work / "states.bin", traj)
        hosts, m4s = {}, {}
        for prec in precisions:
            use_float = prec == "float"
            hosts[prec] = replay(spec, files, HOST, use_float, states, work / f"host_{prec}.bin", cache_dir)
            try:
                run = emulated_replay(spec, files, use_float, states, work, cache_dir, timeout)
            except EmbeddedError as exc:
                if use_float:
                    raise
                result[prec] = {"error": str(exc)[:2000]}
                result[f"instructions_per_step_{prec}"] = result[f"max_abs_dT_vs_x86_{prec}"] = None
                continue
            m4s[prec] = run.pop("replay")
            result[prec] = entry = {**run, **agreement(m4s[prec], hosts[prec], use_float)}
            result[f"instructions_per_step_{prec}"] = entry["instructions_per_step"]
            result[f"max_abs_dT_vs_x86_{prec}"] = entry["max_abs_dT_vs_x86"]
            result[f"emulation_wall_s_{prec}"] = entry["emulation_wall_s"]
        if "float" in m4s:
            host = replay(spec, files, HOST, True, states, work / "host_float_libm_double.bin", cache_dir,
                          LIBM_DOUBLE)
            run = emulated_replay(spec, files, True, states, work, cache_dir, timeout, LIBM_DOUBLE)
            same = {"libm": "sinf, cosf, sincosf, expf... as (float)f((double)x) on both targets "
                            "(bench/c/pvfc_libm_double.c)",
                    **agreement(run["replay"], host, True), "emulation_wall_s": run["emulation_wall_s"],
                    "own_libm_bit_identical": bool(np.array_equal(run["replay"].T, m4s["float"].T)
                                                   and np.array_equal(host.T, hosts["float"].T))}
            result["float"]["same_libm"] = same
            result["max_abs_dT_vs_x86_float_same_libm"] = same["max_abs_dT_vs_x86"]
            if "double" in hosts:   # the float build's precision cost on the target
                result["float"]["max_abs_dT_vs_x86_double"] = float(np.max(np.abs(m4s["float"].T
                                                                                  - hosts["double"].T)))
    return result

def run_firmware_linux(spec: RobotSpec, files: dict[str, str], iterations: int = 5, use_float: bool = False,
                       cache_dir: Path | None = None) -> str:
    """The firmware example built for armhf Linux, run under qemu-arm for a few ticks; its stdout."""
    exe = build_firmware(spec, files, ARMHF_LINUX, use_float, cache_dir).executable
    return run_tool([require_tool("qemu-arm"), str(exe), str(iterations)], what="firmware under qemu-arm")


def format_m4(report: dict) -> str:
    st = report["stack"]
    return (f"Cortex-M4F {report['precision']:6s}: text {report['text']} B (budget {report['text_budget']}), "
            f"data {report['data']} B, bss {report['bss']} B, step stack {report['stack_step']} B "
            f"(generated {st['generated_code']} + library {st['library']}; budget {report['stack_budget']}), "
            f"heap/stdio symbols: {', '.join(report['forbidden_symbols']) or 'none'}")


def without_search(spec: RobotSpec) -> RobotSpec:
    """The same robot built without the search over the whole null space (tension_distribution = "paper_only")."""
    return dataclasses.replace(spec, controller=dataclasses.replace(spec.controller,
                                                                    tension_distribution="paper_only"))


def over_budget(report: dict) -> list[str]:
    """The precisions whose image was built and is over its flash budget."""
    return [k for k, r in report.items() if "text" in r and not r["text_within_budget"]]


def flash_hint(spec: RobotSpec, report: dict, smaller: dict[str, int]) -> str | None:
    """A note where an image is over the flash budget and holds the search over the whole null space: the text of
    the same image without it (`smaller`: precision -> bytes, measured) against the same budget. None where every
    image fits or the build has no search."""
    over = over_budget(report)
    if not over or not spec.controller.null_space_search:
        return None
    parts = []
    for key in over:
        r, text = report[key], smaller.get(key)
        if text is None:
            parts.append(f"{key} not measured")
        else:
            fits = "within the budget" if text <= r["text_budget"] else "over it too"
            parts.append(f"{key} {text} B, {fits}")
    return (f"note: over the flash budget with the search over the whole null space; tension_distribution = "
            f"\"paper_only\" under [controller] builds the paper's distribution alone: {'; '.join(parts)} "
            f"(docs/c-api.md, \"A smaller image: the paper's distribution only\")")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=None, help="write embedded.json here")
    budget_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Exit status 0: both images built without heap or stdio; 1: a build failed or the image allocates;
    2 (pvfc.cli): the cross toolchain is missing, nothing could be built."""
    spec = load_spec(args.robot)
    budgets = budgets_of(args)
    files = controller_files(spec)
    report = {}
    for use_float in (False, True):
        key = "float" if use_float else "double"
        try:
            report[key] = m4_report(spec, files, use_float, budgets=budgets)
            print(format_m4(report[key]))
        except ToolMissing:
            raise
        except EmbeddedError as exc:
            report[key] = {"error": str(exc)}
            print(f"Cortex-M4F {key}: build failed:\n{exc}", file=sys.stderr)
    over = over_budget(report)
    if over and spec.controller.null_space_search:
        # what the build without the search would need: measured, not guessed (it may not fit either)
        paper = without_search(spec)
        paper_files = controller_files(paper)
        smaller = {}
        for key in over:
            try:
                smaller[key] = m4_report(paper, paper_files, key == "float", budgets=budgets)["text"]
            except EmbeddedError:  # its figure is left out; the images above are the report
                continue
        hint = flash_hint(spec, report, smaller)
        if hint:
            print(hint)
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
