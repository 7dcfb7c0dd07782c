"""`pvfc fmu` on the command line: file names, versions, --plant, --source-only."""
from __future__ import annotations

import zipfile

from fmpy import read_model_description

from pvfc.cli import main


def test_cli_writes_both_versions_by_default(tmp_path, capsys):
    assert main(["fmu", "--robot", "seed", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seed_fmi2.fmu", "seed_fmi3.fmu"]
    assert read_model_description(str(tmp_path / "seed_fmi2.fmu")).fmiVersion == "2.0"
    assert read_model_description(str(tmp_path / "seed_fmi3.fmu")).fmiVersion == "3.0"
    assert capsys.readouterr().out.count("validation: ok") == 2


def test_cli_plant_source_only_single_version(tmp_path, capsys):
    assert main(["fmu", "--plant", "--fmi-version", "3", "--source-only", "--out", str(tmp_path)]) == 0
    (fmu,) = tmp_path.iterdir()
    assert fmu.name == "seed_plant_fmi3.fmu"
    names = zipfile.ZipFile(fmu).namelist()
    assert "sources/buildDescription.xml" in names and not any(n.startswith("binaries/") for n in names)
    assert read_model_description(str(fmu)).coSimulation.modelIdentifier == "seed_plant"


def test_cli_reports_a_bad_spec(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'bad'\n")
    assert main(["fmu", "--robot", str(bad), "--out", str(tmp_path)]) == 2
    assert "bad.toml" in capsys.readouterr().err
