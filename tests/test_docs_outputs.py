"""Every command output and measured figure quoted in docs/ and README.md is either produced by a test here
(or elsewhere in tests/) that runs it and compares, or marked illustrative with why (rule: tests/docs_markers.py).

The checking tests run the documented commands as written, from a scratch directory that links the
repository's examples/ and tests/ data (so paths print as in the docs), and compare with the quoted block:
words exactly (names, verdicts, the shape of each line), integers exactly (counts of samples, of points),
other numbers to REL relative (round-off figures below FLOOR are equal), lines that carry machine timings
ignored. The Python examples of docs/fmu.md and docs/python-api.md run as they are written, with the
pinned fmpy, and print what the page shows.
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from docs_markers import FENCE, MARKER, figures, known_tests, problems  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
VENV_BIN = ROOT / ".venv" / "bin"
THIS = Path(__file__).name

REL = 2e-3     # printed figures have 3 to 6 significant digits: a drift of 0.2 % is a change worth a doc update
FLOOR = 1e-12  # round-off figures (an energy rise of 1.11e-16 J) differ between compilers: both below is equal
NUM = re.compile(r"(?<![\w.])[-+]?(?:\d[\d,]*\.?\d*(?:e[-+]?\d+)?|inf|nan)(?![\w])", re.I)
TIMING = re.compile(r"simulated in .* of loop wall time|^TIME ")
# pvfc verify's table and verdicts, for pages that leave out the design check before them (and say so)
VERDICTS_ONLY = re.compile(TIMING.pattern + r"|^design check of |^  ")


# ---------------------------------------------------------------------------------------------- the marker rule

@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_output_and_figure_is_marked(page: Path) -> None:
    msgs = problems(page.relative_to(ROOT).as_posix(), page.read_text(encoding="utf-8"),
                    known_tests(ROOT / "tests"))
    assert not msgs, "\n".join(msgs)


SYNTHETIC = """# A page

The step takes 0.26 us on this laptop.

<!-- illustrative: one machine -->
The step takes 0.31 us there.

| robot | margin |
|---|---|
| seed | 2.253 N |

<!-- checked: test_docs_outputs.py::test_no_such_test -->
```
T in [1.6016, 3.3494] N
```

```sh
pvfc generate   # commands need no marker
```

<!-- illustrative: -->
```text
abbreviated
```

A tolerance of 1e-9 N and a link of 0.6 m are no figures; `0.123 N` in code is none either.
"""


def test_the_marker_check_finds_what_is_missing() -> None:
    msgs = problems("synthetic.md", SYNTHETIC, {f"{THIS}::test_the_marker_check_finds_what_is_missing"})
    assert len(msgs) == 4, msgs
    assert msgs[0].startswith("synthetic.md:3: paragraph (0.26 us) has no <!-- checked")
    assert msgs[1].startswith("synthetic.md:8: table (2.253 N) has no")
    assert msgs[2] == ("synthetic.md:13: marker names 'test_docs_outputs.py::test_no_such_test', "
                       "which is not a test in tests/")
    assert msgs[3] == "synthetic.md:22: illustrative marker without a test name or a reason"


def test_what_counts_as_a_figure() -> None:
    assert figures("tensions in [2.57, 7.03] N, 2.6e-5 m RMS") == ["2.6e-5"]  # an interval is no figure
    assert set(figures("~70 us (~240x), 5,300 instructions, 55.0 KB")) == {
        "~70 us", "~240x", "5,300 instructions", "55.0 KB"}
    assert figures("the command takes about 3 s") == ["takes about 3 s"]
    assert figures("field energy 0.0715 J at the start") == ["0.0715 J"]
    for not_a_figure in ("a tolerance of 1e-9 N", "links of 0.6 m and 0.5 m", "a 10-s run", "T_max = 10 N",
                         "gravity 9.81 m/s along -z", "`0.602 N` in code", "$0.257 \\times 2$ J",
                         "600 s with noisy sensors", "1 kHz", "in 600 s"):
        assert figures(not_a_figure) == [], not_a_figure


def test_markers_are_comments_on_their_own_line() -> None:
    assert MARKER.match("<!-- checked: a.py::test_b, c.py::test_d -->")
    assert MARKER.match("<!-- illustrative: timings of one machine -->")
    assert not MARKER.match("text <!-- illustrative: x -->")


# ---------------------------------------------------------------------------------------- comparing outputs

@dataclass(frozen=True)
class Block:
    """A fenced block of a page: its first line (1-based), info string, body and marker."""

    line: int
    info: str
    body: str
    marker: tuple[str, str] | None  # the one on the line above, if any


def blocks(page: Path) -> list[Block]:
    lines = page.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while not (FENCE.match(lines[j]) and lines[j].strip()[0] == m.group("fence")[0]
                   and not FENCE.match(lines[j]).group("info").strip()):
            j += 1
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        mk = MARKER.match(lines[k]) if k >= 0 else None
        out.append(Block(i + 1, m.group("info").strip(), "\n".join(lines[i + 1:j]),
                         (mk.group("kind"), mk.group("what")) if mk else None))
        i = j + 1
    return out


def checked_by(page: Path, test: str) -> list[tuple[str, Block]]:
    """(the commands of the `sh` block before it, the block) for each block of page whose marker names test."""
    out = []
    commands = ""
    for b in blocks(page):
        if b.info.split()[:1] in (["sh"], ["bash"]):
            commands = b.body
        elif b.marker and b.marker[0] == "checked" and f"{THIS}::{test}" in b.marker[1]:
            first, _, rest = b.body.partition("\n")
            if first.startswith("$ "):   # a transcript: the command, then what it prints
                out.append((first[2:], Block(b.line, b.info, rest, b.marker)))
            else:
                out.append((commands, b))
    assert out, f"{page.name}: no block is marked as checked by {test}"
    return out


def numbers_equal(quoted: str, actual: str) -> bool:
    if re.fullmatch(r"[-+]?[\d,]+", quoted) and re.fullmatch(r"[-+]?[\d,]+", actual):
        return quoted.replace(",", "") == actual.replace(",", "")   # counts: exactly
    a, b = float(quoted.replace(",", "")), float(actual.replace(",", ""))
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or (abs(a) < FLOOR and abs(b) < FLOOR) or abs(a - b) <= REL * max(abs(a), abs(b))


def line_matches(quoted: str, actual: str) -> bool:
    """The same words in the same order (whitespace aside), numbers to REL."""
    q, a = quoted.split(), actual.split()
    if len(q) != len(a):
        return False
    for wq, wa in zip(q, a, strict=True):
        nq, na = NUM.findall(wq), NUM.findall(wa)
        if NUM.sub("#", wq) != NUM.sub("#", wa) or len(nq) != len(na):
            return False
        if not all(numbers_equal(x, y) for x, y in zip(nq, na, strict=True)):
            return False
    return True


def compare(quoted: str, actual: str, *, complete: bool = True, ignore: re.Pattern[str] = TIMING) -> list[str]:
    """What differs between a quoted output and the actual one. A quoted line '...' stands for any lines; an
    excerpt (complete=False) may leave out lines anywhere. Lines matching ignore are left out of both."""
    q = [s for s in quoted.splitlines() if s.strip() and not ignore.search(s)]
    a = [s for s in actual.splitlines() if s.strip() and not ignore.search(s)]
    problems_: list[str] = []
    i = 0
    gap = not complete
    for line in q:
        if line.strip() == "...":
            gap = True
            continue
        j = i
        while j < len(a) and not line_matches(line, a[j]) and gap:
            j += 1
        if j < len(a) and line_matches(line, a[j]):
            i, gap = j + 1, not complete
            continue
        near = a[i] if i < len(a) else "<end of output>"
        problems_.append(f"quoted: {line.strip()}\n  tool:   {near.strip()}")
        break
    if not problems_ and complete and i < len(a):
        problems_.append("the tool prints more lines than quoted:\n  " + "\n  ".join(a[i:]))
    return problems_


def test_compare_can_fail() -> None:
    assert compare("T in [1.6016, 3.3494] N", "T in [1.6016, 3.3494] N") == []
    assert compare("T in [1.6016, 3.3494] N", "T in [1.6017, 3.3494] N") == []          # within REL
    assert compare("T in [1.6016, 3.3494] N", "T in [1.7016, 3.3494] N") != []
    assert compare("7 samples", "4 samples") != []                                      # counts exactly
    assert compare("a\nb", "a\nb\nc") != []                                             # a line left out
    assert compare("a\n...\nc", "a\nb\nc") == []
    assert compare("rise 1.11e-16", "rise 0.00e+00") == []                              # round-off
    assert compare("x 1 s simulated in 0.015 s of loop wall time", "") == []            # timings ignored


class Shell:
    """Runs documented commands in a scratch directory that looks like the repository's root to them."""

    def __init__(self, cwd: Path) -> None:
        self.cwd = cwd
        for name in ("examples", "tests", ".venv"):
            if not (cwd / name).exists():
                (cwd / name).symlink_to(ROOT / name)
        self.env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}",
                    "COLUMNS": "200"}
        self.done: dict[str, tuple[int, str]] = {}

    def run(self, commands: str) -> tuple[int, str]:
        """Exit status of the last command and stdout + stderr of all, each command run once per session."""
        if commands not in self.done:
            script = re.sub(r"\\\n\s*", " ", commands)
            script = "\n".join(line.split("  #")[0] for line in script.splitlines() if line.strip())
            proc = subprocess.run(["bash", "-c", script], cwd=self.cwd, env=self.env, capture_output=True,
                                  text=True, timeout=900)
            self.done[commands] = (proc.returncode, proc.stdout + proc.stderr)
        return self.done[commands]


