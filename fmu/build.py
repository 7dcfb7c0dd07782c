"""Build an FMU: render its files, compile the binary for this platform, zip it.

`build_fmu(spec, out_dir, fmi_version=2, plant=False)` -> Path of
`out_dir/<robot>_fmi<v>.fmu` (controller) or `out_dir/<robot>_plant_fmi<v>.fmu` (plant).
The binary is compiled against the FMI headers that ship with fmpy (not vendored); the
archive's sources/ folder holds every other file needed to rebuild it (fmpy.build does so
with its own copy of the headers). The archive is byte-identical for the same input.
"""
from __future__ import annotations

import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from pvfc.codegen.cbuild import BuildError, BuildOptions, compile_shared
from pvfc.modeling.spec import RobotSpec

from .render import FmuKind, render_fmu

ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed timestamps: reproducible archives
# Compiler flags of the packaged binaries: only the fmi2* / fmi3* entry points (FMI2_Export / FMI3_Export,
# default visibility) are exported; the CasADi kernels (CASADI_SYMBOL_EXPORT emptied) and the generated
# controller API stay inside the binary. The shared FMI layer hides its own symbols in the sources too
# (pvfc_fmu.h), so an importer's build from sources/ cannot clash either.
HIDDEN_SYMBOL_FLAGS = ("-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=")


@dataclass(frozen=True)
class FmuBuildOptions:
    cc: str = "cc"
    opt: str = "-O2"
    with_binary: bool = True  # False: a source-only FMU (importers build it themselves)


def fmi_headers_dir() -> Path:
    """The FMI 2 / 3 headers fmpy ships (fmpy/c-code)."""
    import fmpy

    path = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    if not (path / "fmi2Functions.h").is_file() or not (path / "fmi3Functions.h").is_file():
        raise BuildError(f"FMI headers not found in {path}; is fmpy installed completely?")
    return path


def platform_dir(fmi_version: int) -> str:
    import fmpy

    return fmpy.platform if fmi_version == 2 else fmpy.platform_tuple


def shared_library_suffix() -> str:
    import fmpy

    return fmpy.sharedLibraryExtension


def fmu_filename(spec: RobotSpec, fmi_version: int, plant: bool = False) -> str:
    return f"{spec.name}{'_plant' if plant else ''}_fmi{fmi_version}.fmu"


def compile_binary(source_dir: Path, out: Path, options: FmuBuildOptions = FmuBuildOptions()) -> Path:
    """All .c files of source_dir -> shared library `out`, strict warnings, FMI headers from fmpy."""
    sources = sorted(p.name for p in source_dir.glob("*.c"))
    if not sources:
        raise BuildError(f"no C sources in {source_dir}")
    out.parent.mkdir(parents=True, exist_ok=True)
    return compile_shared(sources, out, source_dir, f"the FMU in {source_dir}",
                          BuildOptions(cc=options.cc, opt=options.opt),
                          (*HIDDEN_SYMBOL_FLAGS, f"-I{fmi_headers_dir()}", "-I."))


def write_zip(root: Path, target: Path) -> Path:
    """Zip the tree under root with sorted names and fixed dates."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(target.suffix + ".part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in root.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(root).as_posix(), date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())
    tmp.replace(target)
    return target


def build_fmu(spec: RobotSpec, out_dir: Path | str, fmi_version: int = 2, plant: bool = False,
              options: FmuBuildOptions = FmuBuildOptions()) -> Path:
    """Write out_dir/<robot>[_plant]_fmi<v>.fmu and return its path."""
    files = render_fmu(spec, fmi_version, plant)
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="pvfc_fmu_") as tmp:
        root = Path(tmp)
        for rel, text in files.items():
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        if options.with_binary:
            ident = FmuKind(plant).model_identifier(spec)
            binary = root / "binaries" / platform_dir(fmi_version) / f"{ident}{shared_library_suffix()}"
            compile_binary(root / "sources", binary, options)
        return write_zip(root, out_dir / fmu_filename(spec, fmi_version, plant))
