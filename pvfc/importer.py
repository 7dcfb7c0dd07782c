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
    fit = p.add_argument_group("the task (default: fitted to the robot, docs/caspr.md#the-path)")
    fit.add_argument("--radius", type=float, default=None, metavar="M",
                     help="the circle's radius [m] (default: the largest that passes the design check with a margin)")
    fit.add_argument("--speed", type=float, default=None, metavar="M/S",
                     help="the speed on the path [m/s] (default: the fastest that passes, at most 1 rad/s, 1 m/s)")
    fit.add_argument("--period", type=float, default=None, metavar="S",
                     help="the control period [s] (default: from the sampling check, h x rate <= 0.05, at most "
                          "0.001)")
    fit.add_argument("--gravity", type=float, nargs="+", default=None, metavar="G",
                     help="gravity [m/s^2] in the spec's axes, 2 numbers (planar) or 3 (default: CASPR's, 9.81 along "
                          "its -z: none in a PLANAR_XY plane)")
    fit.add_argument("--orientation", type=float, nargs="+", default=None, metavar="RAD",
                     help="the orientation target [rad]: theta (planar) or the XYZ Euler angles (spatial) (default: "
                          "the start's)")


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
    conv = convert(args.bodies, args.cables, args.cable_set, source=args.out.name, radius=args.radius,
                   speed=args.speed, period=args.period, gravity=args.gravity, orientation=args.orientation)
    model, cs = conv.model, conv.model.cable_set
    print(f"{model.bodies_file}: link {model.body.name!r}, joint {model.body.joint} -> kind = {model.kind} "
          f"({model.nq} degrees of freedom)" + (" in pvfc's axes (x, y, z) = CASPR's ("
                                                 + ", ".join("xyz"[a] for a in model.axes) + ")"
                                                 if model.permuted else ""))
    print(f"{model.cables_file}: cable set {cs.id!r} ({cs.how}), {model.nt} cables")
    fit = conv.fit
    print(f"the path, fitted to the robot ({fit.tries} circles checked):")
    for line in fit.how:
        print(f"  {line}")
    print(f"  gravity {list(conv.spec.gravity)} m/s^2" + (" (--gravity)" if args.gravity is not None else "")
          + f"; on the path: wrench feasibility margin {fit.check.wrench_margin:.4g} N, the law's tension "
          f"{fit.check.law_margin:.4g} N (the design check below samples it more finely)")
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
