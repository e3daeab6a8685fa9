"""A campaign's README lists every table and figure the campaign writes (and nothing it does
not), and every relative link of the generated markdown resolves to a file."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from grassland.app import algorithms
from grassland.app.cli import main
from tests.conftest import INSTANCES

LINK = re.compile(r"\]\(([^)\s]+)\)")


def _written(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for sub in ("tables", "figures")
            for p in (folder / sub).glob("*") if p.is_file()}  # fmt: skip


def _relative_links(text: str) -> set[str]:
    return {t for t in LINK.findall(text) if not re.match(r"[a-z][a-z0-9+.-]*:|/|#", t)}


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    files = sorted(INSTANCES.glob("small-s700-n5-*.json"))[:2]
    argv = ["compare", "--instances", *map(str, files), "--runs", "2", "--jobs", "1",
            "--algorithms", "coop-dp,greedy", "--name", "mini", "--out-dir", str(out),
            "--quiet"]  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))
        assert main(argv) == 0
    return out


def test_the_campaign_readme_lists_every_file_written(results: Path) -> None:
    camp = results / "mini"
    text = (camp / "README.md").read_text(encoding="utf-8")
    written = _written(camp)
    linked = {t for t in _relative_links(text) if t.startswith(("tables/", "figures/"))}
    assert {"figures/ecdf_seconds.pdf", "figures/gap_boxplots.png", "tables/timings.tex",
            "figures/fixed_budget.pdf", "tables/gaps.csv"} <= written  # fmt: skip
    assert written == linked - {"tables/"}, (written ^ linked)
    assert "| `figures/ecdf_seconds` | Fixed-target ECDF against seconds (*timing*)" in text
    assert "| `tables/timings` |" in text and "(*timing*)" in text


def test_every_relative_link_resolves(results: Path) -> None:
    for md in (results / "mini" / "README.md", results / "README_results.md"):
        text = md.read_text(encoding="utf-8")
        targets = _relative_links(text)
        assert targets, md
        missing = [t for t in targets if not (md.parent / t).exists()]
        assert not missing, (md.name, missing)
