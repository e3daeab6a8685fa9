"""A researcher's first day on a wheel installed outside the repository (issue 28): the shipped
instances, references and schemas come with the package, and every gap equals the clone's."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.slow  # builds a wheel (about 10 s) and installs it into a venv


def _tracked(folder: str) -> list[str]:
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--", folder],
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    return [p for p in out.split("\0") if p and (ROOT / p).is_file()]


def _clean_copy(dest: Path) -> Path:
    """The package sources and the committed data files (files others are still writing into
    instances/ or results/exact/, untracked, stay out)."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    dirs = set(conf["setuptools"]["package-dir"].values())
    for f in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / f, dest / f)
    for top in sorted(dirs):
        if list((ROOT / top).glob("*.py")):  # a code folder: every module
            shutil.copytree(ROOT / top, dest / top, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))  # fmt: skip
    for data in ("instances", "results/exact", "schemas", "results/paper/campaign.json",
                 "results/paper/runs.csv.gz"):  # fmt: skip
        for rel in _tracked(data):
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / rel, dest / rel)
    return dest


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path, Path]:
    """A wheel installed into a fresh venv; the dependencies come from this interpreter's
    site-packages (a plain path line: the clone's editable install is not seen)."""
    if sys.platform == "win32":
        pytest.skip("POSIX venv layout")
    tmp = tmp_path_factory.mktemp("wheel")
    (tmp / "src").mkdir()
    src = _clean_copy(tmp / "src")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-index", "--wheel-dir", str(tmp / "w"),
                    str(src)], check=True, capture_output=True)  # fmt: skip
    (wheel,) = (tmp / "w").glob("grassland-*.whl")
    env_dir = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages",
                    str(env_dir)], check=True)  # fmt: skip
    py = env_dir / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                              "['purelib'])"], check=True, capture_output=True,
                             text=True).stdout.strip()  # fmt: skip
    ours = next(p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir())
    Path(purelib, "_grassland_deps.pth").write_text(ours + "\n", encoding="utf-8")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--target", purelib, str(wheel)], check=True, capture_output=True)  # fmt: skip
    work = tmp / "elsewhere"
    work.mkdir()
    return py, work, src


def _run(py: Path, work: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([str(py), "-m", "grassland", *args], cwd=work, env=env, text=True,
                          capture_output=True, timeout=900)  # fmt: skip


def _gaps(path: Path, algorithm: str) -> dict[str, str]:
    with path.open(encoding="utf-8") as fh:
        return {(r["Instance"]): r["mean gap"] for r in csv.DictReader(fh)
                if r["Algorithm"] == algorithm and r["Instance"].startswith("small")}  # fmt: skip


def test_the_wheel_carries_the_data(installed) -> None:
    py, work, _ = installed
    probe = subprocess.run(
        [str(py), "-c", "import grassland, pathlib; from grassland.app import data; "
         "print(pathlib.Path(grassland.__file__).parent); print(data.shipped_root()); "
         "print(len(list(data.instances_dir().glob('*.json'))), "
         "len(list(data.exact_dir().glob('*.solu'))), len(list(data.schemas_dir().glob('*'))))"],
        cwd=work, capture_output=True, text=True, check=True,
    )  # fmt: skip
    pkg, root, counts = probe.stdout.splitlines()
    assert not pkg.startswith(str(ROOT)), pkg  # the installed copy, not the clone
    assert root == str(Path(pkg) / "data")
    want = (len([p for p in _tracked("instances") if p.count("/") == 1]),
            len([p for p in _tracked("results/exact") if p.endswith(".solu")]), 2)
    assert tuple(map(int, counts.split())) == want


# 36 greedy runs in guard processes, from another folder (about 2 min)
def test_a_first_day_from_another_folder_gives_the_repository_gaps(installed) -> None:
    py, work, src = installed
    inst = ROOT / "instances" / "small-s500-n8-i1.json"
    r = _run(py, work, "solve", str(inst), "--algorithm", "greedy", "--out", "sol/g.json")
    assert r.returncode == 2  # sol/ does not exist: one line, nothing written
    (work / "sol").mkdir()
    r = _run(py, work, "solve", str(inst), "--algorithm", "greedy", "--out", "sol/g.json")
    assert r.returncode == 0, r.stderr
    r = _run(py, work, "references")  # the packaged files, checked as the same files named
    clone = subprocess.run([sys.executable, "-m", "grassland", "references", "--exact-dir",
                            str(src / "results" / "exact"), "--instances-dir",
                            str(src / "instances")], cwd=ROOT, capture_output=True,
                           text=True)  # fmt: skip
    assert "is not a folder" not in r.stderr
    assert (r.returncode, r.stdout) == (clone.returncode, clone.stdout), r.stderr
    r = _run(py, work, "compare", "--set", "small", "--n", "8", "--algorithms", "greedy",
             "--runs", "1", "--jobs", "1", "--no-progress")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "no reference" not in r.stderr
    shipped = _gaps(ROOT / "results" / "small-n8" / "tables" / "gaps.csv", "greedy")
    mine = _gaps(work / "results" / "small-n8" / "tables" / "gaps.csv", "greedy")
    assert len(shipped) == 30 and mine == shipped
    # the user's own copies of the files, by a glob: the shipped references still apply
    for f in sorted((ROOT / "instances").glob("small-s500-n8-*.json")):
        shutil.copy(f, work / f.name)
    r = _run(py, work, "compare", "--instances", "small-s500-n8-*.json", "--algorithms",
             "greedy", "--runs", "1", "--jobs", "1", "--no-progress")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "no reference" not in r.stderr
    mine = _gaps(work / "results" / "small-s500-n8" / "tables" / "gaps.csv", "greedy")
    assert mine == {k: v for k, v in shipped.items() if k.startswith("small-s500-")}
    r = _run(py, work, "score", "--instances", str(inst), "--solutions", "sol", "--out-dir",
             "scored")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert _gaps(work / "scored" / "tables" / "gaps.csv", "greedy") == {
        inst.stem: shipped[inst.stem]}
