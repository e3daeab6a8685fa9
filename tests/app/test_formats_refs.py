"""Published formats and references: JSON Schemas, .solu records, reference plans."""

from __future__ import annotations

import json
import shutil

import pytest

from grassland.app import solu
from grassland.app.cli import main
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.generator import FAMILY_SETS
from grassland.core.instance import read_instance
from grassland.core.solution import read_plan
from tests.conftest import INSTANCES, ROOT

jsonschema = pytest.importorskip("jsonschema")
SCHEMAS = ROOT / "schemas"
EXACT = ROOT / "results" / "exact"
SHIPPED = sorted(INSTANCES.glob("*.json"))
#: 240 files of the paper generator's sets (paper, small, large) and the family sets (issue 14).
N_SHIPPED = 240 + sum(len(sides) * len(seeds) for blocks in FAMILY_SETS.values()
                      for _, sides, seeds in blocks)  # fmt: skip


def _validator(name: str):
    schema = json.loads((SCHEMAS / f"{name}.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_every_shipped_instance_validates_against_the_schema():
    v = _validator("instance")
    assert len(SHIPPED) == N_SHIPPED
    for path in SHIPPED:
        errors = list(v.iter_errors(json.loads(path.read_text())))
        assert not errors, f"{path.name}: {errors[0].message}"


def test_every_shipped_solution_validates_against_the_schema():
    v = _validator("solution")
    files = sorted((EXACT / "solutions").glob("*.json"))
    assert len(files) == N_SHIPPED
    for path in files:
        errors = list(v.iter_errors(json.loads(path.read_text())))
        assert not errors, f"{path.name}: {errors[0].message}"


@pytest.mark.parametrize(
    "change",
    [
        {"battery_capacity": 0},
        {"format": "grassland-instance/2"},
        {"areas": []},
        {"typo": 1},
        {"areas": [{"id": 1, "x": 0, "y": 0, "degradation": 0.5, "capacity": 0}]},
        {"uav": {"rotors": 2.5}},
    ],
)
def test_the_instance_schema_rejects_what_the_loader_rejects(tmp_path, change):
    data = json.loads(SHIPPED[0].read_text())
    data.update(change)
    assert list(_validator("instance").iter_errors(data))
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError):
        read_instance(path)


def test_the_solu_grammar():
    text = "# comment\n=opt= a 31\n\n=best= b 40\n=bestdual= b 42.5\n=inf= c\n=best= d 7\n"
    recs = solu.parse_solu(text)
    assert recs["a"] == solu.SoluRecord("a", "optimal", 31, 31.0)
    assert recs["b"] == solu.SoluRecord("b", "feasible", 40, 42.5)
    assert recs["c"].status == "infeasible" and recs["d"].bound is None
    for bad, msg in (("=opt= a", "takes 2"), ("=top= a 1", "unknown record"),
                     ("=opt= a x", "not a number"), ("=opt= a 3.5", "integer"),
                     ("=opt= a 3\n=opt= a 3", "second"), ("=opt= a 3\n=inf= a", "no other"),
                     ("=best= a 9\n=bestdual= a 8", "exceeds")):  # fmt: skip
        with pytest.raises(InputError, match=msg):
            solu.parse_solu(bad)


def test_every_shipped_instance_has_a_record_and_its_plan_rescores():
    assert solu.check_references(EXACT, INSTANCES) == []
    recs = solu.read_solu_dir(EXACT)
    assert {p.stem for p in SHIPPED} <= set(recs)
    for path in SHIPPED[::17]:  # a spread of instances, re-scored here once more
        inst = read_instance(path)
        tour, sigma = read_plan(inst, EXACT / "solutions" / path.name)
        ev = evaluate(inst, tour, sigma)
        assert ev.feasible and ev.restored == recs[inst.name].value


def test_the_shipped_references_are_what_the_writer_writes(tmp_path):
    """Byte for byte: the committed .solu files and plans come from the CSV rows."""
    copy = tmp_path / "exact"
    copy.mkdir()
    for p in EXACT.glob("*.csv"):
        shutil.copy(p, copy / p.name)
    solu.write_references(copy, INSTANCES)
    for p in sorted(copy.glob("*.solu")) + sorted((copy / "solutions").glob("*.json")):
        rel = p.relative_to(copy)
        assert p.read_bytes() == (EXACT / rel).read_bytes(), rel


def test_the_checker_finds_a_missing_record_and_a_wrong_plan(tmp_path, capsys):
    copy = tmp_path / "exact"
    shutil.copytree(EXACT, copy)
    name = "small-s500-n5-i1"
    lines = (copy / "n5.solu").read_text().splitlines()
    (copy / "n5.solu").write_text("\n".join(ln for ln in lines if name not in ln) + "\n")
    sol = json.loads((copy / "solutions" / "small-s500-n8-i1.json").read_text())
    sol["sigma"][0] -= 1
    (copy / "solutions" / "small-s500-n8-i1.json").write_text(json.dumps(sol))
    problems = solu.check_references(copy, INSTANCES)
    assert any(p.startswith(f"{name}: no .solu record") for p in problems)
    assert any("small-s500-n8-i1: the reference plan restores" in p for p in problems)
    assert main(["references", "--exact-dir", str(copy), "--instances-dir", str(INSTANCES)]) == 1
    assert "problem(s)" in capsys.readouterr().err


def test_licence_and_citation():
    yaml = pytest.importorskip("yaml")
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert 'license = { text = "MIT" }' in (ROOT / "pyproject.toml").read_text()
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert paper["title"] == (
        "Energy-Sensitive Trajectory Design and Restoration Areas Allocation for UAV-Enabled "
        "Grassland Restoration"
    )
    names = [f"{a['given-names']} {a['family-names']}" for a in paper["authors"]]
    assert names == ["Dongbin Jiao", "Lingyu Wang", "Peng Yang", "Weibo Yang", "Yu Peng",
                     "Zhanhuan Shang", "Fengyuan Ren"]  # fmt: skip