@pytest.fixture(scope="module")
def shell(tmp_path_factory: pytest.TempPathFactory) -> Shell:
    return Shell(tmp_path_factory.mktemp("docs"))


def check_page(shell: Shell, page: str, test: str, *, complete: bool = True, status: int | None = 0,
               ignore: re.Pattern[str] = TIMING) -> None:
    """Run the commands before every block of page marked as checked by test and compare with the block."""
    for commands, block in checked_by(ROOT / page, test):
        assert commands, f"{page}:{block.line}: no sh block with the command before the output"
        code, out = shell.run(commands)
        if status is not None:
            assert code == status, f"{page}:{block.line}: {commands!r} exited with {code}:\n{out}"
        diff = compare(block.body, out, complete=complete, ignore=ignore)
        assert not diff, f"{page}:{block.line}: the quoted output differs from what the tool prints now:\n" \
                         + "\n".join(diff)


def agrees(quoted: str, value: float) -> bool:
    """A figure quoted in prose is the value rounded to the quoted digits: a decimal to one unit of its last
    digit (room for another compiler's rounding), '3100' (about) to half its last non-zero digit's unit, a
    count ('1,654', '0': the value is a whole number) exactly, another whole number ('16 mJ') to one unit."""
    text = quoted.replace(",", "")
    mantissa, _, exponent = text.lower().partition("e")
    if "." in mantissa or exponent:
        unit = 10.0 ** (-len(mantissa.partition(".")[2]) + int(exponent or 0))
        return abs(float(text) - value) <= unit * (1 + 1e-9)
    digits = mantissa.lstrip("-+")
    zeros = len(digits) - len(digits.rstrip("0")) if digits.strip("0") else 0
    if zeros:
        return abs(float(text) - value) <= 0.5 * 10.0 ** zeros
    return float(text) == value if float(value).is_integer() else abs(float(text) - value) <= 1.0


def check_phrases(page: str, phrases: dict[str, list[float]]) -> None:
    """Each phrase is in page as written, and its numbers agree with the values the tool gives now."""
    text = re.sub(r"\s+", " ", (ROOT / page).read_text(encoding="utf-8"))
    bad = []
    for phrase, values in phrases.items():
        if phrase not in text:
            bad.append(f"{page}: the phrase {phrase!r} is no longer in the page (update the test with it)")
            continue
        quoted = NUM.findall(re.sub(r"\d+-s\b|\$[^$]*\$", "", phrase))
        assert len(quoted) == len(values), f"{phrase!r}: {quoted} vs {values}"
        bad += [f"{page}: {phrase!r}: {q} but the tool gives {v:.6g}"
                for q, v in zip(quoted, values, strict=True) if not agrees(q, v)]
    assert not bad, "\n".join(bad)


def test_agrees() -> None:
    assert agrees("2.6e-5", 2.574e-5) and agrees("16.35", 16.353) and agrees("1,654", 1654)
    assert agrees("3100", 3125.5) and agrees("0", 0.0) and agrees("16", 16.38)
    assert not agrees("7", 4) and not agrees("14.19", 16.35) and not agrees("2.6e-5", 2.9e-5)
    assert not agrees("3100", 3160.0) and not agrees("0", 1.0)


# ------------------------------------------------------------------------------------------- docs/tutorial.md

TUTORIAL = "docs/tutorial.md"


@pytest.mark.slow
def test_tutorial_generate_output(shell: Shell) -> None:
    check_page(shell, TUTORIAL, "test_tutorial_generate_output")


@pytest.mark.slow
def test_tutorial_fmu_output(shell: Shell) -> None:
    check_page(shell, TUTORIAL, "test_tutorial_fmu_output")


def tutorial_verify(shell: Shell) -> dict:
    """summary.json of the tutorial's pvfc verify (the FMUs it verifies built first)."""
    for commands, _ in checked_by(ROOT / TUTORIAL, "test_tutorial_fmu_output"):
        assert shell.run(commands)[0] == 0
    check_page(shell, TUTORIAL, "test_tutorial_verify_output", ignore=VERDICTS_ONLY)
    return json.loads((shell.cwd / "build/my_arm/verify/summary.json").read_text())["scenarios"]


