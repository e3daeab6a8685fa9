"""Check the layering contracts of ``pyproject.toml`` with import-linter (``make lint``), and
that no modules import each other in a circle.

The three solver folders live at the top level of the repository but install as
``grassland.formulations``, ``grassland.heuristics`` and ``grassland.baselines``. import-linter
finds modules by walking the root package's folder, so this script builds that package as the
installer lays it out (a temporary tree of symbolic links) and lints it there.

The circle check reads every ``import`` statement of the package, those inside functions too
(an import deferred into a function still ties the two modules), and every
``importlib.import_module("grassland...")`` with a literal name, and fails on any set of
modules that import each other in a loop. ``--imports`` lists instead the imports made inside
functions, per file (they are kept for heavy or optional modules, each with its reason).
``--layers`` prints the picture of the layers drawn from the same graph (a mermaid flowchart:
an arrow per pair of layers that some module imports across, labelled with the number of
modules that do), and ``--sizes`` the largest modules and the longest functions (lines, by
``ast``): the numbers of ``docs/architecture.md``.

Usage: ``python tools/lint_imports.py [--root DIR] [--imports | --layers | --sizes]`` (exit 0:
contracts kept and no circle, 1: broken).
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
    for name, _line, target in string_imports(root):  # a tie too, though no statement says it
        while target and target not in mods:
            target = target.rpartition(".")[0]
        if target and target != name:
            edges[name].add(target)
    return edges, inside


def string_imports(root: Path) -> list[tuple[str, int, str]]:
    """``importlib.import_module("grassland...")`` calls with a literal name: imports of the
    package that the import graph (and import-linter) cannot see, as (module, line, target)."""
    out = []
    for name, path in modules(root).items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute | ast.Name)
                    and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
                    and node.args and isinstance(node.args[0], ast.Constant)
                    and str(node.args[0].value).startswith("grassland")):  # fmt: skip
                out.append((name, node.lineno, str(node.args[0].value)))
    return out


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


#: The layers of the picture, top first: a module's layer is the longest prefix that names it.
LAYERS = {
    "grassland.cli": ("cli", "grassland/cli.py: the grassland command"),
    "grassland.__main__": ("cli", ""),
    "grassland.field": ("field", "grassland/field: field plan"),
    "grassland.app": ("app", "grassland/app: CLI, registry, runner, campaigns, store, reports"),
    "grassland.formulations": ("formulations", "formulations: MILP, labelling, ng-route bound"),
    "grassland.baselines": ("baselines", "baselines: OR-Tools tours"),
    "grassland.heuristics": ("heuristics", "heuristics: HA, PBIL, MRELS, ILS, coop-dp, multitrip"),
    "grassland.core": ("core", "grassland/core: Instance, evaluator, allocation, files"),
    "grassland": ("package", "grassland/__init__.py: the core's names, loaded on use"),
}


def layer_of(module: str) -> str:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[best][0]


def layer_edges(edges: dict[str, set[str]]) -> dict[tuple[str, str], set[str]]:
    """Per pair of layers (importer, imported), the modules of the first that import the
    second (every import statement, those inside functions too)."""
    out: dict[tuple[str, str], set[str]] = {}
    for a, targets in edges.items():
        for b in targets:
            la, lb = layer_of(a), layer_of(b)
            if la != lb:
                out.setdefault((la, lb), set()).add(a)
    return out


def mermaid(edges: dict[str, set[str]]) -> str:
    """The layers as a mermaid flowchart, top first; each arrow labelled with the number of
    modules that import across it."""
    order = list(dict.fromkeys(v[0] for v in LAYERS.values()))
    titles = {v[0]: v[1] for v in LAYERS.values() if v[1]}
    pairs = layer_edges(edges)
    lines = ["flowchart TD"]
    drawn: set[str] = set()
    for la, lb in sorted(pairs, key=lambda p: (order.index(p[0]), order.index(p[1]))):
        left = la if la in drawn else f'{la}["{titles[la]}"]'
        right = lb if lb in drawn else f'{lb}["{titles[lb]}"]'
        drawn |= {la, lb}
        lines.append(f"    {left} -->|{len(pairs[(la, lb)])}| {right}")
    return "\n".join(lines)


def sizes(root: Path, top: int = 10) -> str:
    """The ``top`` largest modules (lines) and longest functions (lines, parameters) of the
    package, as markdown lists."""
    rows: list[tuple[int, str]] = []
    funcs: list[tuple[int, str, int]] = []
    for name, path in modules(root).items():
        text = path.read_text(encoding="utf-8")
        rows.append((len(text.splitlines()), name))
        for fn in ast.walk(ast.parse(text)):
            if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                a = fn.args
                n_args = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                length = (fn.end_lineno or fn.lineno) - fn.lineno + 1
                funcs.append((length, f"{name}.{fn.name}", n_args))
    out = [f"{len(rows)} modules, {sum(n for n, _ in rows)} lines; the largest:"]
    out += [f"- {name}: {n} lines" for n, name in sorted(rows, reverse=True)[:top]]
    out.append("the longest functions:")
    out += [f"- {name}: {n} lines, {k} parameters"
            for n, name, k in sorted(funcs, reverse=True)[:top]]  # fmt: skip
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tools/lint_imports.py", description=__doc__)
    p.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    what = p.add_mutually_exclusive_group()
    what.add_argument("--imports", action="store_true",
                      help="list the imports made inside functions, per file, and their count")
    what.add_argument("--layers", action="store_true",
                      help="print the layers and the imports between them (mermaid)")
    what.add_argument("--sizes", action="store_true",
                      help="print the largest modules and the longest functions")
    args = p.parse_args(argv)
    if args.layers:
        print(mermaid(graph(args.root)[0]))
        return 0
    if args.sizes:
        print(sizes(args.root))
        return 0
    if args.imports:
        _, inside = graph(args.root)
        for name in sorted(inside, key=lambda m: (-len(inside[m]), m)):
            print(f"{len(inside[name]):3d} {name}: "
                  + ", ".join(f"{line} {what}" for line, what in inside[name]))
        print(f"{sum(len(v) for v in inside.values())} imports inside functions, "
              f"in {len(inside)} modules")
        named = string_imports(args.root)
        for module, line, target in named:
            print(f"string import: {module}:{line} loads {target} by name (import-linter does "
                  "not see it; the circle check does)")
        print(f"{len(named)} string imports of the package")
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
