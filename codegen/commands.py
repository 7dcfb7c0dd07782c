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


# What the compile check accepts, relative to the robot's largest tension limit max(T_max) (its scale in N:
# round-off grows with the size of the numbers, and the law's tensions are of the order of T_max):
# - float: FLOAT_TOL x max(T_max). Single precision rounds each operation to u = 2^-24 = 6.0e-8 of its
#   result; the law kernel is 1,560 (seed) to 7,400 (CASPR's CoGiRo) CasADi operations. Their errors have
#   random signs (sqrt(7,400) x 6e-8 = 5e-6 is the typical size), and 2e-4 is what 3,300
#   operations give when every error adds with the same sign. Measured, of max(T_max): 9e-8 (seed), 4e-6
#   (IPAnema_1 `original`), 1.0e-5 (The_Cable_Robot_Simulator `normal`, T_max = 14 kN, where A T0 adds eight
#   7.5 kN tensions into a 1 kN weight). 2e-4 of T_max is also below a load cell's resolution (about 0.02 % of
#   full scale), while a wrong law is off by a share of T itself. The seed (T_max 5 N): 1e-3 N, as before.
# - double: DOUBLE_TOL x max(T_max). u = 2^-53 = 1.1e-16 over the same 1,560 to 7,400 operations: at most
#   8e-13; 2e-10 leaves a factor of ~250 for the conditioning of A and such cancellation. The seed: 1e-9 N,
#   as before. Measured: 0 (the C code runs CasADi's own operations in CasADi's order) for the seed and the
#   CASPR sets above.
FLOAT_TOL = 2e-4
DOUBLE_TOL = 2e-10


def tension_scale(spec) -> float:
    """The robot's scale in newtons, max(T_max): what the compile check's tolerances are relative to."""
    return float(max(spec.T_max))


def compile_tolerances(spec) -> tuple[float, float]:
    """(double, float): the largest |dT| [N] the compile check accepts between the C step and CasADi's."""
    scale = tension_scale(spec)
    return DOUBLE_TOL * scale, FLOAT_TOL * scale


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
    tol_double, tol_float = compile_tolerances(spec)
    if not errors["double"] <= tol_double or not errors["float"] <= tol_float:
        raise CompileCheckMismatch(f"the compiled controller disagrees with CasADi at the start: max |dT| = "
                         f"{errors['double']:.3g} N (double, allowed {tol_double:.3g}), {errors['float']:.3g} N "
                         f"(float, allowed {tol_float:.3g}): the tolerances are {DOUBLE_TOL:g} (double) and "
                         f"{FLOAT_TOL:g} (float) x max(T_max) = {tension_scale(spec):g} N")
    return (f"compile check: -std=c99 -pedantic -Wall -Wextra -Werror clean (double and float); "
            f"C vs CasADi max |dT| at the start = {errors['double']:.3g} N (double, allowed {tol_double:.3g}), "
            f"{errors['float']:.3g} N (float, allowed {tol_float:.3g})")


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
    print(f"{spec.name} step kernels, CasADi scalar instructions: {counts} (the law every sample; the others when the "
          f"sample needs them)")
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