@pytest.mark.slow
def test_tutorial_verify_output(shell: Shell) -> None:
    tutorial_verify(shell)


@pytest.mark.slow
def test_tutorial_verify_figures(shell: Shell) -> None:
    s = tutorial_verify(shell)
    g1, g20, ad, wall, long_ = (s[f"my_arm_{n}"] for n in ("gamma1", "gamma20", "adaptive_gamma20", "wall", "long"))
    check_phrases(TUTORIAL, {
        "tensions in [2.57, 7.03] N": [g1["tension_min"], g1["tension_max"]],
        "on the circle to 2.6e-5 m RMS": [g1["tracking_error_rms_last_revolution"]],
        "the exact box interval is $[-8.66, 16.35]$": [],
        "2.70 N below `T_min`": [g20["tension_excess_at_start"]],
        "4 samples outside before": [g20["tension_violations"]],
        "$\\gamma$ to 16.35 for 5 samples": [ad["gamma_used_min"], ad["gamma_saturated_samples"]],
        "first contact at 2.23 s": [wall["first_contact_time"]],
        "falls by 16 mJ": [1e3 * (wall["energy_initial"] - wall["energy_final"])],
        "(-0.8 mJ between": [1e3 * long_["energy_growth"]],
        "0.7 mJ removed by": [1e3 * long_["energy_removed_total"]],
        "RMS tracking 2.8e-5 m": [long_["tracking_error_rms_last_revolution"]],
    })
    assert [round(x, 2) for x in g20["gamma_box_initial"]] == [-8.66, 16.35]


@pytest.mark.slow
def test_tutorial_design_check_failures(shell: Shell) -> None:
    (shell.cwd / "build/my_arm").mkdir(parents=True, exist_ok=True)
    check_page(shell, TUTORIAL, "test_tutorial_design_check_failures", status=2)


@pytest.mark.slow
def test_tutorial_crane_output(shell: Shell) -> None:
    check_page(shell, TUTORIAL, "test_tutorial_crane_output", complete=False)  # the page quotes two lines


@pytest.mark.slow
def test_tutorial_workspace_output(shell: Shell) -> None:
    (shell.cwd / "build/my_arm").mkdir(parents=True, exist_ok=True)
    test_tutorial_design_check_failures(shell)   # writes bad_arm.toml
    check_page(shell, TUTORIAL, "test_tutorial_workspace_output")
    code, out = shell.run("pvfc workspace --robot examples/tutorial/my_arm.toml --out build/my_arm/ws")
    assert code == 0, out
    margin, lo, hi = (float(x) for x in re.search(
        r">= ([-\d.]+) N .*gamma in \[([-\d.]+), ([-\d.]+)\]", out).groups())
    check_phrases(TUTORIAL, {"a margin of at least 1.780 N": [margin], "$\\gamma$ in $[-9.77, 9.47]$": []})
    assert (lo, hi) == (-9.77, 9.47), out


def tutorial_what_if(shell: Shell) -> dict:
    """summary.json of the what-if scenarios, the scenario file written from the page's TOML block."""
    toml = next(b.body for b in blocks(ROOT / TUTORIAL) if b.info == "toml" and "[scenario.fast]" in b.body)
    (shell.cwd / "build/my_arm").mkdir(parents=True, exist_ok=True)
    (shell.cwd / "build/my_arm/what_if.toml").write_text(toml + "\n")
    check_page(shell, TUTORIAL, "test_tutorial_what_if_output", status=1,   # 'fast' misses its verdict
               ignore=VERDICTS_ONLY)
    return json.loads((shell.cwd / "build/my_arm/what_if/summary.json").read_text())["scenarios"]


@pytest.mark.slow
def test_tutorial_what_if_output(shell: Shell) -> None:
    s = tutorial_what_if(shell)
    fast, t15, ad, s08 = (s[n] for n in ("fast", "fast_T15", "fast_adaptive", "speed08"))
    check_phrases(TUTORIAL, {
        "the arm needs up to 12.8 N, and 504 of": [fast["tension_max"], fast["tension_violations"]],
        "fit ([3.50, 13.30] N)": [t15["tension_min"], t15["tension_max"]],
        "to 0.8: [3.37, 8.69] N": [0.8, s08["tension_min"], s08["tension_max"]],
        "(555 samples clipped": [ad["tension_clipped_samples"]],
        "from 2.2e-5 m to 3.0e-4 m": [fast["tracking_error_rms_last_revolution"],
                                      ad["tracking_error_rms_last_revolution"]],
    })


def tutorial_variant(changes: dict[str, dict], cable3: list[float] | None = None, base: str = "tutorial"):
    """The tutorial's arm (or the crane) with some tables changed, as a spec."""
    import tomllib

    from pvfc.modeling.spec import parse_spec

    path = ROOT / ("examples/tutorial/my_arm.toml" if base == "tutorial" else "examples/suspended/crane3.toml")
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    for table, entries in changes.items():
        data[table] = {**data[table], **entries} if isinstance(data.get(table), dict) else entries
    if cable3 is not None:
        data["cable"][2]["anchor"] = cable3
    return parse_spec(data, path.name)


def design(spec):  # noqa: ANN001, ANN201 - a RobotSpec in, a DesignReport out
    from pvfc.modeling.checks import design_report

    return design_report(spec)


BAD_ANCHOR = [0.3, 1.2]
MOVED_PATH = {"field": {"center": [0.62, 0.5], "radius": 0.08},
              "start": {"position": [0.674, 0.584], "elbow": "positive"}}
SMALL_PATH = {"field": {"center": [0.55, 0.45], "radius": 0.06},
              "start": {"position": [0.593, 0.517], "elbow": "positive"}}


@pytest.mark.slow
def test_tutorial_design_figures() -> None:
    arm = design(tutorial_variant({}))
    low = design(tutorial_variant({"controller": {"Ebar": 0.2}}))
    closer = design(tutorial_variant({"start": {"position": [0.636, 0.585], "elbow": "positive"}}))
    slow = design(tutorial_variant({"field": {"speed": 0.3}}))
    start = arm.start_energies[0][2]
    crane5 = design(tutorial_variant({"limits": {"T_min": 0.0, "T_max": 5.0}}, base="crane"))
    best_out = float(re.search(r"leaves the box by ([\d.]+) N", " ".join(crane5.errors)).group(1))
    check_phrases(TUTORIAL, {
        "(one revolution in 2.36 s)": [2 * math.pi * 0.15 / 0.4],
        "stays 1.78 N from both limits, out of at most 4.75 N": [arm.margin_min, (10.0 - 0.5) / 2],
        "closure holds at every sampled point (0.602 > 0)": [arm.closure_min, 0],
        "gives the shipped design (closure 0.602 N, margin 1.782 N)": [arm.closure_min, arm.margin_min],
        "clears the path (0.0715 J)": [low.path_energy_max],
        "the band has shrunk to 1.5 cm": [100 * min(low.band_inner, low.band_outer)],
        "the field energy is 0.104 J": [closer.start_energies[0][2]],
        "at 0.3 it is 0.145 J at the start and 0.040 J on the path": [0.3, slow.start_energies[0][2],
                                                                       slow.path_energy_max],
        "$0.257 \\times (1/0.4)^2$ = 1.61 J": [start * (1 / 0.4) ** 2],
        "leaves the box by 4.84 N; the cables must hold the robot's weight, 19.62 N,": [best_out, 2 * 9.81],
    })
    assert 0.2 < start < 0.3 and not arm.errors and low.errors


