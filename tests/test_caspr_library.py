"""CASPR's model library as a test: every cable set of its single-link (SCDM) models (tests/data/caspr-scdm, BSD
3-Clause, LICENSE beside them) runs `pvfc import caspr` -> `pvfc generate` -> `pvfc verify --backend c` on a short
scenario, or is refused naming the element; EXPECTED says which, set by set (docs/caspr.md#the-library).

An entry of EXPECTED is "passes" (import, generate with its compile check, and verify at every expected verdict),
("misses", verdicts...) (verify meets every expected verdict but these: a known shortfall, to be fixed and flipped
to "passes"), or ("refused", words...) (the import stops with a CasprError holding every word).

Run one set: pytest tests/test_caspr_library.py -k IPAnema_2; the table of docs/caspr.md: python
tests/test_caspr_library.py (prints it from measured runs).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

LIBRARY = Path(__file__).resolve().parent / "data" / "caspr-scdm"

ELASTIC = ("refused", "pvfc's cables are ideal", "<cable_ideal> only")
SQUARE = ("refused", "6 cables for the 6 degrees of freedom", "more cables than degrees of freedom")

# (folder, model stem, cable set) -> expected outcome
EXPECTED: dict[tuple[str, str, str], tuple[str, ...] | str] = {
    ("planar_manipulators/2_DoF_VSD", "2_DoF_VSD", "basic"): ELASTIC + ("<cable_vsd_torsion_spring",),
    ("planar_manipulators/2_DoF_VSD", "2_DoF_VSD", "basic_linear"): ELASTIC + ("<cable_linear_spring",),
    ("planar_manipulators/2_DoF_VSD", "2_DoF_VSD", "stiff"): "passes",
    ("planar_manipulators/KNTU_planar", "KNTU_planar", "original"): "passes",
    ("planar_manipulators/Passive_springs_planar", "Passive_springs_planar", "one_spring"):
        ELASTIC + ("<cable_passive_linear_spring",),
    ("planar_manipulators/Passive_springs_planar", "Passive_springs_planar", "four_springs"):
        ELASTIC + ("<cable_passive_linear_spring",),
    ("spatial_manipulators/ACROBOT", "ACROBOT", "original"): "passes",
    ("spatial_manipulators/CAROCA", "CAROCA", "original"): "passes",
    ("spatial_manipulators/CAROCA", "CAROCA", "with_rotating_pulleys"):
        ("refused", "<base_rotating_pulley>", "point attachments (<attachment>) only"),
    ("spatial_manipulators/CAROCA", "CAROCA", "gazebo_sim"): "passes",
    ("spatial_manipulators/CoGiRo", "CoGiRo", "original"): "passes",
    ("spatial_manipulators/FAST", "FAST", "original"): SQUARE,
    ("spatial_manipulators/IPAnema_1", "IPAnema_1", "original"): "passes",
    # with the paper's distribution the law's own tension left the box by 109 N: the whole null space finds one
    ("spatial_manipulators/IPAnema_1", "IPAnema_1", "IROS_CASPR_2016"): "passes",
    ("spatial_manipulators/IPAnema_2", "IPAnema_2", "original"): "passes",
    ("spatial_manipulators/IPAnema_2", "IPAnema_2", "IROS_CASPR_2016"): "passes",
    # with the field's width the radius it missed "tracks the path" by 4.5 mm (3.7 mm allowed); a third of it tracks
    ("spatial_manipulators/MACARM", "MACARM", "original"): "passes",
    ("spatial_manipulators/NIST_ROBOCRANE", "NIST_RoboCrane", "original"): SQUARE,
    # measured: h = 2e-5 s from the sampling check; its tensions reach the 5,000 N limit and it does not complete
    # a revolution in the 1.5 laps of the run (1.6 mm from the path at the end, 2.7 mm allowed)
    ("spatial_manipulators/SEGESTA", "SEGESTA", "original"): ("misses", "tracks the path"),
    ("spatial_manipulators/The_Cable_Robot_Simulator", "The_Cable_Robot_Simulator", "original"): "passes",
    ("spatial_manipulators/The_Cable_Robot_Simulator", "The_Cable_Robot_Simulator", "normal"): "passes",
    ("spherical_manipulators/myorob_shoulder", "Myorob_shoulder", "original"):
        ("refused", "<joint> attribute type", "'S_EULER_XYZ'", "spherical (orientation-only) platform"),
}
# The short scenario: the spec's own start and parameters, VERIFY_LAPS laps of the path (at least VERIFY_MIN s)
VERIFY_LAPS = 1.5
VERIFY_MIN = 3.0
VERDICTS = ["tensions inside limits", "passive", "tracks the path", "no bad samples"]


def expected(key) -> tuple[str, ...]:
    e = EXPECTED[key]
    return (e,) if isinstance(e, str) else e


def files(key) -> tuple[Path, Path]:
    folder, stem, _ = key
    return LIBRARY / folder / f"{stem}_bodies.xml", LIBRARY / folder / f"{stem}_cables.xml"


def run_set(key, out: Path, cc_check: bool = True) -> dict:
    """Import, generate and verify one cable set; the figures of its row, or where it stopped and why."""
    import math

    from pvfc.cli import main
    from pvfc.importers.caspr import CasprError, convert, write_spec
    from pvfc.runtime.scenario import lap_time

    folder, stem, cable_set = key
    bodies, cables = files(key)
    spec_path = out / f"{stem}_{cable_set}.toml"
    try:
        conv = convert(bodies, cables, cable_set, source=spec_path.name)
    except CasprError as exc:
        return {"stage": "import", "error": str(exc)}
    write_spec(conv.text, spec_path)
    spec = conv.spec
    argv = ["generate", "--robot", str(spec_path), "--out", str(out / "gen")] + ([] if cc_check else ["--no-check"])
    if main(argv) != 0:
        return {"stage": "generate", "error": "pvfc generate failed"}
    h = spec.controller.period
    duration = h * math.ceil(max(VERIFY_MIN, VERIFY_LAPS * lap_time(spec)) / h - 1e-9)
    name = f"{spec.name}_short"
    spec_path.with_name(f"{spec_path.stem}_scenarios.toml").write_text(
        f'robot = "{spec.name}"\n\n[scenario.{name}]\ndescription = "the spec\'s own start and parameters, '
        f'{VERIFY_LAPS:g} laps"\nduration = {duration!r}\nexpect = {json.dumps(VERDICTS)}\n')
    code = main(["verify", "--robot", str(spec_path), "--backend", "c", "--out", str(out / "verify"), "--quiet",
                 "--no-plots", "--no-csv"])
    summary = json.loads((out / "verify" / "summary.json").read_text())
    run = summary["scenarios"][name]
    return {"stage": "verify", "exit": code, "passed": summary["all_passed"], "run": run, "duration": duration,
            "radius": conv.fit.radius, "speed": conv.fit.speed, "period": h, "ebar": conv.ebar,
            "T_min": min(spec.T_min), "T_max": max(spec.T_max), "wrench_margin": conv.report.wrench_margin_min,
            "law_margin": conv.report.law_margin_min}


@pytest.mark.slow
@pytest.mark.parametrize("key", list(EXPECTED), ids=["-".join(k[1:]) for k in EXPECTED])
def test_every_cable_set_passes_or_is_refused_by_name(key, tmp_path, capsys):
    outcome = expected(key)
    # generate without its compile check: verify compiles the same C and runs it (the check is tested on the
    # shipped robots); it halves the time of the library's 13 passing sets
    result = run_set(key, tmp_path, cc_check=False)
    capsys.readouterr()
    if outcome[0] == "passes":
        assert result["stage"] == "verify", result.get("error")
        assert result["exit"] == 0 and result["passed"], [v for v in result["run"]["verdicts"] if not v["ok"]]
        run = result["run"]
        assert run["bad_samples"] == 0 and run["tension_violations"] == 0
    elif outcome[0] == "misses":
        assert result["stage"] == "verify", result.get("error")
        missed = sorted(v["verdict"] for v in result["run"]["verdicts"] if not v["ok"])
        assert missed == sorted(outcome[1:]), [v for v in result["run"]["verdicts"] if not v["ok"]]
        assert result["run"]["bad_samples"] == 0 and result["run"]["tension_violations"] == 0
    else:
        assert result["stage"] == "import", f"expected a refusal, got {result}"
        for word in outcome[1:]:
            assert word in result["error"], result["error"]


def test_the_library_copy_is_small_and_carries_caspr_s_license():
    size = sum(p.stat().st_size for p in LIBRARY.rglob("*") if p.is_file())
    assert size < 400_000
    assert "Copyright (c) 2017" in (LIBRARY / "LICENSE").read_text() or "Copyright" in (LIBRARY / "LICENSE").read_text()
    for key in EXPECTED:
        assert all(p.is_file() for p in files(key))
    assert len(EXPECTED) == 22


def _row(key, r: dict) -> str:
    folder, stem, cable_set = key
    if r["stage"] != "verify":
        reason = r["error"].split("\n")[-1].strip()
        return f"| {stem} | `{cable_set}` | refused at {r['stage']}: {reason} | | | |"
    run = r["run"]
    verdict = "passes" if r["passed"] else "FAILS " + "; ".join(
        f"{v['verdict']}: {v['detail']}" for v in run["verdicts"] if not v["ok"])
    return (f"| {stem} | `{cable_set}` | {verdict} (R {r['radius']:g} m, {r['speed']:g} m/s, h {r['period']:g} s, "
            f"Ebar {r['ebar']:g} J) | {run['tension_min']:.4g} .. {run['tension_max']:.4g} N in "
            f"[{r['T_min']:g}, {r['T_max']:g}] | {run['passivity_margin']:.2e} J | "
            f"{run['tracking_error_final']:.2e} m |")


if __name__ == "__main__":  # the docs table, measured
    import tempfile

    keys = [k for k in EXPECTED if not sys.argv[1:] or any(a in "-".join(k) for a in sys.argv[1:])]
    print("| robot | cable set | result | tensions vs limits | energy rise | tracking (final) |")
    print("|---|---|---|---|---|---|")
    for key in keys:
        with tempfile.TemporaryDirectory() as tmp:
            import contextlib
            import io

            with contextlib.redirect_stdout(io.StringIO()):
                r = run_set(key, Path(tmp))
            print(_row(key, r), flush=True)
