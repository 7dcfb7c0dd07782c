"""Compile the generated controller C and a C plant step into a build directory, once per content.

Libraries are named by a hash of their rendered C sources (and the compiler), so a build directory
can be shared by a process pool, reused across runs, and never serves a stale library: any change in
the spec, modeling/ or the code generators changes the sources, hence the name. Writes go to a temporary name first and are renamed into place, so two
processes building the same library at once do not see half-written files.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from pvfc.codegen.cbuild import BuildOptions, build_shared
from pvfc.codegen.generate import banner, casadi_sources, render_controller, write_files
from pvfc.modeling.controller import Controller
from pvfc.modeling.plant import Plant
from pvfc.modeling.robot import RobotModel
from pvfc.modeling.spec import RobotSpec


@dataclass(frozen=True)
class PlantOptions:
    # RK4 steps per control period; the plant is smooth except at wall contact.
    substeps: int = 1


def _key(files: dict[str, str], *parts: object) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    h.update("\n".join(str(p) for p in parts).encode())
    return h.hexdigest()[:16]


def _atomic_build(build_dir: Path, name: str, make) -> Path:
    """Build `name` in build_dir with make(tmp_dir) -> path of the built file, unless it exists."""
    build_dir = Path(build_dir)
    target = build_dir / name
    if target.exists():
        return target
    build_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=build_dir, prefix=".build-") as tmp:
        built = make(Path(tmp))
        os.replace(built, target)
    return target


def cached_library(spec: RobotSpec, build_dir: Path, files: dict[str, str], stem: str, cc: str = "cc") -> Path:
    """Shared library built from rendered `files`, cached in build_dir under a hash of their content."""
    name = f"lib{spec.name}_{stem}_{_key(files, cc)}.so"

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


def plant_library(spec: RobotSpec, build_dir: Path, options: PlantOptions = PlantOptions(),
                  cc: str = "cc") -> Path:
    """Shared library exporting `<robot>_plant_rk4` (CasADi calling convention), from modeling.plant."""
    fn = Plant(RobotModel(spec)).rk4_step(options.substeps)
    source, header = casadi_sources([fn], f"{spec.name}_plant")
    files = {f"{spec.name}_plant.c": f"/* {banner(spec)} */\n" + source, f"{spec.name}_plant.h": header}
    return cached_library(spec, build_dir, files, "plant", cc)


def fmu_archive(spec: RobotSpec, build_dir: Path, plant: bool = False, cc: str = "cc") -> Path:
    """The controller (or plant) FMI 2.0 Co-Simulation FMU of `spec`, built by pvfc.fmu.build.build_fmu."""
    try:
        from pvfc.fmu.build import FmuBuildOptions, build_fmu, fmu_filename
        from pvfc.fmu.render import render_fmu
    except ImportError as exc:
        raise RuntimeError("the FMU backend needs pvfc.fmu.build.build_fmu, which is not available "
                           "in this installation; use --backend c") from exc
    files = render_fmu(spec, 2, plant)
    name = f"{_key(files, cc)}_{fmu_filename(spec, 2, plant)}"

    def make(tmp: Path) -> Path:
        return Path(build_fmu(spec, tmp, fmi_version=2, plant=plant, options=FmuBuildOptions(cc=cc)))

    return _atomic_build(build_dir, name, make)
