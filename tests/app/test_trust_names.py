"""Names from reference files never become paths outside their folder (issue 29, item 1)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from grassland.app.exact_set import rescore_dir
from grassland.app.solu import write_references
from grassland.core.errors import InputError

ROOT = Path(__file__).resolve().parents[2]


def _exact_dir_with(tmp_path: Path, name: str) -> Path:
    exact = tmp_path / "exact"
    exact.mkdir()
    text = (ROOT / "results" / "exact" / "n5.csv").read_text(encoding="utf-8")
    first = text.splitlines()[1].split(",", 1)[0]  # the first row's instance name
    (exact / "n5.csv").write_text(text.replace(first, name, 1), encoding="utf-8")
    return exact


@pytest.mark.parametrize("name", ["../../victim", "a/b", "..", "x y"])
def test_references_write_refuses_a_name_that_is_a_path(tmp_path: Path, name: str) -> None:
    exact = _exact_dir_with(tmp_path, name)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(InputError, match="not a valid instance name"):
        write_references(exact, ROOT / "instances")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written anywhere
    assert not (tmp_path / "victim.json").exists()


def test_rescore_refuses_a_name_that_is_a_path(tmp_path: Path) -> None:
    exact = _exact_dir_with(tmp_path, "../../etc/x")
    with pytest.raises(InputError, match="not a valid instance name"):
        rescore_dir(exact, ROOT / "instances")


def test_a_valid_reference_file_still_writes(tmp_path: Path) -> None:
    exact = tmp_path / "exact"
    exact.mkdir()
    shutil.copy(ROOT / "results" / "exact" / "n5.csv", exact / "n5.csv")
    written = write_references(exact, ROOT / "instances")
    assert (exact / "n5.solu").is_file()
    assert len([p for p in written if p.parent.name == "solutions"]) == 30
