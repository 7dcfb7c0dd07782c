"""Placeholder until this subcommand lands (see the open issues)."""
import sys


def add_arguments(p):
    p.add_argument("--out", default=None)


def run(args):
    print(f"pvfc {args.command}: not implemented yet", file=sys.stderr)
    return 2
