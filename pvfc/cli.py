"""`pvfc` command line: generate, fmu, verify, bench.

Each subcommand lives in its own module with `add_arguments(parser)` and `run(args) -> int`,
imported only when used so that `pvfc generate` does not pay for matplotlib or fmpy.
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
    "bench": ("pvfc.runtime.bench", "measure speed and size, write bench.json"),
}


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """Only the module of the command being run is imported (its options are its own business)."""
    parser = argparse.ArgumentParser(prog="pvfc", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"pvfc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--robot", default=None, metavar="SPEC",
                       help="robot spec: a TOML file or a built-in name (seed, arm3c8); default: seed")
        p.set_defaults(_module=module)
        if name in argv:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    from pvfc.modeling.spec import SpecError

    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except SpecError as exc:
        print(f"pvfc {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
