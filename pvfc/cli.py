"""`pvfc` command line: generate, fmu, verify, bench, workspace, embedded, import.

Each subcommand lives in its own module with `add_arguments(parser)` and `run(args) -> int`,
imported only when used so that `pvfc generate` does not pay for matplotlib or fmpy.

Exit status, the same for every subcommand:
  0  done, and every check the command makes passed;
  1  the command ran but its check failed (verify: a scenario missed its expected verdicts; generate: the
     compiled controller disagrees with CasADi; embedded: an image failed to build or allocates);
  2  the command could not run: a bad spec, scenario file or option, a missing tool, a compiler or FMU
     build error, an unreadable FMU.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from pvfc import __version__

COMMANDS = {
    "generate": ("pvfc.codegen.commands", "generate the C controller (CasADi kernels + API) into --out"),
    "fmu": ("pvfc.fmu.commands", "export the controller (or --plant) as FMI 2.0 / 3.0 Co-Simulation FMUs"),
    "verify": ("pvfc.runtime.commands", "run the verification bench: co-simulation, metrics, plots, report"),
    "bench": ("pvfc.bench.bench", "measure speed and size, write bench.json"),
    "workspace": ("pvfc.workspace", "map wrench closure over the task plane and the gamma range along the path"),
    "embedded": ("pvfc.bench.embedded", "build the Cortex-M4F firmware images: sizes, step stack, heap/stdio check"),
    "import": ("pvfc.importer", "convert a CASPR single-link model (bodies and cables XML) into a spec"),
    "example": ("pvfc.examples_cli", "copy an example the docs use (its spec and scenario files) into --out"),
}

# the commands that read a robot spec (import writes one)
ROBOT_COMMANDS = ("generate", "fmu", "verify", "bench", "workspace", "embedded")

EXIT_OK, EXIT_CHECK_FAILED, EXIT_CANNOT_RUN = 0, 1, 2


def builtin_robots() -> list[str]:
    """The robot specs shipped in robots/ (their scenario files are not robots)."""
    from importlib import resources

    return sorted(p.name[:-5] for p in resources.files("pvfc.robots").iterdir()
                  if p.name.endswith(".toml") and not p.name.endswith("_scenarios.toml"))


def _cannot_run_errors() -> tuple[type[BaseException], ...]:
    """Errors that mean 'could not run' (exit 2), from the modules that define them."""
    from pvfc.buildcache import CacheError, CompilerMissing
    from pvfc.codegen.cbuild import BuildError
    from pvfc.modeling.spec import SpecError

    errors: list[type[BaseException]] = [SpecError, BuildError, CompilerMissing, CacheError]
    for module, names in (("pvfc.runtime.backends", ("BackendError",)), ("pvfc.runtime.fmi", ("FmiError",)),
                          ("pvfc.bench.embedded_build", ("ToolMissing",))):
        mod = importlib.import_module(module)
        errors += [getattr(mod, n) for n in names]
    return tuple(errors)


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """Only the module of the command being run is imported (its options are its own business)."""
    parser = argparse.ArgumentParser(prog="pvfc", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"pvfc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    robots = ", ".join(builtin_robots())
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name in ROBOT_COMMANDS:
            p.add_argument("--robot", default=None, metavar="SPEC",
                           help=f"robot spec: a TOML file or a built-in name ({robots}); default: seed")
        p.set_defaults(_module=module)
        if name in argv:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    module = importlib.import_module(args._module)
    try:
        return int(module.run(args) or 0)
    except _cannot_run_errors() as exc:
        print(f"pvfc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_CANNOT_RUN


if __name__ == "__main__":
    sys.exit(main())