@pytest.mark.slow
def test_tutorial_fix_figures() -> None:
    """The fixes of 'Wrench closure is lost': design check figures, then pvfc verify's default scenario."""
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import load_scenarios

    specs = {"moved": tutorial_variant(MOVED_PATH, BAD_ANCHOR), "small": tutorial_variant(SMALL_PATH, BAD_ANCHOR),
             "wide": tutorial_variant({**SMALL_PATH, "limits": {"T_min": 0.0, "T_max": 20.0}}, BAD_ANCHOR),
             "tmin0": tutorial_variant({**SMALL_PATH, "limits": {"T_min": 0.0, "T_max": 10.0}}, BAD_ANCHOR)}
    reports = {k: design(s) for k, s in specs.items()}
    runs = {}
    for k, spec in specs.items():
        sc = load_scenarios(spec, None).scenarios[0]
        runs[k] = Runner(spec, RunOptions(backend="c", plant="c")).run(sc).metrics
    below0 = runs["tmin0"]["tension_violations"]
    check_phrases(TUTORIAL, {
        "passes: closure 0.241 N, margin 0.445 N,": [reports["moved"].closure_min, reports["moved"].margin_min],
        "keeps the tensions in [0.82, 8.61] N": [runs["moved"]["tension_min"], runs["moved"]["tension_max"]],
        "closure 0.037 N and a margin of **-0.360 N**": [reports["small"].closure_min, reports["small"].margin_min],
        "finds 103 samples outside the box, down to -0.014 N": [runs["small"]["tension_violations"],
                                                                  runs["small"]["tension_min"]],
        "has a margin of 0.267 N,": [reports["wide"].margin_min],
        "passes with tensions in [0.43, 15.24] N": [runs["wide"]["tension_min"], runs["wide"]["tension_max"]],
        "(margin 0.134 N) is enough here: 0 samples leave the box": [reports["tmin0"].margin_min, below0],
    })


# --------------------------------------------------------------------------------------------- docs/verify.md

VERIFY = "docs/verify.md"


def options_of(command: str) -> set[str]:
    """The long options of `pvfc <command>`, from its parser."""
    from pvfc.cli import build_parser

    sub = build_parser([command])._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
    return {o for a in sub._actions for o in a.option_strings if o.startswith("--")} - {"--help"}


def test_verify_synopsis() -> None:
    """The synopsis lists every option of pvfc verify, and no other."""
    (block,) = [b for _, b in checked_by(ROOT / VERIFY, "test_verify_synopsis")]
    assert set(re.findall(r"--[a-z][\w-]*", block.body)) == options_of("verify")


def test_readme_command_line() -> None:
    """The README's summary names every command, each with options it has."""
    from pvfc.cli import COMMANDS

    (block,) = [b for _, b in checked_by(ROOT / "README.md", "test_readme_command_line")]
    named = re.findall(r"^pvfc (\w+)", block.body, re.M)
    assert sorted(set(named)) == sorted(COMMANDS)
    for line in block.body.splitlines():
        command = line.split()[1]
        options = set(re.findall(r"--[a-z][\w-]*", line.split("#")[0]))
        assert options <= options_of(command), f"{line}: {options - options_of(command)}"


@pytest.mark.slow
def test_verify_seed_gamma1_output(shell: Shell) -> None:
    check_page(shell, VERIFY, "test_verify_seed_gamma1_output")
    out = shell.cwd / "build/seed_gamma1"
    detail = next(v["detail"] for v in json.loads((out / "summary.json").read_text())["scenarios"]["seed_gamma1"]
                  ["verdicts"] if v["verdict"] == "tracks the path")
    page = re.sub(r"\s+", " ", (ROOT / VERIFY).read_text(encoding="utf-8"))
    quoted = re.search(r'"verdict": "tracks the path", "ok": true, "detail": "([^"]*)"', page).group(1)
    assert compare(quoted, detail) == []


@pytest.mark.slow
def test_verify_csv_header(shell: Shell) -> None:
    """The seed's CSV columns, from the CSV of the page's first command."""
    check_page(shell, VERIFY, "test_verify_seed_gamma1_output")
    header = (shell.cwd / "build/seed_gamma1/seed_gamma1.csv").read_text().splitlines()[1]
    (block,) = [b for _, b in checked_by(ROOT / VERIFY, "test_verify_csv_header")]
    assert block.body == header


@pytest.mark.slow
def test_verify_sweep_figures(shell: Shell) -> None:
    (commands,) = [b.body for b in blocks(ROOT / VERIFY) if "--sweep 32" in b.body and b.info == "sh"]
    code, out = shell.run(commands)
    assert code == 0, out
    sweep = json.loads((shell.cwd / "build/sweep/summary.json").read_text())["sweep"]
    worst = {k: v["value"] for k, v in sweep["worst"].items()}
    check_phrases(VERIFY, {
        "32 runs around `seed_wall`, none missed": [sweep["runs"]],
        "tensions in [0.922, 3.944] N, largest energy rise 4.4e-16 J, largest final distance 1.03e-2 m":
            [worst["tension_min"], worst["tension_max"], worst["passivity_margin"], worst["tracking_error_final"]],
    })
    assert sweep["failed"] == 0
    assert f"--sweep-run {sweep['worst']['tension_max']['seed']}` reruns the run with the largest tension" in \
        (ROOT / VERIFY).read_text()


# ------------------------------------------------------------------------------------------------ docs/fmu.md

FMU = "docs/fmu.md"


def seed_fmus(shell: Shell) -> None:
    """build/fmu/seed/ as the page's two pvfc fmu commands write it."""
    check_page(shell, FMU, "test_fmu_cli_output")


def python_blocks(page: str) -> list[str]:
    return [b.body for b in blocks(ROOT / page) if b.info == "python"]


