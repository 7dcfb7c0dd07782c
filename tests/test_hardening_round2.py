"""Regression tests for the defects of the second adversarial review, items 5-11 and the
counts_per_rev part of 13. Each test is named after its defect and failed on the code before the fix:
- 5: a 17-cable spec crashed `pvfc verify` (the C master's fixed arrays); nothing bounded the cable count;
- 6: file names and descriptions that broke modelDescription.xml or `pvfc generate`;
- 7: tracebacks for huge TOML integers, unknown XML encodings, a malformed modelDescription.xml and a
  [sweep] gamma range outside gamma_nominal's;
- 8: damaged build cache entries, and a build cache that is a file;
- 9: the metric tail's memory grew with 120 s / period;
- 10: `pvfc import --out` onto one of its inputs;
- 11: an undeclared entity inside a CASPR attribute was dropped silently;
- 13: counts_per_rev of 1e-300 or 0.5 was accepted.
"""
from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from pvfc.cli import main
from pvfc.importers.caspr import CasprError, read_model
from pvfc.modeling.spec import SpecError, load_spec

CASPR = REPO / "tests" / "data" / "caspr"
SEED = (REPO / "robots" / "seed.toml").read_text(encoding="utf-8")
MAX_CABLES, MAX_LINKS = 64, 8  # the documented bounds (docs/spec.md), pvfc.modeling.spec's MAX_CABLES, MAX_LINKS


def point_mass_spec(n: int, name: str | None = None) -> str:
    """A point mass in a vertical plane pulled by n cables from anchors on a circle of radius 1.4 m."""
    lines = [f'name = "{name or f"pm{n}"}"', 'description = "point mass, many cables"', 'kind = "point_mass"',
             "gravity = [0.0, -9.81]", "[body]", "mass = 1.0"]
    for i in range(n):
        a = 2.0 * math.pi * i / n + 0.1
        lines += ["[[cable]]", f"anchor = [{1.4 * math.cos(a)!r}, {1.4 * math.sin(a)!r}]"]
    lines += ["[limits]", "T_min = 0.0", "T_max = 40.0", "[field]", 'kind = "circle"', "center = [0.0, 0.1]",
              "radius = 0.3", "sigma = 0.2", "speed = 0.3", "[controller]", "m_f = 1.0", "Ebar = 0.5",
              "gamma = 1.0", 'gamma_mode = "adaptive"', "period = 0.001", "[start]", "q = [0.3, 0.1]"]
    return "\n".join(lines) + "\n"


def caspr_cables(n: int) -> str:
    """A CASPR cables file for the point mass of tests/data/caspr with n cables from anchors on a circle."""
    cables = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        cables.append(f"""<cable_ideal name="cable {i + 1}" attachment_reference="com">
      <properties><force_min>0.0</force_min><force_max>40</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>{1.5 * math.cos(a) + 0.5!r} {1.5 * math.sin(a) + 0.25!r} 0.0</location>
        </attachment>
        <attachment><link>1</link><location>0.05 0.0 0.0</location></attachment>
      </attachments>
    </cable_ideal>""")
    return ('<?xml version="1.0" encoding="utf-8"?>\n<cables>\n  <cable_set id="only">\n    '
            + "\n    ".join(cables) + "\n  </cable_set>\n</cables>\n")


