"""The spatial figures README.md and docs/spatial.md quote: every block equals its JSON
text, and the figures of ``validate --model spatial`` regenerate within their checks (the
team's quotes convention; ``validation/collect_spatial.py`` writes the JSON)."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest
from quote_checks import passes

ROOT = Path(__file__).resolve().parents[1]
QUOTES = ROOT / "validation" / "quotes"
BLOCK = re.compile(r"<!-- q:([A-Za-z0-9_]+)\.(\S+?) -->(.*?)<!-- /q -->", re.S)
DOCS = ("README.md", "docs/spatial.md")
SOURCES = ("validate_spatial", "crosscheck", "bench_baseline")


def _load_collector():
    spec = importlib.util.spec_from_file_location("collect_spatial", ROOT / "validation" / "collect_spatial.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _figures(source: str) -> dict:
    return json.loads((QUOTES / f"{source}.json").read_text())["figures"]


@pytest.mark.parametrize("doc", DOCS)
def test_every_spatial_block_equals_its_json_text(doc):
    text = (ROOT / doc).read_text(encoding="utf-8")
    blocks = [b for b in BLOCK.findall(text) if b[0] in SOURCES]
    assert blocks or doc == "README.md"
    for source, key, shown in blocks:
        fig = _figures(source)
        assert key in fig, f"{doc}: {source}.{key} is not in validation/quotes/{source}.json"
        assert shown == fig[key]["text"], f"{doc}: {source}.{key} shows {shown!r}, the JSON {fig[key]['text']!r}"


def test_validate_spatial_figures_regenerate(spatial_validate):
    regenerated = _load_collector().collect(spatial_validate[1])
    quoted = _figures("validate_spatial")
    assert set(regenerated) == set(quoted)
    for key, fig in quoted.items():
        assert passes(fig["check"], fig["value"], regenerated[key]["value"]), (key, fig, regenerated[key]["value"])
        if fig["check"].startswith("le:"):
            assert regenerated[key]["text"] == fig["text"]  # a bound is quoted as the bound


def test_timings_carry_machine_date_and_load():
    doc = json.loads((QUOTES / "bench_baseline.json").read_text())
    assert doc["machine"] and re.fullmatch(r"\d{4}-\d\d-\d\d", doc["date"]) and doc["load"] is not None
    assert all(f["check"] in ("timing", "eq") for f in doc["figures"].values())
