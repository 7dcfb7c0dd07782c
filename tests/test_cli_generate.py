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
