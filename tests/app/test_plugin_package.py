"""A tiny outside package, installed into a separate virtual environment, shows up in compare."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig

import pandas as pd
import pytest

from tests.conftest import INSTANCES, ROOT

PACKAGE = ROOT / "examples" / "plugin_package"


@pytest.mark.slow  # about 10 s of CPU: a venv, an editable install, a compare with figures
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX venv layout")
def test_installed_entry_point_appears_in_compare(tmp_path):
    # a fresh environment that sees this one's packages (grassland, numpy, pip, setuptools)
    # through a .pth file: --system-site-packages alone would expose the base interpreter's
    env_dir = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages",
                    str(env_dir)], check=True)  # fmt: skip
    py = env_dir / "bin" / "python"
    site = subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()  # fmt: skip
    ours = sysconfig.get_paths()["purelib"]
    with open(os.path.join(site, "_grassland_parent.pth"), "w") as fh:
        fh.write(f"import site; site.addsitedir({ours!r})\n")
    src = tmp_path / "plugin_package"
    shutil.copytree(PACKAGE, src)  # the editable build writes its metadata next to the source
    clean = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    subprocess.run([py, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--no-index", "-e", str(src)], check=True, env=clean, cwd=tmp_path)  # fmt: skip
    listed = subprocess.run(
        [py, "-c", "from grassland.app import algorithms, compare; "
         "print(algorithms.REGISTRY['example-nn-dp'].kind, "
         "'example-nn-dp' in compare.default_algorithms())"],
        check=True, capture_output=True, text=True, env=clean, cwd=tmp_path,
    )  # fmt: skip
    assert listed.stdout.split() == ["outside", "True"]
    # this interpreter does not see the package: it lives in the other environment only
    assert subprocess.run([sys.executable, "-c", "import grassland_example_plugin"],
                          capture_output=True, cwd=tmp_path).returncode != 0  # fmt: skip
    out = tmp_path / "results"
    files = sorted(INSTANCES.glob("small-s500-n6-*.json"))[:3]
    done = subprocess.run(
        [py, "-m", "grassland", "compare", "--instances", *map(str, files), "--runs", "1",
         "--jobs", "1", "--algorithms", "example-nn-dp,greedy", "--out-dir", str(out),
         "--no-progress"],
        capture_output=True, text=True, env=clean, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    gaps = pd.read_csv(out / "small-s500-n6" / "tables" / "gaps.csv")  # long format
    mine = gaps[gaps["Algorithm"] == "example-nn-dp"]
    per_instance = mine[mine["Instance"].str.startswith("small-")]
    assert len(per_instance) == 3 and set(per_instance["reference status"]) == {"optimal"}
    assert per_instance["mean gap"].between(0, 100).all()
