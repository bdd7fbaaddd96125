"""The few Markdown pieces the reports and generated docs are made of."""

from __future__ import annotations

from typing import Iterable, Sequence


def table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """A Markdown table as lines: the header, the rule, one line per row (cells as str)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def image(caption: str, path: str) -> list[str]:
    """A figure under its own heading: ``### caption``, the image, a blank line."""
    return [f"### {caption}", "", f"![{caption}]({path})", ""]
