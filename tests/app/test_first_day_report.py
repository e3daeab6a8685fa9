"""Report clutter of a first day (issue 28): no rows of dashes, no empty figures, one colour per
algorithm, readable paths, unique LaTeX labels and no markdown in LaTeX."""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import pandas as pd  # noqa: E402,I001
import pytest

from grassland.app import algorithms
from grassland.app.cli import main
from grassland.app.report.names import ORDER, colour_index
from grassland.app.report.render import tex_label, tex_note
from grassland.app.report.tables import Table
from grassland.core.generator import generate
from grassland.core.instance import read_instance, write_instance
from tests.conftest import INSTANCES


@pytest.fixture(autouse=True)
def _registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


def _png_size(path: Path) -> tuple[int, int]:
    w, h = struct.unpack(">II", path.read_bytes()[16:24])
    return w, h


def test_one_colour_per_algorithm_name():
    assert [colour_index(a) for a in ORDER] == list(range(len(ORDER)))
    for name in ("my_algorithm", "mine", "exec-mysolver"):
        assert len(ORDER) <= colour_index(name) < 20
        assert colour_index(name) == colour_index(name)


def test_latex_notes_have_no_backticks_and_labels_name_the_campaign():
    assert tex_note("Run times: `tables/timings` of a_b.") == \
        r"Run times: \texttt{tables/timings} of a\_b."  # fmt: skip
    t = Table("summary", "x", pd.DataFrame())
    assert tex_label(t) == "tab:summary"
    assert tex_label(t, "small-n8") == "tab:small-n8:summary"
    assert tex_label(t, "my camp") == "tab:my-camp:summary"


def test_the_shipped_latex_tables_are_as_the_code_writes_them():
    root = INSTANCES.parent / "results"
    labels = []
    for tex in sorted(root.glob("*/tables/*.tex")):
        text = tex.read_text(encoding="utf-8")
        assert "`" not in text, tex
        labels += re.findall(r"\\label\{([^}]*)\}", text)
        assert f"\\label{{tab:{tex.parent.parent.name}:{tex.stem}}}" in text, tex
    assert labels and len(labels) == len(set(labels))


def test_a_greedy_only_campaign_draws_no_empty_convergence_figure(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    for seed in (1, 2):
        write_instance(generate(600, 5, seed, "field"), d / f"field-{seed}.json")
    out = tmp_path / "results"
    assert main(["compare", "--instances", str(d), "--algorithms", "greedy", "--runs", "1",
                 "--jobs", "1", "--out-dir", str(out), "--quiet"]) == 0  # fmt: skip
    figs = {p.name for p in (out / "field" / "figures").iterdir()}
    assert "convergence_generations.png" not in figs
    assert "convergence_evaluations.pdf" not in figs
    assert "performance_profile.png" in figs and "paths.png" in figs
    for tex in (out / "field" / "tables").glob("*.tex"):
        text = tex.read_text()
        assert f"\\label{{tab:field:{tex.stem}}}" in text and "`" not in text
    # its README shows and lists only the figures drawn, and every figure link resolves
    readme = (out / "field" / "README.md").read_text()
    linked = set(re.findall(r"\]\((figures/[^)\s]+)\)", readme))
    assert linked and all((out / "field" / t).is_file() for t in linked), linked
    assert "convergence_generations" not in readme and "figures/paths.png" in linked
    assert "convergence_generations" not in (out / "README_results.md").read_text()
    # its claims: none of them tested, each naming what did not run, numbered 1-5 as in the table
    claims = (out / "field" / "claims.md").read_text()
    rows = re.findall(r"^\| (\d) +\| [^|]+\| \*\*([^*]+)\*\* \(([^)]*)\)", claims, flags=re.M)
    assert [n for n, _, _ in rows] == ["1", "2", "3", "4", "5"]
    assert {v for _, v, _ in rows} == {"not tested"}
    assert rows[2][2] == "CHAPBILM, CHAILS did not run"
    assert rows[3][2] == "OR-Tools-DP did not run"
    assert re.findall(r"^## (\d)\. ", claims, flags=re.M) == ["1", "2", "3", "4", "5"]
    assert "Verdict: **mixed**" not in claims and "Verdict: **fails**" not in claims


def test_score_on_paper_instances_prints_no_rows_of_dashes(tmp_path):
    files = [sorted(INSTANCES.glob(f"paper-s{side}-n15-*.json"))[0]
             for side in (500, 600, 700, 800, 900, 1000)]  # fmt: skip
    sols = tmp_path / "sols"
    sols.mkdir()
    for f in files:
        inst = read_instance(f)
        res = algorithms.run("greedy", inst, seed=0)
        (sols / f"{inst.name}.json").write_text(json.dumps({
            "format": "grassland-solution/1", "instance": inst.name, "algorithm": "mine",
            "tour": inst.tour_to_ids(res.tour), "sigma": [int(s) for s in res.sigma]}))
    out = tmp_path / "scored"
    assert main(["score", "--instances", *map(str, files), "--solutions", str(sols),
                 "--out-dir", str(out), "--quiet"]) == 0  # fmt: skip
    for md in (out / "tables").glob("*.md"):
        rows = [x for x in md.read_text().splitlines() if re.match(r"\|\s*\S*\s*\|\s*paper", x)]
        dashes = [x for x in rows if set(x.split("|")[3:-1]) <= {" – ", "  ", " - ", ""}]
        assert not dashes, (md.name, dashes)
    # paths: 6 scenarios in 3 rows of 2 (not one column 3216 pixels high)
    w, h = _png_size(out / "figures" / "paths.png")
    assert h < 1.2 * w, (w, h)  # (it was 1157 x 3216)
