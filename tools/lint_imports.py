"""Check the layering contracts of ``pyproject.toml`` with import-linter (``make lint``), and
that no modules import each other in a circle.

The three solver folders live at the top level of the repository but install as
``grassland.formulations``, ``grassland.heuristics`` and ``grassland.baselines``. import-linter
finds modules by walking the root package's folder, so this script builds that package as the
installer lays it out (a temporary tree of symbolic links) and lints it there.

The circle check reads every ``import`` statement of the package, those inside functions too
(an import deferred into a function still ties the two modules), and fails on any set of
modules that import each other in a loop. ``--imports`` lists instead the imports made inside
functions, per file (they are kept for heavy or optional modules, each with its reason).

Usage: ``python tools/lint_imports.py [--root DIR] [--imports]`` (exit 0: contracts kept and
no circle, 1: broken).
"""

from __future__ import annotations

import argparse
import ast
import os
import subprocess
import sys
import tempfile
from pathlib import Path

SOLVER_FOLDERS = ("formulations", "heuristics", "baselines")


def build_tree(root: Path, into: Path) -> Path:
    """``into/grassland`` laid out as installed: the package with the solver folders inside."""
    pkg = into / "grassland"
    pkg.mkdir()
    for entry in (root / "grassland").iterdir():
        if entry.name != "__pycache__":
            (pkg / entry.name).symlink_to(entry.resolve())
    for folder in SOLVER_FOLDERS:
        (pkg / folder).symlink_to((root / folder).resolve())
    return into


def modules(root: Path) -> dict[str, Path]:
    """Every module of the package as installed (dotted name -> file)."""
    out = {}
    for folder, package in (("grassland", "grassland"), *((f, f"grassland.{f}")
                                                          for f in SOLVER_FOLDERS)):  # fmt: skip
        for path in sorted((root / folder).rglob("*.py")):
            parts = [package, *path.relative_to(root / folder).with_suffix("").parts]
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imported(name: str, node: ast.Import | ast.ImportFrom, mods: dict[str, Path]) -> list[str]:
    """The modules of the package that one import statement of module ``name`` names."""
    if isinstance(node, ast.Import):
        targets = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            here = name.split(".")
            if mods[name].name != "__init__.py":
                here = here[:-1]
            here = here[: len(here) - (node.level - 1)]
            base = ".".join([*here, *([node.module] if node.module else [])])
        targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
    found = []
    for t in targets:
        while t and t not in mods:
            t = t.rpartition(".")[0]
        if t and t != name:
            found.append(t)
    return found


def graph(root: Path) -> tuple[dict[str, set[str]], dict[str, list[tuple[int, str]]]]:
    """The import graph of the package (every import statement, in functions too) and, per
    module, the imports made inside functions (line, what)."""
    mods = modules(root)
    edges: dict[str, set[str]] = {m: set() for m in mods}
    inside: dict[str, list[tuple[int, str]]] = {}
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        deferred = set()
        for fn in ast.walk(tree):
            if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                deferred |= {n for n in ast.walk(fn) if isinstance(n, ast.Import | ast.ImportFrom)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                edges[name].update(_imported(name, node, mods))
        for node in sorted(deferred, key=lambda n: n.lineno):
            what = (", ".join(a.name for a in node.names) if isinstance(node, ast.Import)
                    else "." * node.level + (node.module or ""))  # fmt: skip
            inside.setdefault(name, []).append((node.lineno, what))
    return edges, inside


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The sets of two or more modules that import each other in a loop (Tarjan's strongly
    connected components)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(edges) + 100))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def check_circles(root: Path) -> int:
    edges, _ = graph(root)
    found = circles(edges)
    for comp in found:
        ties = [f"{a} -> {b}" for a in comp for b in sorted(edges[a]) if b in comp]
        print(f"Import circle of {len(comp)} modules: {'; '.join(ties)} BROKEN")
    print(f"Import circles: {len(found)}")
    return 1 if found else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tools/lint_imports.py", description=__doc__)
    p.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    p.add_argument("--imports", action="store_true",
                   help="list the imports made inside functions, per file, and their count")
    args = p.parse_args(argv)
    if args.imports:
        _, inside = graph(args.root)
        for name in sorted(inside, key=lambda m: (-len(inside[m]), m)):
            print(f"{len(inside[name]):3d} {name}: "
                  + ", ".join(f"{line} {what}" for line, what in inside[name]))
        print(f"{sum(len(v) for v in inside.values())} imports inside functions, "
              f"in {len(inside)} modules")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tree = build_tree(args.root, Path(tmp))
        env = {**os.environ, "PYTHONPATH": str(tree)}
        lint = Path(sys.executable).with_name("lint-imports")
        cmd = [str(lint), str(args.root / "pyproject.toml"), "--no-cache"]
        contracts = subprocess.run(cmd, env=env, cwd=tmp).returncode
    sys.stdout.flush()
    return max(contracts, check_circles(args.root))


if __name__ == "__main__":
    sys.exit(main())
