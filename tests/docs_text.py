"""Reading README.md and docs/*.md for the tests that check what they say of the code (not a
test module). The figures they quote are validation/quotes.py's, checked by tests/test_quotes.py."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def read(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def section(text: str, heading: str) -> str:
    """The body of the Markdown section whose heading line starts with ``heading``, up to
    the next heading of the same or a higher level."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith(heading):
            level = len(line) - len(line.lstrip("#"))
            body, fenced = [], False
            for nxt in lines[i + 1:]:
                fenced ^= nxt.startswith("```")
                m = None if fenced else re.match(r"^(#+) ", nxt)
                if m and len(m.group(1)) <= level:
                    break
                body.append(nxt)
            return "\n".join(body)
    raise AssertionError(f"no section {heading!r}")


def table_rows(text: str) -> list[list[str]]:
    """The cells of every Markdown table row in ``text`` (header and rule rows dropped)."""
    rows = []
    for line in text.splitlines():
        if line.startswith("|") and not re.match(r"^\|[-| ]+\|$", line):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows[1:] if rows else rows


def between(text: str, begin: str, end: str) -> str:
    """The text strictly between the lines ``begin`` and ``end``."""
    start = text.index(begin) + len(begin)
    return text[start:text.index(end, start)].strip("\n")
