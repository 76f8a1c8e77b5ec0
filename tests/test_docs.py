"""The docs stay reference docs: README.md and docs/ (outside docs/results/, which
`quadcbf snapshot` writes) carry no clock stamps, issue or item numbers or commit hashes,
stay within their line budgets, keep prose paragraphs short, and link only to files and
headings that exist. Measured numbers belong in docs/results/; the prose links there.

`problems(root)` is the whole check, so it can be run on any checkout:
`python -c "from tests.test_docs import problems; print(*problems('.'), sep='\\n')"`."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README_MAX_LINES = 120
DOCS_MAX_LINES = 1500  # every docs/**/*.md outside docs/results/, together
PARAGRAPH_MAX_WORDS = 250  # one prose paragraph; lists and tables are structure
RESULTS = Path("docs") / "results"

CLOCK = re.compile(r"\b\d{1,2}:\d{2}(:\d{2})?\s*UTC\b")
DATE = re.compile(r"\b(19|20)\d\d-[01]\d-[0-3]\d\b")  # a diary's day
NUMBERED = re.compile(r"\b(issue|item)s?\s+(no\.\s*|#)?\d+", re.IGNORECASE)
# 7–40 hex digits standing alone, with a digit and a letter among them: a commit hash
HEXLIKE = re.compile(r"(?<![\w.#/-])[0-9a-f]{7,40}(?![\w/-])")
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")


def doc_files(root: Path) -> list[Path]:
    """README.md and docs/**/*.md outside docs/results/, relative to root."""
    root = Path(root)
    docs = sorted(p.relative_to(root) for p in (root / "docs").rglob("*.md"))
    return [Path("README.md")] + [p for p in docs if RESULTS not in p.parents]


def _prose(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    out, fenced = [], False
    for i, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((i, line))
    return out


def _looks_like_hash(token: str) -> bool:
    return any(c.isdigit() for c in token) and any(c in "abcdef" for c in token)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: markup and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"`([^`]*)`", r"\1", heading)
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = re.sub(r"[*_]{1,2}([^*_]+)[*_]{1,2}", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(text: str) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in _prose(text):
        m = HEADING.match(line)
        if m:
            s = slug(m.group(2))
            n = seen.get(s, 0)
            seen[s] = n + 1
            out.add(s if n == 0 else f"{s}-{n}")
    return out


def dead_links(root: Path, rel: Path, text: str) -> list[str]:
    out = []
    for i, line in _prose(text):
        line = re.sub(r"`[^`]*`", "", line)  # code spans are not links
        for m in LINK.finditer(line):
            target = m.group(1) or m.group(2)
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):
                continue  # http:, https:, mailto:
            path, _, anchor = target.partition("#")
            dest = (root / rel.parent / path).resolve() if path else (root / rel).resolve()
            if not dest.exists():
                out.append(f"{rel}:{i}: dead link {target}")
            elif anchor and dest.is_file() and dest.suffix == ".md" \
                    and anchor not in anchors(dest.read_text()):
                out.append(f"{rel}:{i}: no heading #{anchor} in {path or rel.name}")
    return out


def long_paragraphs(rel: Path, text: str) -> list[str]:
    out, para, start = [], [], 0
    for i, line in _prose(text) + [(0, "")]:
        s = line.strip()
        structure = not s or s.startswith(("|", "#", "-", "*", ">", "<")) or re.match(r"\d+\.", s)
        if structure:
            words = sum(len(p.split()) for p in para)
            if words > PARAGRAPH_MAX_WORDS:
                out.append(f"{rel}:{start}: a paragraph of {words} words (at most "
                           f"{PARAGRAPH_MAX_WORDS}): split it into lists, tables or sections")
            para = []
        if s and not structure:
            if not para:
                start = i
            para.append(s)
    return out


def problems(root=ROOT) -> list[str]:
    """Everything wrong with root's README.md and docs/, one line each."""
    root = Path(root)
    out, docs_lines = [], 0
    for rel in doc_files(root):
        if not (root / rel).exists():
            out.append(f"{rel}: missing")
            continue
        text = (root / rel).read_text()
        n = len(text.splitlines())
        if rel == Path("README.md"):
            if n > README_MAX_LINES:
                out.append(f"README.md: {n} lines (at most {README_MAX_LINES})")
        else:
            docs_lines += n
        for i, line in enumerate(text.splitlines(), 1):
            for m in CLOCK.finditer(line):
                out.append(f"{rel}:{i}: clock stamp {m.group(0)!r}")
            for m in DATE.finditer(line):
                out.append(f"{rel}:{i}: date stamp {m.group(0)!r}")
            for m in NUMBERED.finditer(line):
                out.append(f"{rel}:{i}: issue or item number {m.group(0)!r}")
            for m in HEXLIKE.finditer(line):
                if _looks_like_hash(m.group(0)):
                    out.append(f"{rel}:{i}: commit hash {m.group(0)!r}")
        out += dead_links(root, rel, text)
        out += long_paragraphs(rel, text)
    if docs_lines > DOCS_MAX_LINES:
        out.append(f"docs/ outside docs/results/: {docs_lines} lines (at most {DOCS_MAX_LINES})")
    return out


def test_docs_are_reference_docs():
    found = problems(ROOT)
    assert not found, "\n".join(found)


def test_the_check_can_fail(tmp_path):
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "README.md").write_text("# x\n" + "line\n" * README_MAX_LINES
                                        + "[gone](docs/nowhere.md)\n")
    (tmp_path / "docs" / "a.md").write_text(
        "# A\n\nRe-run at 16:05 UTC on 2026-12-16, as issue 10 asked (item 12), on 7540dad.\n"
        "[b](b.md#no-such-heading) [a](#a)\n\n" + "word " * (PARAGRAPH_MAX_WORDS + 1) + "\n"
        + "x\n" * DOCS_MAX_LINES)
    (tmp_path / "docs" / "b.md").write_text("# B\n")
    # docs/results/ is the snapshot's: stamps and hashes are its provenance
    (tmp_path / "docs" / "results" / "README.md").write_text("16:05 UTC 2026-12-16 7540dad\n")
    found = "\n".join(problems(tmp_path))
    for expected in ("README.md: 122 lines", "dead link docs/nowhere.md", "'16:05 UTC'",
                     "'issue 10'", "'item 12'", "'2026-12-16'", "'7540dad'", "no heading #no-such-heading",
                     "a paragraph of", "docs/ outside docs/results/"):
        assert expected in found, (expected, found)
    assert "docs/results" not in found.replace("docs/ outside docs/results/", "")
    assert "docs/a.md:4: dead link #a" not in found  # a heading of its own file


def test_hash_rule_spares_numbers_and_words():
    line = "0.0856 m, 1e-12, 58 320 B, decade, SHA-256, 64 KiB, 0x20000000, 1234567"
    assert not [m.group(0) for m in HEXLIKE.finditer(line) if _looks_like_hash(m.group(0))]
    assert [m.group(0) for m in HEXLIKE.finditer("build of f8579cb: 4f62bed")] == [
        "f8579cb", "4f62bed"]