def run_python(shell: Shell, source: str, name: str) -> str:
    """Run a script in the scratch directory with the .venv's Python (the pinned fmpy); its stdout."""
    script = shell.cwd / name
    script.write_text(source)
    proc = subprocess.run([str(VENV_BIN / "python"), script.name], cwd=shell.cwd, env=shell.env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"{name}:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


@pytest.mark.slow
def test_fmu_cli_output(shell: Shell) -> None:
    seed_fmus(shell)


@pytest.mark.slow
def test_fmu_python_examples(shell: Shell) -> None:
    """The closed loop (FMI 2), saving and restoring a state, the FMI 3 controller alone: as written."""
    seed_fmus(shell)
    loop, save, fmi3 = python_blocks(FMU)
    outputs = [b.body for _, b in checked_by(ROOT / FMU, "test_fmu_python_examples")]
    assert compare(outputs[0], run_python(shell, loop, "fmu_loop.py")) == []
    # the save/restore lines, on a controller opened and initialised the way the loop opens it
    restore = loop.split("ctl, cv = open_fmu")[0] + (
        'ctl, cv = open_fmu("build/fmu/seed/seed_fmi2.fmu", "controller")\n'
        "ctl.enterInitializationMode()\nctl.exitInitializationMode()\n" + save +
        '\nctl.setFMUstate(ctl.deSerializeFMUstate(blob))\nprint(len(blob))\n')
    size = int(run_python(shell, restore, "fmu_state.py"))
    check_phrases(FMU, {"blob (2,016 bytes for the seed's controller)": [size]})
    assert compare(outputs[1], run_python(shell, fmi3, "fmu3.py")) == []
    quick = 'import fmpy\nprint(len(fmpy.simulate_fmu("build/fmu/seed/seed_fmi3.fmu", stop_time=0.01)))\n'
    assert run_python(shell, quick, "fmu_quick.py").split() == ["11"]


def test_fmpy_names_the_instantiation_token_guid() -> None:
    """docs/fmu.md: FMU3Slave takes guid=, not instantiationToken= (the pinned fmpy)."""
    from fmpy.fmi3 import FMU3Slave

    text = re.sub(r"\s+", " ", (ROOT / FMU).read_text(encoding="utf-8"))
    assert "use `fmpy.fmi3.FMU3Slave` with `guid=md.guid`" in text
    assert "its constructor takes no `instantiationToken=`" in text
    with pytest.raises(TypeError, match="instantiationToken"):
        FMU3Slave(instantiationToken="x", unzipDirectory="/nonexistent", modelIdentifier="m")


ERRORS_SCRIPT = '''
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

path = "build/fmu/seed/seed_fmi2.fmu"
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="controller")
fmu.instantiate(loggingOn=True)
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
t = 0.0
for _ in range(100):
    fmu.doStep(t, 1e-3)
    t += 1e-3
for call in (lambda: fmu.setReal([vr["Ebar"]], [2.0]), lambda: fmu.doStep(0.5, 1e-3)):
    try:
        call()
    except Exception:  # fmpy raises on Error: the message is what matters
        pass
'''


@pytest.mark.slow
def test_fmu_error_messages(shell: Shell) -> None:
    """The two messages: Ebar set in step mode, a step at 0.5 s when the FMU is at 0.1 s."""
    seed_fmus(shell)
    (quoted,) = [b.body for _, b in checked_by(ROOT / FMU, "test_fmu_error_messages")]
    assert compare(quoted, run_python(shell, ERRORS_SCRIPT, "fmu_errors.py"), complete=False) == []


# ----------------------------------------------------------------------------------------- docs/python-api.md

PYTHON_API = "docs/python-api.md"


def printed_comments(source: str) -> str:
    """The '# ...' lines right after a print(...) in an example: what the page says it prints."""
    lines = source.splitlines()
    out = []
    for prev, line in zip(lines, lines[1:], strict=False):
        if "print(" in prev and line.startswith("# "):
            out.append(line[2:])
    return "\n".join(out)


@pytest.mark.slow
def test_python_api_examples(shell: Shell, monkeypatch: pytest.MonkeyPatch,
                             capsys: pytest.CaptureFixture[str]) -> None:
    """Specs, the controller as CasADi Functions, the closed loop, the parameters: as written, in one session."""
    spec_block, ctl_block, loop_block, params_block = python_blocks(PYTHON_API)[:4]
    monkeypatch.chdir(ROOT)   # the page's paths are the repository's
    ns: dict = {}
    exec(compile(spec_block, "spec example", "exec"), ns)  # noqa: S102 - the page's own example
    assert (ns["spec"].nq, ns["spec"].nt, ns["spec"].nf) == (2, 4, 2)
    for block in (ctl_block, loop_block):
        capsys.readouterr()
        exec(compile(block, "example", "exec"), ns)  # noqa: S102
        printed = capsys.readouterr().out
        assert compare(printed_comments(block), printed) == [], printed
    exec(compile(params_block, "parameters", "exec"), ns)  # noqa: S102
    assert ns["p"][ns["sl"]["gamma_nominal"]] == 2.0
    # the loop's last sample (t = 0.999 s) is the one pvfc verify writes to its CSV there
    check_page(shell, VERIFY, "test_verify_seed_gamma1_output")
    rows = (shell.cwd / "build/seed_gamma1/seed_gamma1.csv").read_text().splitlines()
    head = rows[1].split(",")
    row = next(r.split(",") for r in rows[2:] if r.startswith("0.999,"))
    csv_T = " ".join(f"{float(row[head.index(f'T{i + 1}')]):.4f}" for i in range(6))
    assert compare(printed_comments(loop_block).split("]")[0].strip("["), csv_T) == []


@pytest.mark.slow
def test_python_api_scenario_examples(shell: Shell) -> None:
    """The Runner loop over gamma and the process-pool sweep print what the page shows."""
    runner_block, pool_block = python_blocks(PYTHON_API)[4:6]
    quoted = [b.body for _, b in checked_by(ROOT / PYTHON_API, "test_python_api_scenario_examples")]
    assert compare(quoted[0], run_python(shell, runner_block, "api_runner.py")) == []
    assert compare(quoted[1], run_python(shell, pool_block, "api_pool.py")) == []


@pytest.mark.slow
def test_python_api_dask_example(shell: Shell) -> None:
    """'Its output is the process pool's above, bit for bit.'"""
    dask_block = python_blocks(PYTHON_API)[6]
    (pool_output,) = [b.body for _, b in checked_by(ROOT / PYTHON_API, "test_python_api_scenario_examples")][1:]
    assert run_python(shell, dask_block, "api_dask.py").strip() == pool_output.strip()


# ---------------------------------------------------------------------------------------------- docs/caspr.md

CASPR = "docs/caspr.md"


@pytest.mark.slow
def test_caspr_import_output(shell: Shell) -> None:
    """The spatial test model's import prints what the page shows, and writes the excerpt's lines."""
    check_page(shell, CASPR, "test_caspr_import_output")
    written = (shell.cwd / "build/caspr/spatial8.toml").read_text().splitlines()
    excerpt = next(b.body for b in blocks(ROOT / CASPR) if b.info == "toml" and 'name = "spatial8"' in b.body)
    missing = [line for line in excerpt.splitlines() if line.strip() and line not in written]
    assert not missing, "lines of the page's excerpt the import no longer writes:\n" + "\n".join(missing)


@pytest.mark.slow
def test_caspr_refusal_output(shell: Shell) -> None:
    check_page(shell, CASPR, "test_caspr_refusal_output", status=2)


EBAR_MODELS = {  # the table's first column: (bodies, cables, cable set) under tests/data/caspr-scdm/
    "IPAnema_1, cable set `original`": ("spatial_manipulators/IPAnema_1/IPAnema_1", "original"),
    "IPAnema_1, cable set `IROS_CASPR_2016`": ("spatial_manipulators/IPAnema_1/IPAnema_1", "IROS_CASPR_2016"),
    "KNTU_planar": ("planar_manipulators/KNTU_planar/KNTU_planar", None),
}


@pytest.mark.slow
def test_caspr_ebar_table() -> None:
    """The Ebar table: the field energy on the path and in the tube, Ebar and 1.5 x the path's, per model."""
    from pvfc.importers.caspr import convert

    text = (ROOT / CASPR).read_text(encoding="utf-8")
    rows: dict[str, str] = {}
    for r in text.splitlines():   # the first table naming a model is the Ebar table (the library's comes later)
        if r.startswith("| ") and " J |" in r:
            rows.setdefault(r.split("|")[1].strip(), r)
    bad = []
    energies = {}
    for name, (stem, cable_set) in EBAR_MODELS.items():
        base = ROOT / "tests/data/caspr-scdm" / stem
        cv = convert(f"{base}_bodies.xml", f"{base}_cables.xml", cable_set=cable_set)
        quoted = NUM.findall(rows[name].split("|", 2)[2].replace("1.5 x", ""))
        actual = [cv.choice.path_energy, cv.choice.tube.energy, cv.ebar, 1.5 * cv.choice.path_energy]
        energies[name] = actual
        bad += [f"{name}: {q} but the import gives {a:.6g}" for q, a in zip(quoted, actual, strict=True)
                if not agrees(q, a)]
    assert not bad, "\n".join(bad)
    iros = energies["IPAnema_1, cable set `IROS_CASPR_2016`"]
    check_phrases(CASPR, {"(25 kg, cable set `IROS_CASPR_2016`) 2.9 J on the path and 80 J in the tube": [
        25, iros[0], iros[1]]})


def unguarded_figures(signals: dict, m: dict, rise: dict[float, float]) -> None:
    """passivity.md, method.md and README.md on seed_long_unguarded: the rise in 10 s and 300 s (runs that
    long), when the tensions leave the box, when most samples are outside (a 20-s window), when it diverges
    (100 J), the rise at 1800 s (of the thinned signals)."""
    import numpy as np

    t, E, T = signals["t"], signals["E_stored"], np.asarray(signals["T"])
    outside = ((T < -1e-9) | (T > 5.0 + 1e-9)).any(axis=1)
    most = next(a for a in range(0, 3600, 20) if outside[(t >= a) & (t < a + 20)].mean() > 0.5)
    diverged = float(t[np.argmax(E > 100.0)])
    check_phrases(PASSIVITY, {
        "it rises by 2.9 mJ in 10 s, 0.1 J in 300 s,": [1e3 * rise[10.0], 10, rise[300.0], 300],
        "after about 2190 s (in most samples from 2900 s on) and the run diverges after about 3100 s": [
            m["tension_first_violation_time"], most, diverged],
        "diverges after ~3100 s (+1.27 J at 1800 s)": [diverged, float(E[np.searchsorted(t, 1800.0)] - E[0]),
                                                      1800],
    })
    check_phrases("docs/method.md", {"gains 2.9 mJ in 10 s at 1 kHz and diverges after about 3100 s": [
        1e3 * rise[10.0], 10, 1, diverged]})
    check_phrases("README.md", {"diverges after about 50 minutes at 1 kHz": [diverged / 60, 1]})


def page_lines(page: str) -> list[str]:
    return (ROOT / page).read_text(encoding="utf-8").splitlines()


def table_rows(lines: list[str], name: str, skip: str = r"[^|]*") -> dict[str, list[str]]:
    """{scenario: its cells} of the Markdown table rows whose first cell is a name matching `name` in
    backticks (then `skip`, the rest of the cells not compared), among `lines`."""
    rows = {}
    for line in lines:
        m = re.match(rf"^\| `({name})`{skip}\|(.*)\|\s*$", line)
        if m:
            rows[m.group(1)] = [c.strip() for c in m.group(2).split("|")]
    return rows


def seed_table_rows() -> dict[str, list[str]]:
    """verify.md's table of the seed's scenarios: {scenario: its cells after the name}."""
    return table_rows(page_lines(VERIFY), r"seed_\w+")


@pytest.mark.slow
@pytest.mark.parametrize("name", list(seed_table_rows()))
def test_verify_seed_scenarios_table(name: str) -> None:
    """A row of the table: run its scenario (pvfc verify --backend c computes the same metrics) and compare
    cell by cell at the quoted digits; round-off figures (both below FLOOR) are equal. The long rows are
    long runs (3600 s, 600 s): minutes on 2 cores."""
    from pvfc.modeling.spec import load_spec
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    spec = load_spec("seed")
    (sc,) = load_scenarios(spec, default_scenario_path(spec, "seed")).select([name])
    res = Runner(spec, RunOptions(backend="c", plant="c", record_every=None)).run(sc)
    m = res.metrics
    assert res.passed, res.verdicts
    if name == "seed_long":       # passivity.md quotes the same hour
        check_phrases(PASSIVITY, {
            "over the last revolution 8.7e-6 m (1 ms) and tensions in [1.602, 3.349] N over the whole hour": [
                m["tracking_error_rms_last_revolution"], 1, m["tension_min"], m["tension_max"]]})
    if name == "seed_long_unguarded":   # the paper's law: how its energy grows, on three pages
        runner = Runner(spec, RunOptions(backend="c", plant="c", record_every=10 ** 9))
        rise = {}
        for d in (10.0, 300.0):
            short = runner.run(sc.with_changes(duration=d)).metrics
            rise[d] = short["energy_final"] - short["energy_initial"]
        unguarded_figures(res.signals, m, rise)
    if name == "seed_adaptive_gamma5":
        check_phrases("docs/method.md", {
            "the box's upper end is 3.462 at the start": [m["gamma_box_initial"][1]],
            "and reaches 5 once the arm is on the circle; 26 samples saturated, none clipped, tensions in "
            "[0, 5.00] N": [m["gamma_used_max"], m["gamma_saturated_samples"], m["tension_min"], m["tension_max"]]})
        assert m["tension_clipped_samples"] == 0
    if name == "seed_gamma5":
        check_phrases("docs/method.md", {"(`seed_gamma5`) starts 2.15 N below $T_{\\min}$ and has 22 samples": [
            m["tension_excess_at_start"], m["tension_violations"]]})
    if name == "seed_wall":
        check_phrases("docs/method.md", {
            "With the correct sign: no rise above 4.4e-16 J, 4.2 % of the energy dissipated in the wall, tensions "
            "in [1.32, 3.80] N": [m["passivity_margin"], 100 * (1 - m["energy_final"] / m["energy_initial"]),
                                  m["tension_min"], m["tension_max"]]})
    if name == "seed_wall_long":
        dissipated = 1 - m["energy_final"] / m["energy_initial"]
        check_phrases(PASSIVITY, {
            "(`seed_wall_long`: at most 5e-14 J above its running minimum over 600 s, with more than 80 % of": [
                m["energy_rise_after_contact"], 600, 80 if dissipated > 0.8 else 100 * dissipated]})
    tensions, outside, rise, tracking, removed = seed_table_rows()[name]
    actual = [(tensions, [m["tension_min"], m["tension_max"]]), (outside, [m["tension_violations"]]),
              (rise, [m["passivity_margin"]]), (tracking, [m["tracking_error_rms_last_revolution"]]),
              (removed, [m["energy_removed_total"]])]
    if m["tension_first_violation_time"] is not None and "outside the box from" in tensions:
        actual[0] = (tensions, [m["tension_min"], m["tension_max"], m["tension_first_violation_time"]])
    bad = []
    for cell, values in actual:
        quoted = NUM.findall(cell)
        assert len(quoted) == len(values), f"{name}: cell {cell!r}"
        bad += [f"{name}: {cell!r}: {q} but the run gives {v:.6g}" for q, v in zip(quoted, values, strict=True)
                if not (agrees(q, v) or abs(float(q.replace(",", ""))) < FLOOR and abs(v) < FLOOR)]
    assert not bad, "\n".join(bad)


# ------------------------------------------------------------------------------------------- docs/parallel.md

PARALLEL = "docs/parallel.md"


@pytest.mark.slow
def test_parallel_design_check_output() -> None:
    """The spatial8 design check, as pvfc generate and pvfc verify print it."""
    from pvfc.modeling.spec import load_spec

    (quoted,) = [b.body for _, b in checked_by(ROOT / PARALLEL, "test_parallel_design_check_output")]
    assert compare(quoted, design(load_spec("spatial8")).text()) == []


def parallel_table_rows() -> dict[str, list[str]]:
    return table_rows(page_lines(PARALLEL), r"\w+_(?:track|long|offpath|wall)")


@pytest.fixture(scope="session")
def shipped_run_metrics(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201 - name -> metrics
    """The metrics of a shipped scenario (C controller, compiled plant), run once per test run: the pages'
    tables quote the same runs, and the xdist workers share the result (a build cache entry of its own)."""
    from conftest import shared_directory

    from pvfc.buildcache import cached_directory
    from pvfc.modeling.spec import load_spec
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    cache = shared_directory(tmp_path_factory, "shipped_run_metrics")

    def metrics(name: str) -> dict:
        def run(work: Path) -> None:
            robot = name.split("_")[0]
            spec = load_spec(robot)
            (sc,) = load_scenarios(spec, default_scenario_path(spec, robot)).select([name])
            m = Runner(spec, RunOptions(backend="c", plant="c", record_every=10 ** 9)).run(sc).metrics
            (work / "metrics.json").write_text(json.dumps(m, default=float), encoding="utf-8")

        return json.loads((cached_directory(cache, name, run) / "metrics.json").read_text(encoding="utf-8"))

    return metrics


@pytest.mark.slow
@pytest.mark.parametrize("name", list(parallel_table_rows()))
def test_parallel_scenarios_table(name: str, shipped_run_metrics) -> None:  # noqa: ANN001
    """A row of the table: tensions (the limits in brackets are the spec's), final distance, stored energy."""
    m = shipped_run_metrics(name)
    tensions, distance, energy = parallel_table_rows()[name]
    pairs = list(zip(NUM.findall(tensions.split("(")[0]), [m["tension_min"], m["tension_max"]], strict=True))
    if distance != "-":
        pairs.append((distance, m["tracking_error_final"]))
    if "falls from" in energy:
        pairs += list(zip(NUM.findall(energy), [m["energy_initial"], m["energy_final"]], strict=True))
    elif "first contact" in energy:  # start, contact time, rise above the running minimum after it, end
        pairs += list(zip(NUM.findall(energy), [m["energy_initial"], m["first_contact_time"],
                                                m["energy_rise_after_contact"], m["energy_final"]], strict=True))
    else:
        pairs.append((NUM.findall(energy)[-1], m["passivity_margin"]))
    bad = [f"{name}: {q} but the run gives {v:.6g}" for q, v in pairs
           if not (agrees(q, v) or float(q) < FLOOR and abs(v) < FLOOR)]
    assert not bad, "\n".join(bad)
    if name == "spatial8_track":   # the README quotes the same run
        check_phrases("README.md", {
            "a 60-s run ends 3.8e-6 m from its circle (8.9e-6 m RMS over the last revolution) with tensions in "
            "[63, 136] N of [0, 200]": [m["tracking_error_final"], m["tracking_error_rms_last_revolution"],
                                        m["tension_min"], m["tension_max"], 0, 200]})


def orientation_rows() -> dict[str, list[str]]:
    """verify.md's checked orientation table: scenario -> [initial, final, max, RMS] as quoted."""
    lines = page_lines(VERIFY)
    (at,) = [i for i, line in enumerate(lines) if MARKER.match(line) and "test_verify_orientation_table" in line]
    end = next((i for i in range(at + 1, len(lines)) if not lines[i].startswith("|")), len(lines))
    return table_rows(lines[at + 1:end], r"\w+")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["planar4_track", "planar4_offpath", "spatial8_track", "spatial8_offpath",
                                  "spatial8_vertical", "spatial8_fixed_gamma"])
def test_verify_orientation_table(name: str, shipped_run_metrics) -> None:  # noqa: ANN001
    """A row of verify.md's orientation table: the run's orientation error metrics [rad]."""
    rows = orientation_rows()
    assert set(rows) == {"planar4_track", "planar4_offpath", "spatial8_track", "spatial8_offpath",
                         "spatial8_vertical", "spatial8_fixed_gamma"}, "the parametrisation lists the rows"
    m = shipped_run_metrics(name)
    keys = ("orientation_error_initial", "orientation_error_final", "orientation_error_max_last_revolution",
            "orientation_error_rms_last_revolution")
    bad = [f"{name}: {key} {q} but the run gives {m[key]:.6g}" for q, key in zip(rows[name], keys, strict=True)
           if not agrees(q, m[key])]
    assert not bad, "\n".join(bad)


# ------------------------------------------------------------------------------------------ docs/passivity.md

PASSIVITY = "docs/passivity.md"


def realistic_rows() -> dict[str, list[str]]:
    return table_rows(page_lines(PASSIVITY), r"seed_\w+", skip=r" \|[^|]*")  # the second cell is words


@pytest.mark.slow
@pytest.mark.parametrize("name", list(realistic_rows()))
def test_passivity_realistic_table(name: str) -> None:
    """A 600-s row: growth, removed, tracking, tensions; then the same run with energy_guard = 0."""
    from pvfc.modeling.spec import load_spec
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    spec = load_spec("seed")
    (sc,) = load_scenarios(spec, default_scenario_path(spec, "seed")).select([name])
    runner = Runner(spec, RunOptions(backend="c", plant="c", record_every=10 ** 9))
    m = runner.run(sc).metrics
    growth, removed, tracking, tensions, guard_off = realistic_rows()[name]
    pairs = [(growth, m["energy_growth"]), (removed, m["energy_removed_total"]),
             (tracking, m["tracking_error_rms_last_revolution"])]
    pairs += list(zip(NUM.findall(tensions), [m["tension_min"], m["tension_max"]], strict=True))
    off = runner.run(sc.with_changes(parameters=(*sc.parameters, ("energy_guard", 0.0))))
    if guard_off == "diverges":
        assert not off.passed, f"{name}: the run without the guard passes"
    else:
        pairs.append((guard_off, off.metrics["energy_growth"]))
    bad = [f"{name}: {q} but the run gives {v:.6g}" for q, v in pairs
           if not (agrees(q, v) or abs(float(q)) < FLOOR and abs(v) < FLOOR)]
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------------------------------------- docs/c-api.md

C_API = "docs/c-api.md"


@pytest.mark.slow
def test_c_api_minimal_program(tmp_path: Path) -> None:
    """The minimal program, built as the page says against the committed generated/seed, prints the block."""
    import shutil

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    source = next(b.body for b in blocks(ROOT / C_API) if b.info == "c" and "int main(void)" in b.body)
    (tmp_path / "main.c").write_text(source + "\n")
    (tmp_path / "generated").symlink_to(ROOT / "generated")
    ((commands, quoted),) = checked_by(ROOT / C_API, "test_c_api_minimal_program")
    proc = subprocess.run(["bash", "-c", re.sub(r"\\\n\s*", " ", commands)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert compare(quoted.body, proc.stdout) == []


# ----------------------------------------------------------------------------------------------- docs/spec.md

SPEC = "docs/spec.md"


def _set(table: str, key: str, value: object):  # noqa: ANN202 - a change of the seed's TOML document
    def change(d: dict) -> None:
        d[table][key] = value
    return change


def _del(table: str, key: str):  # noqa: ANN202
    def change(d: dict) -> None:
        del d[table][key]
    return change


def _link(key: str, value: object):  # noqa: ANN202
    def change(d: dict) -> None:
        d["link"][0][key] = value
    return change


def _start_both(d: dict) -> None:
    d["start"]["q"] = [0.0, 1.0]


def _two_cables(d: dict) -> None:
    d["cable"] = d["cable"][:2]
    d["limits"] = {"T_min": 0.0, "T_max": 5.0}


def _cable1_link3(d: dict) -> None:
    d["cable"][0]["link"] = 3


def _point_mass(d: dict) -> None:
    d["link"][0].update(com=0.0, inertia=0.0)


def _ellipse_missing(d: dict) -> None:
    d["field"] = {"kind": "ellipse", "center": [0.8, 0.8], "radius_y": 0.4, "sigma": 0.3}


# the page's messages, in its order, and the variation of seed.toml each comes from
SPEC_ERRORS = [
    _set("controller", "gama", 1.0), _del("controller", "Ebar"), lambda d: d.update(name="My-Arm"),
    _link("com", 1.5), _point_mass, _cable1_link3, _two_cables,
    _set("limits", "T_min", -1.0), _set("limits", "T_max", [5, 5]), _set("limits", "T_max", 2e6),
    _set("field", "kind", "square"), _set("field", "speed", 2000.0), _ellipse_missing,
    _set("controller", "gamma_mode", "auto"), _set("controller", "energy_guard", 1), _start_both,
]


def test_spec_error_messages() -> None:
    """The page's list of messages, each from its variation of seed.toml."""
    import tomllib

    from pvfc.modeling.spec import SpecError, parse_spec

    (quoted,) = [b.body for _, b in checked_by(ROOT / SPEC, "test_spec_error_messages")]
    assert len(quoted.splitlines()) == len(SPEC_ERRORS)
    for line, change in zip(quoted.splitlines(), SPEC_ERRORS, strict=True):
        data = tomllib.loads((ROOT / "robots/seed.toml").read_text(encoding="utf-8"))
        change(data)
        with pytest.raises(SpecError) as err:
            parse_spec(data, "seed.toml")
        assert compare(line, str(err.value).splitlines()[0]) == [], (line, str(err.value))


@pytest.mark.slow
def test_spec_design_check_outputs() -> None:
    """The seed's design check, crane3's (an excerpt), method.md's figure of the seed's path energy."""
    from pvfc.modeling.spec import load_spec

    seed = design(load_spec("seed"))
    quoted = [b.body for _, b in checked_by(ROOT / SPEC, "test_spec_design_check_outputs")]
    assert compare(quoted[0], seed.text()) == []
    assert compare(quoted[1], design(load_spec(str(ROOT / "examples/suspended/crane3.toml"))).text()) == []
    check_phrases("docs/method.md", {"reaches 0.6257 J on the path": [seed.path_energy_max]})
    crane5 = design(tutorial_variant({"limits": {"T_min": 0.0, "T_max": 5.0}}, base="crane"))
    best_out = float(re.search(r"leaves the box by ([\d.]+) N", " ".join(crane5.errors)).group(1))
    crane = design(tutorial_variant({}, base="crane"))
    check_phrases(SPEC, {
        "plus the field's load stays 6.85 N inside the box": [crane.wrench_margin_min],
        "because three 5 N cables cannot hold 19.62 N": [5, 2 * 9.81],
        "(the best one leaves the box by 4.84 N;": [best_out],
    })


@pytest.mark.slow
def test_spec_ellipse_figures() -> None:
    """The ellipse example with the seed's other tables: its path energy, and pvfc verify's tensions."""
    import tomllib

    from pvfc.modeling.spec import parse_spec
    from pvfc.runtime.run import Runner, RunOptions
    from pvfc.runtime.scenario import load_scenarios

    block = next(b.body for b in blocks(ROOT / SPEC) if b.info == "toml" and 'kind = "ellipse"' in b.body)
    data = tomllib.loads((ROOT / "robots/seed.toml").read_text(encoding="utf-8"))
    data.update(tomllib.loads(block))
    spec = parse_spec(data, "seed.toml")
    sc = load_scenarios(spec, None).scenarios[0]
    m = Runner(spec, RunOptions(backend="c", plant="c", record_every=10 ** 9)).run(sc).metrics
    check_phrases(SPEC, {
        "(field energy at most 0.547 J on the path)": [design(spec).path_energy_max],
        "(tensions in [1.554, 3.506] N over 10 s)": [m["tension_min"], m["tension_max"], sc.duration],
    })
