"""The documentation stays true to the repository: links resolve, TOML examples parse, the tutorial robot
passes its design check, math renders, and no page points outside the repository.

Checks docs/*.md and README.md. Links are Markdown links and images outside code; a link's #anchor must
match a heading of its target file under GitHub's slug rules.
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = DOCS + [ROOT / "README.md"]
TUTORIAL_SPEC = ROOT / "examples" / "tutorial" / "my_arm.toml"

FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})(?P<info>[^\n`]*)$")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?(?P<target>[^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1")
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(?P<text>.*?)\s*#*\s*$")
EXTERNAL = ("http://", "https://", "mailto:", "ftp://")


def split_fences(text: str) -> tuple[list[str], list[tuple[str, str]]]:
    """(prose lines with fenced blocks blanked out, [(info string, block text)])."""
    prose: list[str] = []
    blocks: list[tuple[str, str]] = []
    fence: str | None = None
    info: str = ""
    body: list[str] = []
    for line in text.splitlines():
        m = FENCE.match(line)
        if fence is None:
            if m:
                fence, info, body = m.group("fence"), m.group("info").strip(), []
                prose.append("")
            else:
                prose.append(line)
        else:
            if m and m.group("fence")[0] == fence[0] and len(m.group("fence")) >= len(fence) \
                    and not m.group("info").strip():
                blocks.append((info, "\n".join(body)))
                fence = None
            else:
                body.append(line)
            prose.append("")
    assert fence is None, "unclosed code fence"
    return prose, blocks


def github_slug(heading: str) -> str:
    """GitHub's anchor for a heading: the rendered text, lowercased, punctuation dropped, spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)   # links and images: their text
    parts = text.split("`")  # HTML tags are markup outside code spans, text inside them
    text = "".join(part if i % 2 else re.sub(r"<[^>]+>", "", part) for i, part in enumerate(parts))
    text = text.replace("*", "")
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    prose, _ = split_fences(path.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out: set[str] = set()
    for line in prose:
        m = HEADING.match(line)
        if not m:
            continue
        slug = github_slug(m.group("text"))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def links(path: Path) -> list[str]:
    prose, _ = split_fences(path.read_text(encoding="utf-8"))
    out: list[str] = []
    for line in prose:
        line = INLINE_CODE.sub("", line)
        out += [m.group("target") for m in LINK.finditer(line)]
    return out


def toml_blocks(path: Path) -> list[str]:
    _, blocks = split_fences(path.read_text(encoding="utf-8"))
    return [body for info, body in blocks if info.split()[:1] == ["toml"]]


def test_there_are_docs():
    names = {p.name for p in DOCS}
    for page in ("index.md", "method.md", "spec.md", "c-api.md", "fmu.md", "verify.md", "tutorial.md",
                 "python-api.md", "passivity.md", "scenarios.md"):
        assert page in names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page: Path):
    problems = []
    for target in links(page):
        if target.startswith(EXTERNAL):
            continue
        file_part, _, anchor = target.partition("#")
        dest = page if not file_part else (page.parent / unquote(file_part)).resolve()
        if not dest.exists():
            problems.append(f"{target}: no such file {dest}")
            continue
        if ROOT not in dest.parents and dest != ROOT:
            problems.append(f"{target}: outside the repository")
            continue
        if anchor:
            if dest.is_dir() or dest.suffix != ".md":
                problems.append(f"{target}: an anchor into a file that is not Markdown")
            elif anchor not in anchors(dest):
                problems.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not problems, "\n".join(problems)


def test_links_are_found():
    """The link pattern itself works: the index links to every other page."""
    targets = {t.partition("#")[0] for t in links(ROOT / "docs" / "index.md")}
    assert {p.name for p in DOCS} - {"index.md"} <= targets


def test_github_slugs():
    assert github_slug("Outputs: `<robot>_output`") == "outputs-robot_output"
    assert github_slug("`summary.json`") == "summaryjson"
    assert github_slug("Where pvfc differs from the paper") == "where-pvfc-differs-from-the-paper"
    assert github_slug("1. Energy books (`flywheel_update` = 1)") == "1-energy-books-flywheel_update--1"
    assert github_slug("A <em>b</em> `<c>`") == "a-b-c"


@pytest.mark.parametrize("page", DOCS, ids=lambda p: p.name)
def test_toml_examples_parse(page: Path):
    for block in toml_blocks(page):
        tomllib.loads(block)


def test_toml_examples_exist():
    assert sum(len(toml_blocks(p)) for p in DOCS) >= 5


@pytest.mark.parametrize("page", DOCS, ids=lambda p: p.name)
def test_no_references_outside_the_repository(page: Path):
    text = page.read_text(encoding="utf-8")
    assert "shared folder" not in text.lower(), f"{page.name} mentions a shared folder users do not have"
    # every Markdown file a page names, linked or not, is one of the repository's or one pvfc writes
    ours = {p.name for p in ROOT.rglob("*.md") if ".venv" not in p.parts and "build" not in p.parts}
    ours |= {"report.md"}  # pvfc verify's report
    named = set(re.findall(r"[\w.-]+\.md\b", text))
    assert named <= ours, f"{page.name} names files the repository does not hold: {sorted(named - ours)}"
    issues = re.findall(r"(?<![\w&/])#\d+\b", text)
    assert not issues, f"{page.name}: issue references {issues}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_math_blocks_are_balanced(page: Path):
    prose, _ = split_fences(page.read_text(encoding="utf-8"))
    text = INLINE_CODE.sub("", "\n".join(prose))
    assert text.count("$$") % 2 == 0, f"{page.name}: unbalanced $$"
    inline = re.sub(r"\$\$.*?\$\$", "", text, flags=re.S).replace(r"\$", "")
    for n, line in enumerate(inline.splitlines(), 1):
        assert line.count("$") % 2 == 0, f"{page.name}: unbalanced $ in line {n} of the prose: {line.strip()}"


def test_tutorial_robot_passes_its_design_check():
    from pvfc.modeling.checks import design_report
    from pvfc.modeling.spec import load_spec

    spec = load_spec(TUTORIAL_SPEC)
    assert (spec.nq, spec.nt, spec.nf) == (2, 4, 2)
    report = design_report(spec)
    assert report.errors == []
    assert report.closure_min > 0 and report.margin_min > 0


def test_tutorial_scenarios_parse():
    from pvfc.modeling.spec import load_spec
    from pvfc.runtime.scenario import default_scenario_path, load_scenarios

    spec = load_spec(TUTORIAL_SPEC)
    path = default_scenario_path(spec, str(TUTORIAL_SPEC))
    assert path is not None and path.name == "my_arm_scenarios.toml"
    names = load_scenarios(spec, path).names()
    assert "my_arm_gamma1" in names