def _no_traceback(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


# --- 5: cable counts ----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_17_cable_spec_runs_through_pvfc_verify(tmp_path, capsys):
    spec = tmp_path / "pm17.toml"
    spec.write_text(point_mass_spec(17))
    # 2 s are 2,000 samples of 17 cables through both FMUs' boundaries and the master: what the bound is about
    (tmp_path / "pm17_scenarios.toml").write_text(
        'robot = "pm17"\n\n[scenario.pm17_short]\ndescription = "17 cables, 2 s"\nduration = 2.0\n'
        'expect = ["tensions inside limits", "passive", "no bad samples"]\n')
    out = tmp_path / "out"
    assert main(["verify", "--robot", str(spec), "--out", str(out), "--quiet", "--no-plots"]) == 0
    _no_traceback(capsys)
    run = json.loads((out / "summary.json").read_text(encoding="utf-8"))["scenarios"]["pm17_short"]
    assert run["tension_violations"] == 0 and run["bad_samples"] == 0


def test_a_spec_with_more_cables_than_the_bound_is_refused_naming_the_key(tmp_path, capsys):
    assert load_spec(_write(tmp_path, point_mass_spec(MAX_CABLES), "ok.toml")).nt == MAX_CABLES
    path = _write(tmp_path, point_mass_spec(MAX_CABLES + 1), "big.toml")
    with pytest.raises(SpecError, match=rf"big.toml: cable: {MAX_CABLES + 1} cables: pvfc handles at most "
                                        rf"{MAX_CABLES}"):
        load_spec(path)
    assert main(["generate", "--robot", str(path), "--out", str(tmp_path / "g"), "--no-check"]) == 2
    assert "at most 64" in _no_traceback(capsys)


def test_a_serial_arm_with_more_links_than_the_c_master_holds_is_refused(tmp_path):
    link = "[[link]]\nlength = 0.2\nmass = 0.1\ncom = 0.1\ninertia = 0.001\n"
    text = SEED.replace("[[link]]", link * (MAX_LINKS - 1) + "[[link]]", 1)  # the seed's 2 links + MAX_LINKS - 1
    with pytest.raises(SpecError, match=rf"link: {MAX_LINKS + 1} links: pvfc handles at most {MAX_LINKS}"):
        load_spec(_write(tmp_path, text, "long.toml"))


def test_the_c_master_holds_every_robot_the_spec_accepts():
    from pvfc.modeling import spec
    from pvfc.modeling.spec import PARALLEL_DOF
    from pvfc.runtime import cloop, sensing

    assert (spec.MAX_CABLES, spec.MAX_LINKS) == (MAX_CABLES, MAX_LINKS)
    header = (REPO / "runtime" / "c" / "pvfc_io.h").read_text()
    limits = {m[0]: int(m[1]) for m in re.findall(r"#define PVFC_IO_MAX_(\w+) (\d+)", header)}
    assert limits["NT"] >= MAX_CABLES and sensing.MAX_NT >= MAX_CABLES
    assert limits["NQ"] >= max(MAX_LINKS, *PARALLEL_DOF.values()) and cloop.MAX_X == 2 * limits["NQ"]


def test_a_caspr_model_with_thousands_of_cables_is_refused_before_it_is_converted(tmp_path):
    cables = tmp_path / "many_cables.xml"
    cables.write_text(caspr_cables(3004))
    t0 = time.perf_counter()
    with pytest.raises(CasprError, match=r"many_cables.xml: <cables>/<cable_set id=\"only\">: 3004 cables: pvfc "
                                         r"handles at most 64"):
        read_model(CASPR / "pointmass4_bodies.xml", cables)
    assert time.perf_counter() - t0 < 5.0
    cables.write_text(caspr_cables(MAX_CABLES))
    assert read_model(CASPR / "pointmass4_bodies.xml", cables).nt == MAX_CABLES


def _write(tmp_path: Path, text: str | bytes, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


# --- 6: names and descriptions in generated XML ---------------------------------------------------------------

@pytest.mark.parametrize("stem", ["my--robot", "robot--", "a---b"])
def test_a_spec_file_name_with_double_hyphens_keeps_the_model_description_well_formed(tmp_path, stem):
    import xml.etree.ElementTree as ET

    from pvfc.codegen.generate import banner
    from pvfc.fmu.render import render_fmu

    spec = load_spec(_write(tmp_path, SEED, f"{stem}.toml"))
    for version in (2, 3):
        files = render_fmu(spec, version)
        for name in ("modelDescription.xml", "sources/buildDescription.xml"):
            if name in files:
                root = ET.fromstring(files[name].encode())  # expat refuses "--" inside a comment
                assert root.tag in ("fmiModelDescription", "fmiBuildDescription")
        comment = re.search(r"<!--(.*?)-->", files["modelDescription.xml"]).group(1)
        # only spaces were added to the banner, and the comment ends before its own "-->"
        assert comment.replace(" ", "") == banner(spec).replace(" ", "") and f"{stem}.toml" in banner(spec)


@pytest.mark.slow
def test_a_spec_file_name_that_is_not_utf8_generates_utf8_files(tmp_path, capsys):
    import os

    path = Path(os.fsdecode(str(tmp_path).encode() + b"/robot\xff.toml"))
    try:
        path.write_text(SEED, encoding="utf-8")
    except (OSError, UnicodeEncodeError):
        pytest.skip("the file system refuses a file name that is not UTF-8")
    out = tmp_path / "out"
    assert main(["generate", "--robot", str(path), "--out", str(out), "--no-check"]) == 0
    _no_traceback(capsys)
    written = sorted(out.iterdir())
    assert written
    for f in written:
        text = f.read_bytes().decode("utf-8")  # every file is UTF-8
        assert "\udcff" not in text
    assert "robot\ufffd.toml" in (out / "seed_pvfc.h").read_text(encoding="utf-8")


@pytest.mark.parametrize("char", ["\ufffe", "\uffff"])
def test_a_description_with_a_character_xml_cannot_hold_is_refused_naming_the_key(tmp_path, char, capsys):
    text = SEED.replace('description = "', f'description = "bad {char} ', 1)
    path = _write(tmp_path, text)
    with pytest.raises(SpecError, match=rf"spec.toml: description: character U\+{ord(char):04X} at position 4 "
                                        r"cannot be written in XML"):
        load_spec(path)
    assert main(["fmu", "--robot", str(path), "--out", str(tmp_path / "fmu")]) == 2
    assert "description" in _no_traceback(capsys)


# --- 7: tracebacks for numbers, encodings, FMUs and sweep ranges -----------------------------------------------

SCENARIOS = (REPO / "robots" / "seed_scenarios.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize("value, message", [
    ("1" + "0" * 309, r"spec.toml: link\[1\]\.mass: must be finite, got an integer of 310 digits"),
    ("-" + "9" * 400, r"spec.toml: link\[1\]\.mass: must be finite, got an integer of 400 digits"),
    ("1" * 5000, r"spec.toml: not valid TOML: an integer of more than 4300 digits \(line \d+\)"),
])
def test_a_toml_integer_too_large_for_a_float_is_refused_naming_the_key(tmp_path, value, message, capsys):
    path = _write(tmp_path, re.sub(r"mass = [0-9.]+", f"mass = {value}", SEED, count=1))
    with pytest.raises(SpecError, match=message):
        load_spec(path)
    assert main(["generate", "--robot", str(path), "--out", str(tmp_path / "g"), "--no-check"]) == 2
    _no_traceback(capsys)


@pytest.mark.parametrize("value, message", [
    ("1" + "0" * 400, r"scenario.seed_gamma1.duration: must be finite, got an integer of 401 digits"),
    ("2" * 4400, r"seed_scenarios.toml: not valid TOML: an integer of more than 4300 digits \(line 10\)"),
])
def test_a_huge_integer_in_a_scenario_file_is_refused_naming_the_key(tmp_path, value, message):
    from pvfc.runtime.scenario import load_scenarios

    path = _write(tmp_path, SCENARIOS.replace("duration = 10.0", f"duration = {value}", 1), "seed_scenarios.toml")
    with pytest.raises(SpecError, match=message):
        load_scenarios(load_spec("seed"), path)


@pytest.mark.parametrize("encoding", ["no-such-encoding", "utf-32", "shift_jis"])
def test_a_caspr_file_with_an_encoding_expat_cannot_read_is_refused_naming_the_file(tmp_path, encoding, capsys):
    bodies = tmp_path / "odd_bodies.xml"
    text = (CASPR / "pointmass4_bodies.xml").read_text(encoding="utf-8")
    bodies.write_text(text.replace('encoding="utf-8"', f'encoding="{encoding}"', 1), encoding="utf-8")
    with pytest.raises(CasprError, match=r"odd_bodies.xml: the encoding of its XML declaration cannot be read"):
        read_model(bodies, CASPR / "pointmass4_cables.xml")
    assert main(["import", "caspr", str(bodies), str(CASPR / "pointmass4_cables.xml"),
                 "--out", str(tmp_path / "x.toml")]) == 2
    assert "odd_bodies.xml" in _no_traceback(capsys) and not (tmp_path / "x.toml").exists()


@pytest.mark.parametrize("xml", [
    '<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0"><oops></fmiModelDescription>',  # not well-formed
    '<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="x"/>',  # well-formed, invalid
])
@pytest.mark.slow
def test_an_fmu_with_a_malformed_model_description_is_refused_naming_the_file(tmp_path, xml, capsys):
    import zipfile

    fmu = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
    assert main(["verify", "--fmu", str(fmu), "--scenario", "seed_gamma1", "--out", str(tmp_path / "v"),
                 "--quiet", "--no-plots"]) == 2
    err = _no_traceback(capsys)
    assert "broken.fmu: not a readable FMU: its modelDescription.xml" in err


@pytest.mark.parametrize("gamma, end", [("[0.5, 2e6]", "high"), ("[1e7, 2e7]", "low")])
def test_a_sweep_gamma_range_outside_gamma_nominals_is_refused_before_any_run(tmp_path, gamma, end, capsys):
    from pvfc.runtime.scenario import load_scenarios

    path = _write(tmp_path, SCENARIOS.replace("gamma = [0.5, 1.5]", f"gamma = {gamma}", 1), "seed_scenarios.toml")
    with pytest.raises(SpecError, match=rf"seed_scenarios.toml: sweep.gamma: the {end} end is a gamma_nominal, "
                                        r"which must be in \[0, 1e\+06\]"):
        load_scenarios(load_spec("seed"), path)
    out = tmp_path / "v"
    assert main(["verify", "--scenarios", str(path), "--sweep", "2", "--backend", "c", "--out", str(out),
                 "--quiet", "--no-plots"]) == 2
    assert "sweep.gamma" in _no_traceback(capsys)


# --- 8: the build cache -------------------------------------------------------------------------------------

def _load(path: Path) -> None:
    import ctypes

    ctypes.CDLL(str(path))


@pytest.mark.parametrize("damage", ["truncated", "garbage", "emptied"])
def test_a_damaged_library_in_a_complete_cache_entry_is_rebuilt(tmp_path, damage):
    from pvfc.runtime.sensing import io_library

    lib = io_library(tmp_path)
    good = lib.read_bytes()
    data = {"truncated": good[:len(good) // 3], "garbage": bytes(range(256)) * (len(good) // 256 + 1),
            "emptied": b""}[damage]
    lib.write_bytes(data)
    again = io_library(tmp_path)
    assert again == lib and again.read_bytes() == good
    _load(again)


def test_a_cache_entry_without_its_completion_marker_is_rebuilt(tmp_path):
    from pvfc.runtime.sensing import io_library

    lib = io_library(tmp_path)
    good = lib.read_bytes()
    (lib.parent / ".complete").unlink()  # a build killed between its files and its marker
    lib.write_bytes(good[:100])
    for _ in range(2):  # every later run, not only the next one
        again = io_library(tmp_path)
        assert again.read_bytes() == good
        _load(again)
    # nothing left behind: no build or discarded directory (the entries' lock files stay, in .locks)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".") and p.name != ".locks"] == []


@pytest.mark.slow
def test_a_build_cache_that_is_a_file_is_refused_naming_it(tmp_path, monkeypatch, capsys):
    from pvfc.buildcache import CacheError, cached_directory, default_cache_dir
    from pvfc.runtime.sensing import io_library

    cache = tmp_path / "cache"
    cache.write_text("not a directory")
    monkeypatch.setenv("PVFC_BUILD_CACHE", str(cache))
    with pytest.raises(CacheError, match=rf"\$PVFC_BUILD_CACHE={re.escape(str(cache))}: cannot create a build "
                                         r"directory in it: it \(or a folder above it\) is not a directory"):
        io_library(default_cache_dir())
    with pytest.raises(CacheError, match=r"is not a directory"):
        cached_directory(cache / "below", "x", lambda work: None)
    assert main(["verify", "--backend", "c", "--scenario", "seed_gamma1", "--out", str(tmp_path / "v"),
                 "--quiet", "--no-plots"]) == 2
    assert f"$PVFC_BUILD_CACHE={cache}" in _no_traceback(capsys)


def test_an_entry_that_cannot_be_replaced_is_refused_with_its_path(tmp_path, monkeypatch):
    import os

    from pvfc import buildcache

    entry = buildcache.cached_directory(tmp_path, "e", lambda work: (work / "f").write_text("1"))
    (entry / "f").write_text("2")  # damaged
    rename = os.rename

    def refuse(src, dst):  # as a read-only folder or a file held by another user would
        if Path(src) == entry:
            raise PermissionError(13, "Permission denied")
        rename(src, dst)

    monkeypatch.setattr(buildcache.os, "rename", refuse)
    with pytest.raises(buildcache.CacheError, match=rf"cache entry {re.escape(str(entry))} is damaged \(its files "
                                                    r"differ .*\) and cannot be replaced: Permission denied"):
        buildcache.cached_directory(tmp_path, "e", lambda work: (work / "f").write_text("1"))
    monkeypatch.setattr(buildcache.os, "rename", rename)
    assert (buildcache.cached_directory(tmp_path, "e", lambda work: (work / "f").write_text("1")) / "f").read_text() \
        == "1"


# --- 10: pvfc import onto its own input -------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["bodies", "cables"])
@pytest.mark.parametrize("spelling", ["same", "dotted", "symlink"])
def test_pvfc_import_refuses_an_out_that_is_one_of_its_inputs(tmp_path, monkeypatch, which, spelling, capsys):
    import shutil

    for name in ("pointmass4_bodies.xml", "pointmass4_cables.xml"):
        shutil.copy(CASPR / name, tmp_path / name)
    bodies, cables = tmp_path / "pointmass4_bodies.xml", tmp_path / "pointmass4_cables.xml"
    target = bodies if which == "bodies" else cables
    before = target.read_bytes()
    out = {"same": target, "dotted": tmp_path / "." / target.name, "symlink": tmp_path / "link.toml"}[spelling]
    if spelling == "symlink":
        out.symlink_to(target)
    monkeypatch.chdir(tmp_path)
    assert main(["import", "caspr", str(bodies), "pointmass4_cables.xml", "--out", str(out)]) == 2
    err = _no_traceback(capsys)
    assert f"is the {which} file" in err and "overwrite the CASPR model" in err
    assert target.read_bytes() == before


# --- 11: undeclared entities in CASPR attributes ----------------------------------------------------------------

@pytest.mark.parametrize("old, new, attribute", [
    ('q_initial="0.1 0.05"', 'q_initial="0.1 &x; 0.05"', "q_initial"),
    ('name="Point mass"', 'name="&x;"', "name"),
    ('q_initial="0.1 0.05"', "q_initial='0.1 &w; 0.05'", "q_initial"),  # declared, but as an undeclared one
])
def test_an_undeclared_entity_inside_a_caspr_attribute_is_refused(tmp_path, old, new, attribute):
    text = (CASPR / "pointmass4_bodies.xml").read_text(encoding="utf-8")
    assert 'SYSTEM "' in text  # CASPR's own files name an external DTD, which is never read
    text = text.replace("bodies.dtd\">", 'bodies.dtd" [<!ENTITY w "&x;">]>', 1).replace(old, new, 1)
    bodies = _write(tmp_path, text, "ent_bodies.xml")
    with pytest.raises(CasprError, match=rf"ent_bodies.xml: line \d+: <(joint|link_rigid)> attribute {attribute}: "
                                         r"undefined entity &[xw];"):
        read_model(bodies, CASPR / "pointmass4_cables.xml")
    # declared, predefined and character references in attributes still read as written
    text = (CASPR / "pointmass4_bodies.xml").read_text(encoding="utf-8")
    text = text.replace("bodies.dtd\">", 'bodies.dtd" [<!ENTITY half "0.05">]>', 1)
    text = text.replace('q_initial="0.1 0.05"', 'q_initial="0.1 &half;"').replace('name="Point mass"',
                                                                                  'name="A &amp; B &#67;"')
    model = read_model(_write(tmp_path, text, "ok_bodies.xml"), CASPR / "pointmass4_cables.xml")
    assert model.body.q_initial == (0.1, 0.05) and model.body.name == "A & B C"


# --- 13: counts_per_rev -------------------------------------------------------------------------------------

@pytest.mark.parametrize("counts", ["1e-300", "0.5", "99", "1e13"])
def test_a_counts_per_rev_outside_its_range_is_refused_naming_the_key(tmp_path, counts):
    from pvfc.runtime.scenario import load_scenarios

    text = SCENARIOS.replace("counts_per_rev = 1048576", f"counts_per_rev = {counts}", 1)
    assert text != SCENARIOS
    path = _write(tmp_path, text, "seed_scenarios.toml")
    with pytest.raises(SpecError, match=r"seed_scenarios.toml: scenario\.\w+\.sensing\.counts_per_rev: must be 0 "
                                        r"\(no quantisation\) or in \[100, 1e\+12\]"):
        load_scenarios(load_spec("seed"), path)


def test_counts_per_rev_has_one_valid_range_zero_or_100_to_1e12(tmp_path):
    from pvfc.runtime.scenario import load_scenarios

    spec = load_spec("seed")
    for counts, ok in (("0", True), ("100", True), ("4096", True), ("1e12", True), ("99.9", False),
                       ("1.000001e12", False)):
        path = _write(tmp_path, SCENARIOS.replace("counts_per_rev = 1048576", f"counts_per_rev = {counts}", 1),
                      "seed_scenarios.toml")
        if ok:
            quantised = [s for s in load_scenarios(spec, path).scenarios if s.sensing.counts_per_rev]
            assert len(quantised) == (1 if counts == "0" else 2), counts
        else:
            with pytest.raises(SpecError, match="counts_per_rev"):
                load_scenarios(spec, path)


# --- 9: the metric tail's memory ------------------------------------------------------------------------------

def test_the_metric_tail_is_bounded_in_samples_whatever_the_period():
    import numpy as np

    from pvfc.runtime.streaming import StreamingMetrics

    for h in (1e-3, 1e-4, 1e-5, 1e-6, 1e-8):
        sm = StreamingMetrics(h, np.zeros(3), np.full(3, 5.0), (0.0, 0.0), 1.0)
        # 120 s of samples where that fits in 1,200,001 (10 kHz), never more: 6 doubles a sample, < 60 MB
        assert sm.tail_capacity == min(math.ceil(120.0 / h) + 1, 1_200_001), h
        assert sm.tail_capacity * 6 * 8 < 60e6, h


def test_a_count_bounded_tail_keeps_the_memory_bound_and_the_last_energy_window(monkeypatch):
    import numpy as np
    from test_streaming import CENTER, T_MAX, T_MIN, chunks, random_signals

    from pvfc.runtime import streaming
    from pvfc.runtime.metrics import compute_metrics

    monkeypatch.setattr(streaming, "TAIL_MAX_SAMPLES", 1000)  # the bound, scaled down: 10 s of a 100 Hz loop
    monkeypatch.setattr(streaming, "WINDOW_BLOCKS", 64)
    rng = np.random.default_rng(18)
    h, n, window = 0.01, 30000, 60.0  # 300 s; the 120-s tail would be 12,001 samples, the window 6,001
    sig = random_signals(rng, n, h, period=3.0)
    sig["E_stored"][n - 5000] = 50.0  # a spike 50 s before the end: inside the last window, outside the tail
    want = compute_metrics(sig, T_MIN, T_MAX, CENTER, 1.0, window_seconds=window)
    sm = streaming.StreamingMetrics(h, T_MIN, T_MAX, CENTER, 1.0)
    for c in chunks(sig, rng, 3000):
        sm.update(c)
    got = sm.result()
    assert sm.tail_capacity == 1000 and sm.tail.nbytes <= 1000 * 6 * 8
    assert got["energy_window_last_max"] == want["energy_window_last_max"] == 50.0
    assert got["energy_growth"] == want["energy_growth"]
    assert got["energy_window_first_max"] == want["energy_window_first_max"]
    # tracking over the last revolution (3 s) still fits in the 10-s tail: the whole run's answer
    for key in ("tracking_error_rms_last_revolution", "tracking_error_max_last_revolution", "completed_revolution"):
        assert got[key] == pytest.approx(want[key], rel=1e-12), key


def test_the_last_window_from_block_maxima_never_misses_a_sample_of_the_window():
    import numpy as np

    from pvfc.runtime.streaming import LastWindowMax

    rng = np.random.default_rng(5)
    h, window = 0.01, 7.0
    for trial in range(30):
        n = int(rng.integers(1, 5000))
        t, E = np.arange(n) * h, rng.standard_normal(n)
        acc = LastWindowMax(h, window, blocks=int(rng.integers(3, 40)))
        i = 0
        while i < n:
            j = min(n, i + int(rng.integers(1, 400)))
            acc.update(t[i:j], E[i:j])
            i = j
        inside = E[t > t[-1] - window].max()
        widened = E[t > t[-1] - window - acc.block * h].max()  # at most one block more
        assert inside <= acc.result() <= widened, trial


def _build_slowly(cache: str, log: str) -> str:
    from pvfc.buildcache import cached_directory

    def make(work):
        with open(log, "a", encoding="utf-8") as f:
            f.write("built\n")
        time.sleep(0.5)  # long enough for the other process to arrive while this one builds
        (work / "f").write_text("1")

    return str(cached_directory(Path(cache), "e", make))


def test_processes_building_the_same_entry_build_it_once(tmp_path):
    # xdist workers and a sweep's pool start together: the second waits for the first's build
    from concurrent.futures import ProcessPoolExecutor

    log = tmp_path / "log"
    with ProcessPoolExecutor(3) as pool:
        paths = list(pool.map(_build_slowly, [str(tmp_path / "cache")] * 3, [str(log)] * 3))
    assert len(set(paths)) == 1 and (Path(paths[0]) / "f").read_text() == "1"
    assert log.read_text().splitlines() == ["built"]


def test_a_spatial_platform_with_too_many_supports_is_refused_naming_the_key(tmp_path):
    # 6 DOF: C(n, 5) supports; 16 cables give 4,368 (accepted), 17 give 6,188 (refused), not a generation that
    # runs for hours
    from pvfc.modeling.spec import MAX_SUPPORTS

    text = (Path(__file__).resolve().parents[1] / "robots" / "spatial8.toml").read_text(encoding="utf-8")
    def more(k: int) -> str:
        return text + "".join(f"\n[[cable]]\nanchor = [{1.0 + 0.01 * i}, 1.0, 3.0]\nattach = [0.1, 0.1, 0.0]\n"
                              for i in range(k))

    assert load_spec(_write(tmp_path, more(8), "s16.toml")).nt == 16
    with pytest.raises(SpecError, match=rf"s17.toml: cable: 17 cables on 6 degrees of freedom: the exact tension "
                                        rf"interval of the generated step has C\(17, 5\) = 6,188 supports, and pvfc "
                                        rf"generates at most {MAX_SUPPORTS:,}"):
        load_spec(_write(tmp_path, more(9), "s17.toml"))


def test_the_gamma_interval_builds_only_the_cheaper_cocircuits(monkeypatch):
    # 17 cables on 3 coordinates: 14 x 14 minors of the null basis would take most of a minute to build
    import casadi as ca

    from pvfc.modeling import distribution as ds

    def never(*args, **kwargs):
        raise AssertionError("the cocircuits from the null basis were built")

    monkeypatch.setattr(ds, "_cocircuits_from_basis", never)
    m, n = 3, 17
    A = ca.SX.sym("A", m, n)
    N = ca.SX.sym("N", n, n - m)
    x = [ca.SX.sym(k, n) for k in "ablh"]
    lo, hi = ds.gamma_interval(x[0], x[1], N, x[2], x[3], A=A)
    rng = np.random.default_rng(3)
    An = rng.normal(size=(m, n))
    a, b = rng.uniform(1.0, 2.0, n), rng.normal(size=n)
    f = ca.Function("g", [A, x[0], x[1], x[2], x[3]], [lo, hi])
    g_lo, g_hi = (float(v) for v in f(An, a, b, np.zeros(n), np.full(n, 3.0)))
    assert g_lo <= 0.0 <= g_hi  # a itself is inside the box
