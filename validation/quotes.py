"""Quoted figures: one JSON file per source, rendered into marked blocks of the Markdown.

Every figure README.md, docs/*.md and analytic/DERIVATION.md quote is written
``<!-- q:SOURCE.KEY -->TEXT<!-- /q -->``, TEXT being exactly the ``text`` of figure KEY in
``validation/quotes/SOURCE.json``::

    {"source": "the shell command that regenerates this file",
     "machine": "...", "date": "YYYY-MM-DD", "load": 0.19,      (where there are times)
     "figures": {"KEY": {"value": 3.3e-07, "text": "3.3e-7", "check": "rel:0.05"}}}

``check`` says how a regenerated value is compared with ``value`` (:func:`agrees`):
``rel:X``, ``abs:X``, ``le:B`` (the quote is a bound; ``text`` shows it), ``ge:B``, ``eq``,
or ``timing`` (not regenerated; the file then says on which machine, when and at what load
it was measured). A value may be a list or a dict: the rule then holds for each number, and
strings in it must be equal. A block of a command's output (:func:`block`) has the numbers
it prints as its value; a rerun must print the same words around them (:func:`skeleton`).
A figure no Markdown file quotes says why in ``unquoted``.

A multi-line TEXT (a block of a command's output) starts on the line after its opening
marker and is indented like that marker's line.

Usage::

    python validation/quotes.py collect SOURCE... | all   # rerun the sources, write their JSON
    python validation/quotes.py render                    # rewrite every block from the JSON
    python validation/quotes.py check                     # exit 1 on any mismatch

Sources written by a benchmark script (``--save``) are collected by that script; the
others are defined in ``quote_sources.py``.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

ROOT = Path(__file__).resolve().parents[1]
QUOTES = ROOT / "validation" / "quotes"
RULES = ("rel", "abs", "le", "ge", "eq", "timing")

BLOCK = re.compile(r"<!-- q:(?P<source>[a-z0-9_]+)\.(?P<key>[A-Za-z0-9_]+) -->(?P<text>.*?)<!-- /q -->", re.S)
NUMBER = re.compile(r"(?<![A-Za-z_\d])[-+−]?\d+(?:\.\d+)?(?:[eE][-+−]?\d+)?")
"""A number as printed (not a digit inside a name such as ``c2`` or ``a1``)."""


def markdown_files() -> list[Path]:
    """The files that quote figures: README.md, docs/*.md and analytic/DERIVATION.md."""
    return [ROOT / "README.md", ROOT / "analytic" / "DERIVATION.md", *sorted((ROOT / "docs").glob("*.md"))]


# ---------------------------------------------------------------------------------------
# figures and their texts


def figure(value: Any, text: str, check: str, unquoted: str | None = None) -> dict:
    """One figure of a JSON file (``unquoted``: why no Markdown file quotes it)."""
    rule = check.split(":", 1)[0]
    if rule not in RULES:
        raise ValueError(f"unknown check {check!r}")
    out = {"value": value, "text": text, "check": check}
    if unquoted:
        out["unquoted"] = unquoted
    return out


def bound(value: float, limit: float) -> dict:
    """A round-off-level figure, quoted as the bound ``≤ limit`` it must keep."""
    if not value <= limit:
        raise ValueError(f"{value:g} is above its quoted bound {limit:g}")
    return figure(value, f"≤ {sci(limit, 1)}", f"le:{limit:g}")


def numbers(text: str) -> list[float]:
    """The numbers printed in ``text``, in order."""
    return [float(n.replace("−", "-")) for n in NUMBER.findall(text)]


def skeleton(text: str) -> str:
    """``text`` with every number replaced by '#': what must regenerate exactly."""
    return NUMBER.sub("#", text)


def block(lines: list[str] | str, check: str, fence: str = "```text", ignore: str | None = None) -> dict:
    """A fenced block of a command's output; its value is the numbers printed in it.

    Args:
        lines: the lines (or the text) as the command prints them.
        check: the rule for each number.
        fence: the opening fence.
        ignore: a regex of parts whose numbers are not compared (round times, say).
    """
    body = lines if isinstance(lines, str) else "\n".join(lines)
    text = f"\n{fence}\n{body}\n```\n"
    return figure(numbers(re.sub(ignore, "", body) if ignore else body), text, check)


def _signed(s: str, typographic: bool) -> str:
    return "−" + s[1:] if typographic and s.startswith("-") else s


def sig(x: float, digits: int, typographic: bool = True) -> str:
    """``x`` to ``digits`` significant digits, trailing zeros kept ('0.0420', '13.8',
    '8.3e-7'), a leading minus typographic ('−') unless told otherwise."""
    mantissa, _, exp = f"{x:#.{digits}g}".partition("e")
    return _signed(mantissa.rstrip(".") + (f"e{int(exp)}" if exp else ""), typographic)


def sci(x: float, digits: int = 2, typographic: bool = True) -> str:
    """``x`` in exponent form ('2.9e-3', '1e-11')."""
    mantissa, _, exp = f"{x:.{digits - 1}e}".partition("e")
    return _signed(f"{mantissa}e{int(exp)}", typographic)


def exact(x: float | int) -> str:
    """A constant of the code as Python writes it ('0.001', '1e-09', '50' for 50.0)."""
    return str(int(x)) if isinstance(x, float) and x.is_integer() and abs(x) < 1e15 else repr(x)


# ---------------------------------------------------------------------------------------
# the checks


def agrees(check: str, quoted: Any, new: Any) -> bool:
    """Whether the regenerated value ``new`` keeps the rule ``check`` against ``quoted``."""
    rule, _, arg = check.partition(":")
    if rule == "timing":
        return True
    if isinstance(quoted, dict):
        return isinstance(new, dict) and quoted.keys() == new.keys() and all(
            agrees(check, quoted[k], new[k]) for k in quoted)
    if isinstance(quoted, list):
        return isinstance(new, list) and len(quoted) == len(new) and all(
            agrees(check, q, n) for q, n in zip(quoted, new))
    if isinstance(quoted, (str, bool)) or quoted is None or isinstance(new, (str, bool)) or new is None:
        return type(quoted) is type(new) and quoted == new
    if not isinstance(new, (int, float)) or not math.isfinite(new):
        return False
    if rule == "eq":
        return quoted == new
    if rule == "rel":
        return abs(new - quoted) <= float(arg) * abs(quoted)
    if rule == "abs":
        return abs(new - quoted) <= float(arg)
    if rule == "le":
        return new <= float(arg)
    if rule == "ge":
        return new >= float(arg)
    raise ValueError(f"unknown check {check!r}")


def compare(source: str, regenerated: dict[str, dict]) -> list[str]:
    """What in ``source``'s JSON the regenerated figures do not bear out: a figure missing
    on either side, a value outside its rule, or an output whose text changed shape."""
    stored = load(source)["figures"]
    bad = [f"{source}.{k}: not in the JSON (collect it)" for k in regenerated.keys() - stored.keys()]
    bad += [f"{source}.{k}: no longer produced" for k in stored.keys() - regenerated.keys()]
    for key in sorted(stored.keys() & regenerated.keys()):
        old, new = stored[key], regenerated[key]
        if old["check"] != new["check"]:
            bad.append(f"{source}.{key}: check {old['check']!r} is now {new['check']!r}")
        elif not agrees(old["check"], old["value"], new["value"]):
            bad.append(f"{source}.{key}: quoted {old['value']!r}, regenerated {new['value']!r} ({old['check']})")
        elif old["check"] != "timing" and skeleton(old["text"]) != skeleton(new["text"]):
            bad.append(f"{source}.{key}: the text {old['text']!r} is now {new['text']!r}")
    return bad


# ---------------------------------------------------------------------------------------
# the JSON files


def path(source: str) -> Path:
    return QUOTES / f"{source}.json"


def load(source: str) -> dict:
    return json.loads(path(source).read_text(encoding="utf-8"))


def load_all() -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text(encoding="utf-8")) for p in sorted(QUOTES.glob("*.json"))}


def this_machine(with_load: bool = False) -> str:
    """The machine a figure was measured on: CPU, cores (and the load average), Python, MuJoCo."""
    import platform

    import mujoco

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    # Other work on the machine slows a benchmark; say how busy it was.
    busy = f", load average {load_average():.2f}" if with_load and hasattr(os, "getloadavg") else ""
    return f"{cpu}, {os.cpu_count()} cores{busy}, Python {platform.python_version()}, MuJoCo {mujoco.__version__}"


def load_average() -> float:
    """The 1-minute load average (0 where the system has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0


def write(source: str, command: str, figures: dict[str, dict], *, timed: bool = False, machine: str | None = None,
          date: str | None = None, load: float | None = None) -> Path:
    """Writes ``validation/quotes/<source>.json``.

    Args:
        timed: the figures include times (any ``timing`` check makes it so): the file then
            records the machine, the date and the load average, by default this machine's,
            today and now (a benchmark passes those of its start).
    """
    doc: dict[str, Any] = {"source": command}
    if timed or any(f["check"] == "timing" for f in figures.values()):
        doc.update(machine=machine or this_machine(), date=date or time.strftime("%Y-%m-%d"),
                   load=round(load_average() if load is None else load, 2))
    doc["figures"] = figures
    QUOTES.mkdir(parents=True, exist_ok=True)
    target = path(source)
    tmp = target.with_suffix(".json.tmp")
    tmp.write_text(_dumps(doc), encoding="utf-8")
    os.replace(tmp, target)
    return target


# ---------------------------------------------------------------------------------------
# the Markdown blocks


def _dumps(doc: dict) -> str:
    """The file's JSON with one figure a line, so that a changed figure is a one-line diff."""
    head = [f" {json.dumps(k)}: {json.dumps(v, ensure_ascii=False)}" for k, v in doc.items() if k != "figures"]
    figs = [f"  {json.dumps(k)}: {json.dumps(v, ensure_ascii=False)}" for k, v in doc["figures"].items()]
    return "{\n" + ",\n".join(head + [' "figures": {\n' + ",\n".join(figs) + "\n }"]) + "\n}\n"


class Quote(NamedTuple):
    """One block in a Markdown file: where, which figure, and TEXT as written (dedented)."""

    file: Path
    line: int
    source: str
    key: str
    text: str


def _indent(text: str, start: int) -> str:
    """The indentation of the line on which position ``start`` of ``text`` lies."""
    line = text[text.rfind("\n", 0, start) + 1:start]
    return line[:len(line) - len(line.lstrip(" "))]


def quotes_in(file: Path) -> list[Quote]:
    text = file.read_text(encoding="utf-8")
    out = []
    for m in BLOCK.finditer(text):
        indent = _indent(text, m.start())
        body = m["text"].replace("\n" + indent, "\n") if indent else m["text"]
        out.append(Quote(file, text.count("\n", 0, m.start()) + 1, m["source"], m["key"], body))
    return out


def _shown(file: Path) -> str:
    return str(file.relative_to(ROOT)) if file.is_relative_to(ROOT) else str(file)


def problems(files: list[Path] | None = None) -> list[str]:
    """Every block that differs from its JSON text or names no figure, and every figure
    quoted nowhere without saying why (empty when all is in order)."""
    data = load_all()
    quoted, bad = set(), []
    for q in (x for f in files or markdown_files() for x in quotes_in(f)):
        where = f"{_shown(q.file)}:{q.line}: q:{q.source}.{q.key}"
        fig = data.get(q.source, {}).get("figures", {}).get(q.key)
        if fig is None:
            bad.append(f"{where}: no such figure in validation/quotes/{q.source}.json")
        elif q.text != fig["text"]:
            bad.append(f"{where}: the text is {q.text!r}, the JSON's {fig['text']!r} (run quotes.py render)")
        quoted.add((q.source, q.key))
    for source, doc in data.items():
        for key, fig in doc["figures"].items():
            if (source, key) not in quoted and not fig.get("unquoted"):
                bad.append(f"validation/quotes/{source}.json: {key} is quoted nowhere (quote it or say why in 'unquoted')")
    return bad


def render(files: list[Path] | None = None) -> list[Path]:
    """Rewrites every block from its JSON text; returns the files that changed."""
    data = load_all()
    changed = []
    for file in files or markdown_files():
        text = file.read_text(encoding="utf-8")

        def sub(m: re.Match) -> str:
            fig = data.get(m["source"], {}).get("figures", {}).get(m["key"])
            if fig is None:
                return m[0]
            indent = _indent(text, m.start())
            body = fig["text"].replace("\n", "\n" + indent) if indent else fig["text"]
            return f"<!-- q:{m['source']}.{m['key']} -->{body}<!-- /q -->"

        new = BLOCK.sub(sub, text)
        if new != text:
            file.write_text(new, encoding="utf-8")
            changed.append(file)
    return changed


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["render"] and len(argv) == 1:
        for f in render():
            print(f"rendered {_shown(f)}")
        return 0
    if argv[:1] == ["check"] and len(argv) == 1:
        bad = problems()
        print("\n".join(bad) if bad else f"every quote matches validation/quotes/ ({len(load_all())} sources)")
        return 1 if bad else 0
    if argv[:1] == ["collect"] and len(argv) > 1:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import quote_sources

        names = list(quote_sources.SOURCES) if argv[1:] == ["all"] else argv[1:]
        unknown = [n for n in names if n not in quote_sources.SOURCES]
        if unknown:
            print(f"error: unknown source(s) {', '.join(unknown)}; known: {', '.join(quote_sources.SOURCES)}",
                  file=sys.stderr)
            return 2
        for name in names:
            print(f"wrote {_shown(quote_sources.collect(name))}")
        return 0
    print(__doc__.split("Usage::", 1)[1].split("Sources written", 1)[0].rstrip(), file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
