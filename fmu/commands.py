"""`pvfc fmu`: export the controller (or, with --plant, the plant) as Co-Simulation FMUs.

Writes DIR/<robot>_fmi2.fmu and DIR/<robot>_fmi3.fmu (DIR/<robot>_plant_fmi<v>.fmu with
--plant); --fmi-version 2 or 3 writes only that one. Every FMU carries its sources
(FMI 2 <SourceFiles>, FMI 3 sources/buildDescription.xml) and a binary for this platform.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pvfc.codegen.cbuild import BuildError
from pvfc.modeling.spec import load_spec
from pvfc.paths import output_dir


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: build/fmu/<robot>)")
    p.add_argument("--fmi-version", choices=("2", "3", "both"), default="both",
                   help="FMI version of the FMU (default: both, one file each)")
    p.add_argument("--plant", action="store_true",
                   help="export the plant (robot, cables, optional wall; RK4) instead of the controller")
    p.add_argument("--source-only", action="store_true",
                   help="leave out the binary: importers build the FMU from its sources")
    p.add_argument("--cc", default="cc", help="C compiler for the binary (default: cc)")
    p.add_argument("--no-validate", action="store_true", help="skip fmpy's validation of the written FMUs")


def run(args: argparse.Namespace) -> int:
    from fmpy.validation import validate_fmu

    from .build import FmuBuildOptions, build_fmu

    spec = load_spec(args.robot)
    out = output_dir(args.out if args.out else Path("build") / "fmu" / spec.name, "--out")
    versions = (2, 3) if args.fmi_version == "both" else (int(args.fmi_version),)
    options = FmuBuildOptions(cc=args.cc, with_binary=not args.source_only)
    failed = False
    for version in versions:
        try:
            path = build_fmu(spec, out, fmi_version=version, plant=args.plant, options=options)
        except BuildError as exc:  # the FMU could not be built: exit 2 (pvfc.cli)
            print(f"pvfc fmu: error: {exc}", file=sys.stderr)
            return 2
        problems = [] if args.no_validate else validate_fmu(str(path))
        for problem in problems:
            print(f"pvfc fmu: {path}: {problem}", file=sys.stderr)
        failed = failed or bool(problems)
        print(f"{path}: FMI {version}.0 Co-Simulation, {'plant' if args.plant else 'controller'}"
              f"{', source only' if args.source_only else ''}"
              f"{'' if args.no_validate else (', validation: ' + ('FAILED' if problems else 'ok'))}")
    return 1 if failed else 0
