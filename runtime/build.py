"""Compile the generated controller C, the C plant step, the bench's C loop and the FMUs, once per content,
into the build cache (pvfc.buildcache: keyed on the sources, the compiler's path and version and the flags).
"""
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib.resources import files as package_files
from pathlib import Path

import casadi as ca

from pvfc.buildcache import cache_key, cached_directory, compiler_identity
from pvfc.codegen.cbuild import STRICT_FLAGS, BuildOptions, build_shared, compile_shared
from pvfc.codegen.generate import banner, casadi_sources, render_controller, write_files
from pvfc.modeling.controller import Controller
from pvfc.modeling.plant import Plant
from pvfc.modeling.robot import robot_model
from pvfc.modeling.spec import RobotSpec


def build_key(files: dict[str, str], options: BuildOptions, *parts: object) -> str:
    return cache_key(files, compiler_identity(options.cc), STRICT_FLAGS, options.opt, options.use_float,
                     options.extra, *parts)


def _atomic_build(build_dir: Path, name: str, make: Callable[[Path], Path]) -> Path:
    """The file `name`, built by make(work_dir) -> its path, in a cache entry of its own."""
    def into(work: Path) -> None:
        built = make(work)
        if built.resolve() != (work / name).resolve():
            os.replace(built, work / name)

    return cached_directory(build_dir, f"{name}.d", into) / name


@dataclass(frozen=True)
class PlantOptions:
    # RK4 steps per control period; the plant is smooth except at wall contact.
    substeps: int = 1


def cached_library(spec: RobotSpec, build_dir: Path, files: dict[str, str], stem: str, cc: str = "cc") -> Path:
    """Shared library built from rendered `files`, cached in build_dir under build_key."""
    name = f"lib{spec.name}_{stem}_{build_key(files, BuildOptions(cc=cc))}.so"

    def make(tmp: Path) -> Path:
        src = tmp / "src"
        write_files(files, src)
        return build_shared(spec, src, tmp / name, BuildOptions(cc=cc))

    return _atomic_build(build_dir, name, make)


def controller_library(spec: RobotSpec, build_dir: Path, cc: str = "cc") -> Path:
    """Shared library of the generated C controller of `spec` (rendered fresh from the spec)."""
    return cached_library(spec, build_dir, render_controller(spec, Controller(spec)), "pvfc", cc)


def plant_function_name(spec: RobotSpec) -> str:
    return f"{spec.name}_plant_rk4"


def signals_function_name(spec: RobotSpec) -> str:
    return f"{spec.name}_bench_signals"


def plant_library(spec: RobotSpec, build_dir: Path, options: PlantOptions = PlantOptions(),
                  cc: str = "cc", plant_spec: RobotSpec | None = None) -> Path:
    """Shared library exporting `<robot>_plant_rk4` and `<robot>_bench_signals` (CasADi calling convention):
    the RK4 step of `plant_spec` (default: the controller's robot; another one for model mismatch) and the
    derived signals of runtime.analysis at the plant's true state."""
    from .analysis import Analyzer

    fn = Plant(robot_model(plant_spec or spec)).rk4_step(options.substeps)
    signals = Analyzer(spec, plant_spec=plant_spec).signal_function
    source, header = casadi_sources([_renamed(fn, plant_function_name(spec)), signals], f"{spec.name}_plant")
    files = {f"{spec.name}_plant.c": f"/* {banner(spec)} */\n" + source, f"{spec.name}_plant.h": header}
    return cached_library(spec, build_dir, files, "plant", cc)


def _renamed(fn, name: str):
    """The plant of a mismatched robot keeps the controller robot's function names."""
    if fn.name() == name:
        return fn
    sx_in = fn.sx_in()
    return ca.Function(name, sx_in, fn.call(sx_in), fn.name_in(), fn.name_out())


BENCH_C_SOURCES = ("pvfc_master.c", "pvfc_io.c", "pvfc_io.h")


def bench_library(build_dir: Path, cc: str = "cc") -> Path:
    """libpvfc_bench_<key>.so: the C master loop with the sensing/actuation model (robot-independent)."""
    root = package_files("pvfc.runtime") / "c"
    sources = {name: (root / name).read_text() for name in BENCH_C_SOURCES}
    options = BuildOptions(cc=cc)
    name = f"libpvfc_bench_{build_key(sources, options)}.so"

    def make(tmp: Path) -> Path:
        write_files(sources, tmp)
        return compile_shared([s for s in BENCH_C_SOURCES if s.endswith(".c")], tmp / name, tmp, "the bench loop",
                              options)

    return _atomic_build(build_dir, name, make)


def fmu_archive(spec: RobotSpec, build_dir: Path, plant: bool = False, cc: str = "cc") -> Path:
    """The controller (or plant) FMI 2.0 Co-Simulation FMU of `spec`, built by pvfc.fmu.build.build_fmu."""
    try:
        from pvfc.fmu.build import FmuBuildOptions, build_fmu, fmu_filename
        from pvfc.fmu.render import render_fmu
    except ImportError as exc:
        raise RuntimeError("the FMU backend needs pvfc.fmu.build.build_fmu, which is not available "
                           "in this installation; use --backend c") from exc
    files = render_fmu(spec, 2, plant)
    import pvfc.fmu.build as fmu_build

    # the FMU's flags live in pvfc.fmu.build: its text is part of the key
    name = f"{build_key(files, BuildOptions(cc=cc), Path(fmu_build.__file__).read_text())}_" \
           f"{fmu_filename(spec, 2, plant)}"

    def make(tmp: Path) -> Path:
        return Path(build_fmu(spec, tmp, fmi_version=2, plant=plant, options=FmuBuildOptions(cc=cc)))

    return _atomic_build(build_dir, name, make)
