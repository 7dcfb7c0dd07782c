"""Which parts of a documentation page quote an output or a measured figure, and the marker each one carries.

The rule (docs/index.md#quoted-outputs-and-figures states it for writers):

- a fenced block **shows output** unless its info string names a source language (`SOURCE_LANGUAGES`:
  commands, TOML, C, Python are source and need no marker);
- a table or a prose paragraph **states a figure** when, outside inline code, math and HTML comments, it holds
  a number written the way measurements are (`figures`): a negative power of ten other than a round one
  (`2.6e-5`, not the tolerance `1e-9`), a timing (`0.26 us`, `~70 us`, `takes about 3 s`, `runs in 0.4 s`),
  a count of instructions, bytes or KB, a ratio (`240x`), or a number of three or more significant digits
  directly followed by a physical unit (`0.602 N`, `2.36 s`; not an interval `[2.57, 7.03] N`);
- each such block, table or paragraph needs, on the line before it (blank lines between allowed), an HTML
  comment: `<!-- checked: test_module.py::test_name -->` (the test that runs the command and compares; more
  than one separated by commas) or `<!-- illustrative: why -->` (machine timings, an abbreviated excerpt,
  a run too long for the tests). Both are invisible when rendered.

Inputs that look like measurements (a constant, a spec's own value) are listed in `NOT_FIGURES`, with why,
instead of being skipped silently.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})(?P<info>[^\n`]*)$")
MARKER = re.compile(r"^\s*<!--\s*(?P<kind>checked|illustrative):\s*(?P<what>.*?)\s*-->\s*$")
COMMENT = re.compile(r"<!--.*?-->", re.S)
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1")
MATH = re.compile(r"\$\$.*?\$\$|\$[^$]+\$", re.S)
LINK_TARGET = re.compile(r"\]\([^)]*\)")

SOURCE_LANGUAGES = {"sh", "bash", "shell", "toml", "c", "python", "py", "json", "xml", "cmake", "make"}

NUMBER = r"(?<![\w.])~?\d[\d,]*(?:\.\d+)?"
UNIT = r"(?:N m|N\.m|N|mJ|J|mm|m|rad|s|W|Hz|kHz)"
FIGURE_PATTERNS = [
    re.compile(r"(?<![\w.])(?!1e)\d+(?:\.\d+)?e-\d+\b"),                              # 2.6e-5, not 1e-9
    re.compile(NUMBER + r"\s*(?:ns|us|µs|ms)\b"),                                    # timings
    re.compile(r"\b(?:takes?|took|taking|runs? in|about|~)\s+(?:about\s+)?~?\d[\d.]*\s*(?:s|min|minutes)\b"),
    re.compile(NUMBER + r"\s*(?:instructions|bytes|B|KB|KiB|MB)\b"),                 # sizes, counts
    re.compile(r"(?<![\w.])~?\d[\d.]*x(?=[\s),.;:]|$)"),                              # ratios: 240x
]
# a number with a physical unit: a figure when it has three or more significant digits (0.602 N, 2.36 s)
WITH_UNIT = re.compile(r"(?<![\w.])(?P<num>\d[\d,]*(?:\.\d+)?)\s*" + UNIT + r"(?![\w/^²])")


# Strings the patterns take for figures that are not measured, with why.
NOT_FIGURES: dict[str, str] = {
    "9.81 m": "standard gravity, an input",
    "58 MB": "the streaming tail's size, 1,200,001 samples x 6 doubles: arithmetic on constants",
    "1e-6, 1e-3, 5e-3, 1e-2": "the seed's tolerances: rules times its Ebar and radius",
    "19.62 N": "the crane's weight, 2 kg x 9.81: an input",
}


@dataclass(frozen=True)
class Item:
    """A fenced output block, a table or a paragraph that states a figure, with its marker."""

    page: str
    line: int          # 1-based line of the block's first line
    kind: str          # "output block", "table", "paragraph"
    text: str
    markers: tuple[tuple[str, str], ...]  # (checked|illustrative, what), those on the lines above

    def where(self) -> str:
        return f"{self.page}:{self.line}"


def strip_non_prose(text: str) -> str:
    """Text without inline code, math, link targets and HTML comments: what a reader reads as figures."""
    for pattern in (COMMENT, INLINE_CODE, MATH, LINK_TARGET):
        text = pattern.sub(" ", text)
    return text


def figures(text: str) -> list[str]:
    """The measured-looking numbers of a table or paragraph, those of NOT_FIGURES left out."""
    text = re.sub(r"\s+", " ", strip_non_prose(text))
    for known in NOT_FIGURES:
        text = text.replace(known, " ")
    found: list[str] = []
    for pattern in FIGURE_PATTERNS:
        found += [m.group(0).strip() for m in pattern.finditer(text)]
    found += [m.group(0) for m in WITH_UNIT.finditer(text) if significant_digits(m.group("num")) >= 3]
    return found


def significant_digits(number: str) -> int:
    """'0.0715' -> 3, '12.8' -> 3, '10.0' -> 3, '1000' -> 1 (trailing zeros of an integer do not count)."""
    digits = number.replace(",", "")
    if "." not in digits:
        digits = digits.rstrip("0") or "0"
    return len(digits.replace(".", "").lstrip("0"))


def _markers_before(lines: list[str], index: int) -> tuple[tuple[str, str], ...]:
    """The markers on the lines just above lines[index] (blank lines between allowed; several may stack, e.g.
    a checked one for a paragraph's figures and an illustrative one for its timing)."""
    found: list[tuple[str, str]] = []
    j = index - 1
    while j >= 0:
        if not lines[j].strip():
            j -= 1
            continue
        m = MARKER.match(lines[j])
        if not m:
            break
        found.insert(0, (m.group("kind"), m.group("what")))
        j -= 1
    return tuple(found)


def items(page: str, text: str) -> list[Item]:
    """Every output block, and every table and paragraph with a figure, of one page."""
    lines = text.splitlines()
    out: list[Item] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        m = FENCE.match(line)
        if m:
            fence, info = m.group("fence"), m.group("info").strip()
            j = i + 1
            while j < len(lines):
                close = FENCE.match(lines[j])
                if close and close.group("fence")[0] == fence[0] and len(close.group("fence")) >= len(fence) \
                        and not close.group("info").strip():
                    break
                j += 1
            if info.split()[:1] == [] or info.split()[0].lower() not in SOURCE_LANGUAGES:
                out.append(Item(page, i + 1, "output block", "\n".join(lines[i + 1:j]), _markers_before(lines, i)))
            i = j + 1
            continue
        if not line.strip() or MARKER.match(line) or line.lstrip().startswith("#") and not line.startswith("|"):
            i += 1
            continue
        is_table = line.lstrip().startswith("|")
        j = i
        while j < len(lines) and lines[j].strip() and not FENCE.match(lines[j]) \
                and lines[j].lstrip().startswith("|") == is_table and not MARKER.match(lines[j]) \
                and not (not is_table and re.match(r"^ {0,3}#{1,6}\s", lines[j])):
            j += 1
        block = "\n".join(lines[i:j])
        if figures(block):
            out.append(Item(page, i + 1, "table" if is_table else "paragraph", block, _markers_before(lines, i)))
        i = max(j, i + 1)
    return out


def problems(page: str, text: str, known_tests: set[str]) -> list[str]:
    """What is unmarked, or marked with a test that does not exist; one message per item."""
    msgs = []
    for item in items(page, text):
        if not item.markers:
            what = ", ".join(figures(item.text)[:4]) if item.kind != "output block" else "command output"
            msgs.append(f"{item.where()}: {item.kind} ({what}) has no <!-- checked: ... --> or "
                        f"<!-- illustrative: ... --> marker on the line before it")
        for kind, what in item.markers:
            if not what:
                msgs.append(f"{item.where()}: {kind} marker without a test name or a reason")
            elif kind == "checked":
                for name in (w.strip() for w in what.split(",")):
                    if name not in known_tests:
                        msgs.append(f"{item.where()}: marker names {name!r}, which is not a test in tests/")
    return msgs


def known_tests(tests_dir: Path) -> set[str]:
    """'module.py::test_name' for every top-level test function in tests/."""
    names: set[str] = set()
    for path in tests_dir.glob("test_*.py"):
        for m in re.finditer(r"^def (test_\w+)", path.read_text(encoding="utf-8"), re.M):
            names.add(f"{path.name}::{m.group(1)}")
    return names
