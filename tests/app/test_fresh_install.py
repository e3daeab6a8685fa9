"""What a fresh (non-editable) install needs: every package folder in the wheel, every
command's --help working."""

from __future__ import annotations

import tomllib

import pytest

from grassland.app.cli import main
from tests.conftest import ROOT

COMMANDS = ["solve", "verify", "generate", "compare", "exact-set", "score", "export", "plot",
            "references", "field"]  # fmt: skip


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


@pytest.mark.parametrize("command", COMMANDS)
def test_help_of_every_command(command: str, capsys) -> None:
    assert main([command, "--help"]) == 0
    out = capsys.readouterr()
    assert out.out.startswith("usage: grassland") and "internal error" not in out.err
