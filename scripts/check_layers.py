"""Fail when a module of ``nsman`` imports from a higher layer, or when modules import each other.

    python scripts/check_layers.py            # prints every violation; exit 1 if any, else 0 (2: an argument)

The layers (DESIGN.md section 2, docs/design.md), lowest first; a module may import its own layer
and the layers below it, never one above:

    nsman/*.py (base: checkpoint) < domain < scene < dsl < questions < world < perception < data
    < models < eval < pipelines < robot < interact < app

Every import counts, at the top of a module or inside a function (an import hidden in a function
is still an edge of the graph). Within a layer, a cycle between modules (a imports b, b imports a,
directly or through others) is reported too.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("domain", "scene", "dsl", "questions", "world", "perception", "data", "models", "eval", "pipelines",
          "robot", "interact", "app")
BASE = "<base>"  # top-level modules (nsman/checkpoint.py): below every layer


def rank(module: str) -> int:
    """0 for nsman's top-level modules, 1.. for the layers; ValueError for a package not in the list."""
    parts = module.split(".")
    if len(parts) < 2 or parts[1] in ("__init__",):
        return 0
    top = parts[1]
    if len(parts) == 2 and top not in LAYERS:  # nsman.checkpoint
        return 0
    if top not in LAYERS:
        raise ValueError(f"nsman.{top}: not a layer; add it to LAYERS in scripts/check_layers.py and docs/design.md")
    return 1 + LAYERS.index(top)


def layer_name(r: int) -> str:
    return BASE if r == 0 else LAYERS[r - 1]


def module_of(path: Path, package: Path) -> str:
    rel = path.relative_to(package.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(path: Path, module: str) -> Iterator[tuple[int, str]]:
    """(line, imported nsman module) for every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "nsman" or a.name.startswith("nsman."):
                    yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "nsman" or target.startswith("nsman."):
                yield node.lineno, target


def resolve(target: str, modules: set[str]) -> str:
    """The module an import names: ``nsman.a.b.Name`` -> ``nsman.a.b`` (the longest known prefix)."""
    parts = target.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        if name in modules:
            return name
    return target


def check(package: Path = ROOT / "nsman") -> tuple[list[str], list[str], int]:
    """(upward-import violations, intra-layer cycles, number of imports checked)."""
    files = sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)
    mods = {module_of(p, package): p for p in files}
    graph: dict[str, set[str]] = {m: set() for m in mods}
    upward, n = [], 0
    for m, path in mods.items():
        me = rank(m)
        for line, target in imports(path, m):
            n += 1
            t = resolve(target, set(mods))
            if t in mods and t != m and not mods[t].name == "__init__.py":
                graph[m].add(t)
            r = rank(t)
            if r > me:
                upward.append(f"{path.relative_to(package.parent)}:{line}: {layer_name(me)} imports {target} "
                              f"({layer_name(r)}, a higher layer)")
    return upward, cycles(graph), n


def cycles(graph: dict[str, set[str]]) -> list[str]:
    """Strongly connected components of more than one module (Tarjan), as 'a -> b -> a' lines."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[str] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(" <-> ".join(sorted(comp)))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def main(argv: list[str] | None = None) -> int:
    if argv:  # it takes none (an argument was ignored: a path meant to narrow the check checked everything)
        print(f"error: check_layers.py takes no arguments, got {' '.join(argv)!r}", file=sys.stderr)
        return 2
    upward, cyc, n = check()
    for line in upward:
        print(line)
    for line in cyc:
        print(f"import cycle: {line}")
    print(f"{n} nsman imports checked: {len(upward)} upward, {len(cyc)} cycles")
    return 1 if upward or cyc else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
