"""compare --instances: files, folders and globs; the campaign's name; references that fit."""

from __future__ import annotations

import pytest

from grassland.app import references, sources
from grassland.app.cli import main
from grassland.core.errors import InputError
from grassland.core.generator import generate
from grassland.core.instance import read_instance, write_instance
from tests.conftest import INSTANCES, ROOT


def test_expand_files_folders_and_globs(tmp_path):
    a, b = tmp_path / "mine-a.json", tmp_path / "mine-b.json"
    write_instance(generate(500, 5, 1, "mine"), a)
    write_instance(generate(500, 5, 2, "mine"), b)
    assert sources.expand_instances([str(tmp_path)]) == [a, b]
    assert sources.expand_instances([str(tmp_path / "*-b.json"), str(a), str(b)]) == [b, a]
    for bad in (str(tmp_path / "*.nope"), str(tmp_path / "missing.json")):
        with pytest.raises(InputError):
            sources.expand_instances([bad])


def test_campaign_names():
    p = INSTANCES
    assert sources.campaign_name([p / "small-s500-n5-i1.json"]) == "small-s500-n5-i1"
    assert sources.campaign_name([p / "small-s500-n5-i1.json", p / "small-s600-n5-i1.json"]) \
        == "small"  # fmt: skip
    assert sources.campaign_name([p / "a.json", p / "b.json"]) == "instances"


def test_references_are_found_for_any_instance_and_checked(tmp_path, capsys):
    shipped = read_instance(INSTANCES / "small-s500-n8-i1.json")
    refs = sources.find_references([shipped], [sources.SHIPPED_EXACT])
    assert refs.loc[shipped.name, "status"] == "optimal"
    # another instance under the same name: the shipped reference does not fit it
    impostor = generate(900, 8, 99, "small").replace(name=shipped.name)
    refs = sources.find_references([impostor], [sources.SHIPPED_EXACT])
    assert len(refs) == 0 and "does not fit" in capsys.readouterr().err
    # a .solu record alone is a reference
    (tmp_path / "mine.solu").write_text(f"=best= {impostor.name} 40\n=bestdual= x 3\n")
    refs = sources.find_references([impostor], [tmp_path])
    assert refs.loc[impostor.name, "status"] == "best known"


def test_compare_instances_flag(tmp_path, capsys, monkeypatch):
    from grassland.app import algorithms

    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))
    d = tmp_path / "mine"
    d.mkdir()
    for seed in (1, 2):
        write_instance(generate(600, 5, seed, "field"), d / f"field-{seed}.json")
    out = tmp_path / "results"
    base = ["compare", "--runs", "1", "--jobs", "1", "--algorithms", "greedy", "--out-dir",
            str(out), "--quiet"]  # fmt: skip
    assert main([*base, "--instances", str(d)]) == 0
    assert (out / "field" / "tables" / "gaps.csv").is_file()  # named after the files
    assert main([*base, "--instances", str(d), "--name", "trial", "--no-report"]) == 0
    assert main([*base, "--instances", str(d), "--set", "small"]) == 2
    assert main([*base, "--name", "x"]) == 2
    assert "error" in capsys.readouterr().err


def test_a_clone_beside_the_instances_gives_its_references(tmp_path, monkeypatch):
    """A wheel install has no shipped results/exact; a clone's instances bring their own."""
    monkeypatch.setattr(references, "SHIPPED_EXACT", tmp_path / "not-installed")
    clone = tmp_path / "clone"
    (clone / "instances").mkdir(parents=True)
    (clone / "results" / "exact").mkdir(parents=True)
    inst = clone / "instances" / "small-s500-n8-i1.json"
    inst.write_bytes((INSTANCES / inst.name).read_bytes())
    solu = (ROOT / "results" / "exact" / "n8.solu").read_text()
    (clone / "results" / "exact" / "n8.solu").write_text(solu)
    out = tmp_path / "out"
    assert sources.reference_dirs(out, None) == [out / "exact"]
    dirs = sources.reference_dirs(out, None, [inst, inst])
    assert dirs == [out / "exact", (clone / "results" / "exact").resolve()]
    assert sources.reference_dirs(out, tmp_path, [inst]) == [tmp_path]  # --exact-dir wins
    refs = sources.find_references([read_instance(inst)], dirs)
    assert refs.loc["small-s500-n8-i1", "status"] == "optimal"
