"""What a fresh (non-editable) install needs: every package folder in the wheel (every command's
--help: tests/app/test_cli.py)."""

from __future__ import annotations

import tomllib

import pytest

from tests.conftest import ROOT


def test_every_package_folder_is_in_the_wheel() -> None:
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    listed = set(conf["setuptools"]["packages"])
    dirs = {v: k for k, v in conf["setuptools"]["package-dir"].items()}
    found = set()
    for top in ("grassland", *[d for d in dirs if d != "grassland"]):
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / top).parts
            found.add(".".join((dirs.get(top, top), *rel)))
    assert found and found <= listed, sorted(found - listed)


@pytest.mark.slow  # builds the wheel (about 10 s)
def test_the_wheel_holds_every_module(tmp_path) -> None:
    import shutil
    import subprocess
    import sys
    import zipfile

    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    dirs = {v: k for k, v in conf["setuptools"]["package-dir"].items()}
    src = tmp_path / "src"  # a clean copy: a stale build/ folder would hide a missing package
    src.mkdir()
    for f in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / f, src / f)
    for top in {"grassland", *dirs}:
        shutil.copytree(ROOT / top, src / top,
                        ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))  # fmt: skip
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-index", "--wheel-dir", str(tmp_path / "w"),
                    str(src)], check=True, capture_output=True)  # fmt: skip
    (wheel,) = (tmp_path / "w").glob("grassland-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    want = set()
    for top, pkg in [("grassland", "grassland"), *dirs.items()]:
        for py in (ROOT / top).rglob("*.py"):
            want.add("/".join((*pkg.split("."), *py.relative_to(ROOT / top).parts)))
    assert want and want <= names, sorted(want - names)
