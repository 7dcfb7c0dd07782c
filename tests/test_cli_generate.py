"""`pvfc generate` end to end, and its error reporting."""
from __future__ import annotations

import tomllib

import pytest
from conftest import REPO

from pvfc.cli import main
from pvfc.modeling.spec import builtin_spec_path


def test_generate_writes_committed_files_and_passes_its_check(tmp_path, capsys):
    assert main(["generate", "--robot", "seed", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "compile check: -std=c99 -pedantic -Wall -Wextra -Werror clean" in out
    assert "margin" in out
    for path in (REPO / "generated" / "seed").iterdir():
        assert (tmp_path / path.name).read_bytes() == path.read_bytes()


def test_generate_reports_a_bad_spec_by_key(tmp_path, capsys):
    text = builtin_spec_path("seed").read_text().replace("mass = 1.0", "mass = -2.0", 1)
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    assert main(["generate", "--robot", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: link[1].mass: must be >= 0.001, got -2" in err
    assert not (tmp_path / "out").exists()


def test_generate_refuses_a_design_with_too_little_ebar(tmp_path, capsys):
    data = builtin_spec_path("seed").read_text().replace("Ebar = 1.0", "Ebar = 0.4")
    assert tomllib.loads(data)["controller"]["Ebar"] == 0.4
    spec = tmp_path / "low.toml"
    spec.write_text(data)
    assert main(["generate", "--robot", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "controller.Ebar = 0.4 J is not above" in capsys.readouterr().err


def test_the_compile_check_fails_when_c_and_casadi_disagree(tmp_path, capsys, monkeypatch):
    import pvfc.codegen.commands as commands

    monkeypatch.setattr(commands, "DOUBLE_TOL", -1.0)  # nothing can be that close: the check must say no
    assert main(["generate", "--robot", "seed", "--out", str(tmp_path)]) == 1
    assert "compile check FAILED" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["generate", "fmu"])
def test_an_output_that_is_not_a_directory_exits_2(command, capsys):
    assert main([command, "--out", "/dev/null"]) == 2
    assert "--out /dev/null: exists and is not a directory" in capsys.readouterr().err


def test_a_compiler_that_fails_exits_2_not_1(tmp_path, capsys):
    """A build error means the check could not run (2); only C disagreeing with CasADi fails it (1)."""
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\necho 'no compiler here' >&2\nexit 1\n")
    fake.chmod(0o755)
    assert main(["generate", "--out", str(tmp_path / "out"), "--cc", str(fake)]) == 2
    assert "could not build" in capsys.readouterr().err


def test_a_missing_compiler_or_toolchain_exits_2_in_every_command(tmp_path, monkeypatch, capsys):
    assert main(["verify", "--backend", "c", "--cc", "no-such-cc", "--scenario", "seed_gamma1", "--quiet",
                 "--out", str(tmp_path / "v"), "--build-dir", str(tmp_path / "b")]) == 2
    assert "not found" in capsys.readouterr().err
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no cross toolchain
    assert main(["embedded"]) == 2
    assert "not found on PATH" in capsys.readouterr().err


def _scaled_seed(k: float, masses: float = 1.0):
    """The seed with tension limits k times its own (and, optionally, links `masses` times heavier)."""
    from dataclasses import replace

    from pvfc.modeling.spec import load_spec

    seed = load_spec(builtin_spec_path("seed"))
    links = tuple(replace(link, mass=link.mass * masses, inertia=link.inertia * masses) for link in seed.links)
    return replace(seed, links=links, T_min=tuple(t * k for t in seed.T_min), T_max=tuple(t * k for t in seed.T_max))


@pytest.mark.slow  # four builds of the controller (~7 s)
def test_the_compile_check_tolerance_scales_with_the_tension_limits(tmp_path):
    """The seed's limits x 1e4 (T_max = 50 kN): float round-off grows with the tensions past an absolute 1e-3 N,
    but stays far inside 2e-4 x max(T_max) = 10 N; a controller whose C is another robot's still fails."""
    import re

    import pvfc.codegen.commands as commands
    from pvfc.codegen.generate import render_controller, write_files
    from pvfc.modeling.controller import Controller

    spec = _scaled_seed(1e4)
    assert commands.compile_tolerances(spec) == pytest.approx((1e-5, 10.0))
    assert commands.compile_tolerances(_scaled_seed(1.0)) == pytest.approx((1e-9, 1e-3))  # the seed: unchanged
    controller = Controller(spec)
    write_files(render_controller(spec, controller), tmp_path / "right")
    line = commands.compile_check(spec, controller, tmp_path / "right", "cc")
    float_error = float(re.search(r"([0-9.e+-]+) N \(float", line).group(1))
    assert 1e-3 < float_error < 1.0, line  # the old absolute tolerance would have refused this controller
    # the C of a robot with 1e4 times heavier links: the law's load differs by thousands of newtons
    heavy = _scaled_seed(1e4, masses=1e4)
    write_files(render_controller(heavy, Controller(heavy)), tmp_path / "wrong")
    rule = r"float, allowed 10\): the tolerances are 2e-10 \(double\) and 0.0002 \(float\) x max\(T_max\) = 50000 N"
    with pytest.raises(commands.CompileCheckMismatch, match=rule):
        commands.compile_check(spec, controller, tmp_path / "wrong", "cc")
