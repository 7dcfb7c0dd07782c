"""Broken robot specs are refused with a message that names the key, never a traceback or a number of
300 digits, and before `pvfc generate` writes anything."""
from __future__ import annotations

import math
import re

import pytest
from conftest import REPO

from pvfc.cli import main
from pvfc.modeling.checks import design_report
from pvfc.modeling.spec import SpecError, load_spec
from pvfc.modeling.start import start_configuration

SEED = (REPO / "robots" / "seed.toml").read_text(encoding="utf-8")


def _write(tmp_path, data: bytes | str):
    path = tmp_path / "spec.toml"
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


@pytest.mark.parametrize("data, message", [
    (SEED.encode().replace(b"# ", b"# \xff", 1), "not UTF-8"),
    (b"a = " + b"[" * 5000, "nested too deeply"),
    (re.sub(r"mass = [0-9.]+", "mass = 1e300", SEED, count=1), r"link\[1\]\.mass: must be <= 10000"),
    (re.sub(r"period = [0-9.]+", "period = 1.0", SEED, count=1), r"controller\.period: must be <= 0\.1"),
    (SEED.replace("anchor = [0.40, 1.40]\nlink = 1\nattach = 1.00", "anchor = [0.40, 1.40]\nlink = 1\nattach = 0.0"),
     r"cable\[1\]\.attach: a cable attached at the base joint"),
    (SEED.replace("anchor = [0.40, 1.40]", "anchor = [0.0, 0.0]"), r"cable\[1\]\.anchor: a cable on link 1 anchored"),
    (SEED.replace("anchor = [0.40, 1.40]", "anchor = [1e300, 0.0]"), r"cable\[1\]\.anchor: must be within 1000 m"),
])
def test_broken_spec_files_are_refused_by_key(tmp_path, data, message, capsys):
    path = _write(tmp_path, data)
    with pytest.raises(SpecError, match=message):
        load_spec(path)
    out = tmp_path / "out"
    assert main(["generate", "--robot", str(path), "--out", str(out), "--no-check"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not out.exists()


def test_a_utf8_bom_is_accepted(tmp_path):
    assert load_spec(_write(tmp_path, b"\xef\xbb\xbf" + SEED.encode())).name == "seed"


def test_a_cable_of_zero_length_at_the_start_is_refused_by_the_design_check(tmp_path):
    spec = load_spec(REPO / "robots" / "seed.toml")
    q = start_configuration(spec)
    from pvfc.modeling.robot import RobotModel

    tip = [float(v) for v in RobotModel(spec).functions()["points"](q)[:, 1].full().ravel()]  # end of link 1
    text = SEED.replace("anchor = [0.40, 1.40]", f"anchor = [{tip[0]!r}, {tip[1]!r}]")
    bad = load_spec(_write(tmp_path, text))
    report = design_report(bad, path_samples=60, closure_samples=20)
    assert any("cable 1" in e and "length" in e for e in report.errors), report.errors
    assert main(["generate", "--robot", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out"),
                 "--no-check"]) == 2
    assert not (tmp_path / "out").exists()


def test_a_start_at_a_singularity_says_so(tmp_path):
    text = re.sub(r"position = \[[^\]]*\][^\n]*", "q = [0.7, 0.0]", SEED, count=1).replace('elbow = "positive"\n', "")
    spec = load_spec(_write(tmp_path, text))
    report = design_report(spec, path_samples=60, closure_samples=20)
    msgs = [e for e in report.errors if e.startswith("start spec")]
    assert msgs and "not defined there" in msgs[0] and "nan" not in msgs[0], report.errors
    assert not any(len(m) > 400 for m in report.errors)
    assert all(math.isfinite(float(x)) for x in re.findall(r"-?\d+\.\d+", msgs[0]))
