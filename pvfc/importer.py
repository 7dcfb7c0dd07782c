"""`pvfc import`: convert another toolbox's robot model into a pvfc spec (CASPR: importers.caspr, docs/caspr.md)."""
from __future__ import annotations

import argparse
import os
from pathlib import Path

FORMATS = ("caspr",)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("format", choices=FORMATS, help="the model's format: caspr (a CASPR single-link model)")
    p.add_argument("bodies", type=Path, help="the bodies XML file (<model>_bodies.xml)")
    p.add_argument("cables", type=Path, help="the cables XML file (<model>_cables.xml)")
    p.add_argument("--cable-set", default=None, metavar="ID",
                   help="the <cable_set id> to convert (default: the file's default_cable_set, else its first)")
    p.add_argument("--out", type=Path, required=True, metavar="SPEC.toml", help="the spec file to write")


def same_file(a: Path, b: Path) -> bool:
    """Whether a and b name one file: the same inode when both exist (a hard link, a symlink, another
    spelling), else the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return a.resolve() == b.resolve()


def run(args: argparse.Namespace) -> int:
    from pvfc.importers.caspr import EBAR_FACTOR, EBAR_TUBE_FACTOR, convert, write_spec
    from pvfc.modeling.spec import SpecError

    if args.out.is_dir():
        raise SpecError(f"--out {args.out}: is a directory; give the spec file to write")
    for label, path in (("bodies", args.bodies), ("cables", args.cables)):
        if same_file(args.out, path):
            raise SpecError(f"--out {args.out}: is the {label} file {path} itself; writing the spec there would "
                            f"overwrite the CASPR model: give another file")
    conv = convert(args.bodies, args.cables, args.cable_set, source=args.out.name)
    model, cs = conv.model, conv.model.cable_set
    print(f"{model.bodies_file}: link {model.body.name!r}, joint {model.body.joint} -> kind = {model.kind} "
          f"({model.nq} degrees of freedom)")
    print(f"{model.cables_file}: cable set {cs.id!r} ({cs.how}), {model.nt} cables")
    ch = conv.choice
    q = ", ".join(f"{v:.3f}" for v in ch.tube.q)
    print(f"Ebar = {conv.ebar:g} J: the largest field energy in the tube around the path is {ch.tube.energy:.4g} J "
          f"(at q = ({q})), on the path and at the start {ch.path_energy:.4g} J; "
          + (f"x {EBAR_TUBE_FACTOR:g} (at least x {EBAR_FACTOR:g} the path's)" if ch.governed_by == "tube"
             else f"x {EBAR_FACTOR:g} the path's (more than x {EBAR_TUBE_FACTOR:g} the tube's)")
          + ", rounded up")
    print(conv.report.text())
    print(f"wrote {write_spec(conv.text, args.out)}")
    return 0
