"""`pvfc generate`: write the C controller of a robot and check that it compiles cleanly."""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from pvfc.codegen.cbuild import BuildError, BuildOptions, CController, build_shared
from pvfc.codegen.generate import render_controller, write_files
from pvfc.modeling import interface as itf
from pvfc.modeling.checks import design_report
from pvfc.modeling.controller import Controller
from pvfc.modeling.spec import load_spec
from pvfc.modeling.start import start_configuration
from pvfc.modeling.variables import parameter_vector_default
from pvfc.paths import output_dir


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default: generated/<robot>)")
    p.add_argument("--no-check", action="store_true", help="skip the compile-and-compare check")
    p.add_argument("--cc", default="cc", help="C compiler for the check (default: cc)")


# What the compile check accepts: double must reproduce CasADi to round-off; float to well below
# the resolution of a cable tension sensor.
DOUBLE_TOL = 1e-9
FLOAT_TOL = 1e-3


class CompileCheckMismatch(BuildError):
    """The controller compiled, but its numbers differ from CasADi's: the check failed (exit 1)."""


def compile_check(spec, controller: Controller, out: Path, cc: str) -> str:
    """Compile with the strict flags (double and float), run one sample of each, compare with CasADi.
    Raises BuildError when either build disagrees."""
    q = start_configuration(spec)
    dq = np.full(spec.nq, 0.1)
    p = np.array(parameter_vector_default(spec))
    h = spec.controller.period
    errors = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, use_float in (("double", False), ("float", True)):
            lib = build_shared(spec, out, Path(tmp) / f"libctl_{label}.so", BuildOptions(cc=cc, use_float=use_float))
            c = CController(spec, lib, use_float=use_float)
            c.init(q, dq)
            # the reference starts from the C controller's own state (flywheel, books, held tension)
            state = {port.name: np.array(getattr(c.state, port.state), dtype=float)
                     for port in itf.STEP_INPUTS if port.state}
            c.step(q, dq, h)
            ref = controller.step(q=q, dq=dq, h=h, p=p, **state)
            errors[label] = float(np.max(np.abs(c.T - np.array(ref["T"]).ravel())))
    if not errors["double"] <= DOUBLE_TOL or not errors["float"] <= FLOAT_TOL:
        raise CompileCheckMismatch(f"the compiled controller disagrees with CasADi at the start: max |dT| = "
                         f"{errors['double']:.3g} N (double, allowed {DOUBLE_TOL:g}), {errors['float']:.3g} N "
                         f"(float, allowed {FLOAT_TOL:g})")
    return (f"compile check: -std=c99 -pedantic -Wall -Wextra -Werror clean (double and float); "
            f"C vs CasADi max |dT| at the start = {errors['double']:.3g} N (double), {errors['float']:.3g} N (float)")


def run(args: argparse.Namespace) -> int:
    spec = load_spec(args.robot)
    controller = Controller(spec)
    report = design_report(spec, controller)
    print(report.text())
    report.raise_if_failed()
    out = output_dir(args.out or Path("generated") / spec.name, "--out")
    paths = write_files(render_controller(spec, controller), out)
    print(f"wrote {len(paths)} files to {out}: {', '.join(p.name for p in paths)}")
    counts = ", ".join(f"{k} {f.n_instructions()}" for k, f in controller.kernels.items())
    print(f"{spec.name} step kernels, CasADi scalar instructions: {counts} (the law every sample; minimax, safe, "
          f"diagnostics and params when the sample needs them)")
    if not args.no_check:
        try:
            print(compile_check(spec, controller, out, args.cc))
        except CompileCheckMismatch as exc:
            print(f"compile check FAILED: {exc}")
            return 1
        except BuildError as exc:  # the compiler refused the sources: could not run the check (exit 2)
            print(f"pvfc generate: error: compile check could not build the controller: {exc}", file=sys.stderr)
            return 2
    return 0
