"""What the command line shows: the built-in robots in the help, each subcommand's own options only, progress
bars only on a terminal, and a results table as wide as its contents."""
from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from pvfc.cli import ROBOT_COMMANDS, build_parser, builtin_robots
from pvfc.runtime import commands

REPO = Path(__file__).resolve().parents[1]


def _help(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit):
        build_parser(argv).parse_args(argv)
    return capsys.readouterr().out


def test_the_robot_help_lists_every_robot_in_robots(capsys):
    shipped = sorted(p.stem for p in (REPO / "robots").glob("*.toml") if not p.stem.endswith("_scenarios"))
    assert builtin_robots() == shipped and len(shipped) >= 5
    text = " ".join(_help(["verify", "--help"], capsys).split())
    assert all(name in text for name in shipped), text


@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_commands_that_read_a_spec_offer_robot(command, capsys):
    assert "--robot" in _help([command, "--help"], capsys)


def test_import_offers_only_its_own_options(capsys):
    text = _help(["import", "--help"], capsys)
    assert "--robot" not in text and "--cable-set" in text and "--out" in text
    with pytest.raises(SystemExit):
        build_parser(["import"]).parse_args(["import", "caspr", "a.xml", "b.xml", "--out", "x.toml", "--robot", "s"])


@pytest.mark.parametrize("tty", [False, True])
def test_progress_bars_only_on_a_terminal(monkeypatch, tty):
    class Stream(io.StringIO):
        def isatty(self) -> bool:
            return tty

    monkeypatch.setattr(sys, "stderr", Stream())
    bar = commands._progress(10, "x", quiet=False)
    assert bar.disable is (not tty)
    bar.close()


def _summary(names: list[str]) -> dict:
    s = {"tension_min": 1.6016, "tension_max": 1234.5678, "tension_violations": 0, "energy_initial": 1.0,
         "energy_max": 1.0, "energy_final": 0.999, "passivity_margin": 6.7e-16, "tracking_error_final": None,
         "passed": True, "expect": ["passive"]}
    return {"scenarios": {n: dict(s) for n in names}}


def test_the_results_table_fits_long_names_and_values():
    names = ["short", "spatial8_realistic_passive_with_a_very_long_name"]
    lines = commands.table_text(_summary(names)).splitlines()
    head, rule, rows = lines[0], lines[1], lines[2:]
    assert len(rule) == len(head)
    # every column starts where its heading starts: the rows line up whatever the name's length
    starts = [head.index(h) + len(h) for h in ("T min", "T max", "E final", "track.")]
    for row in rows:
        for end in starts:
            assert row[end - 1] != " ", (row, end)
    assert rows[1].startswith(names[1] + " ") and "n/a" in rows[0]


@pytest.mark.parametrize("command", ["embedded", "bench"])
def test_image_budgets_are_user_options_with_the_documented_defaults(command, capsys):
    from pvfc.bench import embedded

    args = build_parser([command]).parse_args([command, "--flash-budget", "4096"])
    assert embedded.budgets_of(args) == embedded.Budgets(flash=4096, stack=1024)
    assert embedded.budgets_of(build_parser([command]).parse_args([command])) == embedded.Budgets(32768, 1024)
    with pytest.raises(SystemExit):
        build_parser([command]).parse_args([command, "--stack-budget", "-1"])
    assert "must be a positive number of bytes" in capsys.readouterr().err
