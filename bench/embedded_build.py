"""Cross builds of the generated controller: toolchains, strict flags, a content-addressed build cache.

A build is a flat set of files (generated controller + drivers, as {name: text}) compiled with one
target's compiler and optionally linked, in an entry of pvfc.buildcache (keyed on every input: texts,
flags, compiler path and version).
"""
from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from pvfc.buildcache import cache_key, cached_directory, compiler_identity, default_cache_dir
from pvfc.codegen.cbuild import STRICT_FLAGS

# The embedded flag set: strict C99, -O2, per-function sections for --gc-sections and
# per-function stack figures (.su files).
COMMON_FLAGS = (*STRICT_FLAGS, "-fstack-usage", "-ffunction-sections", "-fdata-sections")
CORTEX_M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
# The generated code never reads errno, so this changes no result; without it gcc follows each single-precision
# square root on the FPU with a library call that would set errno for a negative argument (1.5 KB of spatial8's
# float image). Part of the flags the firmware example documents (bench/firmware/README.md).
CORTEX_M4_MATH_FLAGS = ("-fno-math-errno",)

BENCH_C_DIR = Path(__file__).resolve().parent / "c"


class EmbeddedError(RuntimeError):
    """A cross build or run failed; the message names the command and carries its output."""


class ToolMissing(EmbeddedError):
    """A required tool (cross compiler, qemu, valgrind) is not installed."""


@dataclass(frozen=True)
class Target:
    name: str
    cc: str
    arch_flags: tuple[str, ...] = ()
    link_flags: tuple[str, ...] = ()
    libs: tuple[str, ...] = ("-lm",)
    binutils_prefix: str = ""      # e.g. "arm-none-eabi-" for size/nm/objdump
    runner: tuple[str, ...] = ()   # emulator prefix for running executables (qemu-arm)
    opt: str = "-O2"               # -Os for flash-bound microcontrollers

    def tool(self, name: str) -> str:
        return require_tool(self.binutils_prefix + name)


# Bare metal: no start files (the firmware brings its vector table), newlib nano for libm's needs.
CORTEX_M4 = Target("cortex-m4", "arm-none-eabi-gcc", (*CORTEX_M4_FLAGS, *CORTEX_M4_MATH_FLAGS),
                   ("-nostartfiles", "--specs=nano.specs", "-Wl,--gc-sections"),
                   ("-lm",), "arm-none-eabi-", opt="-Os")
# armhf Linux, static so that qemu-arm runs it without an ARM sysroot.
ARMHF_LINUX = Target("armhf-linux", "arm-linux-gnueabihf-gcc", (), ("-static",), ("-lm",),
                     "arm-linux-gnueabihf-", ("qemu-arm",))
HOST = Target("host", "cc")


def require_tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ToolMissing(f"{name} not found on PATH (.ci/run installs the cross toolchains, qemu-user and valgrind)")
    return path




@dataclass(frozen=True)
class BuildRequest:
    target: Target
    files: tuple[tuple[str, str], ...]          # (name, text), written flat into the build directory
    defines: tuple[str, ...] = ()
    link: str | None = None                     # name of the linked executable, or None: objects only
    link_flags: tuple[str, ...] = ()

    @property
    def c_files(self) -> list[str]:
        return sorted(name for name, _ in self.files if name.endswith(".c"))

    def key(self, cc_path: str) -> str:
        return cache_key(dict(self.files), self.target, compiler_identity(cc_path), COMMON_FLAGS, self.defines,
                         self.link, self.link_flags)


@dataclass(frozen=True)
class BuildResult:
    directory: Path
    objects: dict[str, Path] = field(default_factory=dict)   # source name -> object
    executable: Path | None = None

    def stack_files(self) -> list[Path]:
        return sorted(self.directory.glob("*.su"))


def read_files(directory: Path, names: list[str] | None = None) -> dict[str, str]:
    directory = Path(directory)
    paths = [directory / n for n in names] if names is not None else sorted(p for p in directory.iterdir()
                                                                            if p.is_file())
    return {p.name: p.read_text(encoding="utf-8") for p in paths}


def _run(cmd: list[str], cwd: Path, what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, check=False)
    # Warnings are errors here: any diagnostic at all fails the build, with the compiler's own text.
    if proc.returncode != 0 or proc.stderr.strip():
        raise EmbeddedError(f"{what} failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stderr}")


def _compile_into(req: BuildRequest, cc: str, work: Path) -> None:
    for name, text in req.files:
        (work / name).write_text(text, encoding="utf-8")
    for name in req.c_files:
        obj = Path(name).with_suffix(".o").name
        _run([cc, *req.target.arch_flags, *COMMON_FLAGS, req.target.opt, *req.defines, "-I.", "-c", name, "-o", obj],
             work, f"compiling {name} for {req.target.name}")
    if req.link:
        objs = [Path(n).with_suffix(".o").name for n in req.c_files]
        _run([cc, *req.target.arch_flags, *req.target.link_flags, *req.link_flags, *objs, *req.target.libs,
              "-o", req.link, f"-Wl,-Map={req.link}.map"], work, f"linking {req.link} for {req.target.name}")


def build(req: BuildRequest, cache_dir: Path | None = None) -> BuildResult:
    """Compile (and link) `req` in its cache directory, building it first if it is not there."""
    cc = require_tool(req.target.cc)
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    final = cached_directory(cache_dir, f"{req.target.name}-{req.key(cc)}", lambda work: _compile_into(req, cc, work))
    objects = {n: final / Path(n).with_suffix(".o").name for n in req.c_files}
    return BuildResult(final, objects, final / req.link if req.link else None)


def bench_c_files(names: list[str]) -> dict[str, str]:
    return read_files(BENCH_C_DIR, names)


def robot_defines(robot: str) -> tuple[str, ...]:
    """Macros through which the drivers in bench/c name the robot's generated API."""
    return (f"-DPVFC_ROBOT={robot}", f"-DPVFC_ROBOT_UPPER={robot.upper()}", f'-DPVFC_HEADER="{robot}_pvfc.h"')


def precision_defines(robot: str, use_float: bool) -> tuple[str, ...]:
    """The precision's macro; the double builds have the controller's own sin, cos and exp too (<ROBOT>_OWN_MATH,
    as the float builds always do), so that every target's build computes the same bits and the images hold no
    libm argument reduction."""
    return (f"-D{robot.upper()}_USE_FLOAT",) if use_float else (f"-D{robot.upper()}_OWN_MATH",)


def run(cmd: list[str], cwd: Path | None = None, what: str = "") -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, check=False)
    if proc.returncode != 0:
        raise EmbeddedError(f"{what or cmd[0]} failed (exit {proc.returncode}): {' '.join(map(str, cmd))}\n"
                            f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc.stdout
