"""The examples the docs use ship in the package and run from an empty directory."""
from __future__ import annotations

import pytest

from pvfc.cli import main
from pvfc.modeling.spec import load_spec


def test_pvfc_example_lists_and_copies_the_tutorial_into_an_empty_directory(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["example"]) == 0
    listed = capsys.readouterr().out
    assert "tutorial: my_arm.toml, my_arm_scenarios.toml" in listed and "suspended: crane3.toml" in listed
    assert main(["example", "tutorial", "--out", "work"]) == 0
    spec = load_spec("work/tutorial/my_arm.toml")  # the docs' first example, from here
    assert (spec.nq, spec.nt, spec.nf) == (2, 4, 2)
    assert (tmp_path / "work" / "tutorial" / "my_arm_scenarios.toml").is_file()
    # nothing is written over a file, and an unknown name is refused naming the examples
    assert main(["example", "tutorial", "--out", "work"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["example", "nope"]) == 2
    assert "tutorial" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["tutorial", "suspended"])
def test_the_shipped_examples_are_the_repositorys(name):
    from importlib import resources
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1] / "examples" / name
    shipped = resources.files("pvfc.examples").joinpath(name)
    for path in repo.glob("*.toml"):
        assert shipped.joinpath(path.name).read_bytes() == path.read_bytes()
