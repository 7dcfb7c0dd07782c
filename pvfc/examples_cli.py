"""`pvfc example NAME --out DIR`: copy one of the examples the docs use (shipped in the package as
pvfc.examples.<NAME>) into DIR, so that they run from any directory, not only from a checkout."""
from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path


def examples() -> dict[str, list[str]]:
    """{name: its file names}, as shipped."""
    root = resources.files("pvfc.examples")
    return {d.name: sorted(f.name for f in d.iterdir() if f.name.endswith(".toml"))
            for d in sorted(root.iterdir(), key=lambda d: d.name) if d.is_dir() and not d.name.startswith("_")}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", nargs="?", default=None,
                   help=f"the example ({', '.join(examples())}); without it, the list")
    p.add_argument("--out", type=Path, default=Path("."), help="directory to copy it into (default: .); the "
                   "files go to OUT/NAME/")


def run(args: argparse.Namespace) -> int:
    from pvfc.modeling.spec import SpecError

    shipped = examples()
    if args.name is None:
        for name, names in shipped.items():
            print(f"{name}: {', '.join(names)}")
        return 0
    if args.name not in shipped:
        raise SpecError(f"no example {args.name!r}; the examples: {', '.join(shipped)}")
    target = args.out / args.name
    if target.exists() and not target.is_dir():
        raise SpecError(f"--out {args.out}: {target} exists and is not a directory")
    target.mkdir(parents=True, exist_ok=True)
    source = resources.files("pvfc.examples").joinpath(args.name)
    for name in shipped[args.name]:
        path = target / name
        if path.exists():
            raise SpecError(f"{path} exists: pvfc example writes no file over another (choose another --out)")
        path.write_bytes(source.joinpath(name).read_bytes())
        print(f"wrote {path}")
    return 0
