"""The few Markdown pieces the reports and generated docs are made of."""

from __future__ import annotations

from typing import Iterable, Sequence


def table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """A Markdown table as lines: the header, the rule, one line per row (cells as str)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def image(caption: str, *paths: str, alt: Sequence[str] | None = None) -> list[str]:
    """A figure under its own heading: ``### caption``, the images (one a line), a blank line.

    Args:
        caption: the heading.
        paths: the image files, in order.
        alt: each image's alt text (one per path); None: the caption for each.
    """
    alt = [caption] * len(paths) if alt is None else alt
    return [f"### {caption}", ""] + [f"![{a}]({p})" for a, p in zip(alt, paths, strict=True)] + [""]
