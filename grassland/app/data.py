"""Where the shipped data is: instances, references and schemas, in a clone or a wheel.

A clone of the repository keeps them at its top level (``instances/``, ``results/exact/``,
``schemas/``). A wheel carries the same files as package data under ``grassland/data/``
(``instances/*.json``, ``results/exact/*.csv`` and ``*.solu``,
``results/exact/solutions/*.json``, ``schemas/*.json``; pyproject.toml, ``[tool.setuptools]``),
laid out like the clone so that a reference folder's ``../../instances`` is the folder of the
instances it was proved on in both.

This module is the one place that decides which copy a command reads: a folder given on the
command line (or a default relative folder such as ``instances`` that exists in the working
directory) is used as it is; a default folder that does not exist falls back to the shipped copy
(:func:`resolve`), so ``compare --set small``, ``references`` and every gap work from any working
directory.
"""

from __future__ import annotations

from pathlib import Path

#: The package data of an installed wheel (absent in a clone and in an editable install).
PACKAGED = Path(__file__).resolve().parents[1] / "data"
#: The top of the clone this module sits in (``REPO/grassland/app/data.py``).
CLONE = Path(__file__).resolve().parents[2]

#: The default folders of the commands, relative to the working directory.
DEFAULT_INSTANCES = Path("instances")
DEFAULT_EXACT = Path("results") / "exact"
DEFAULT_SCHEMAS = Path("schemas")


def shipped_root() -> Path | None:
    """The folder holding the shipped ``instances/``, ``results/exact/`` and ``schemas/``: the
    wheel's package data, else the clone's top level; ``None`` when neither has them."""
    for root in (PACKAGED, CLONE):
        if (root / "instances").is_dir() and (root / "results" / "exact").is_dir():
            return root
    return None


def shipped(kind: str) -> Path | None:
    """The shipped folder of ``kind`` (``instances``, ``exact`` or ``schemas``), or ``None``."""
    root = shipped_root()
    if root is None:
        return None
    sub = {"instances": DEFAULT_INSTANCES, "exact": DEFAULT_EXACT, "schemas": DEFAULT_SCHEMAS}
    path = root / sub[kind]
    return path if path.is_dir() else None


def instances_dir() -> Path | None:
    """The shipped instance files."""
    return shipped("instances")


def exact_dir() -> Path | None:
    """The shipped references (``*.csv`` run records, ``*.solu``, ``solutions/*.json``)."""
    return shipped("exact")


def schemas_dir() -> Path | None:
    """The JSON Schemas of the instance and solution formats."""
    return shipped("schemas")


def resolve(given: Path | None, default: Path, kind: str) -> Path:
    """The folder a command reads: ``given`` when it was given (and is not the default) or when
    it exists; else, for the default folder missing in this working directory, the shipped copy
    of ``kind``; else ``given`` (or ``default``) as it is, for the caller to report."""
    path = default if given is None else Path(given)
    if path.is_dir() or path != default:
        return path
    return shipped(kind) or path
