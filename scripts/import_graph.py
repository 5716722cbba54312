"""The module import graph of ``pwb/``, read from the source with ``ast``, and its circles.

Every import statement counts, wherever it stands: at module level, inside a function, under
``if TYPE_CHECKING:``, and ``importlib.import_module("...")`` with a constant name (an f-string
counts for its constant head, e.g. ``f"pwb.pointing.{x}"`` as ``pwb.pointing``). ``from pwb.x
import y`` is an edge to ``pwb.x`` and, when ``y`` is a submodule, also to ``pwb.x.y``.
Relative imports are resolved against the importing module. Only edges between modules of the
scanned package are kept; importing ``pwb.a.b`` is not counted as importing ``pwb.a``'s
``__init__`` (Python runs it, but a package's ``__init__`` importing its own submodules is the
usual layout, not a circle).

Run ``python scripts/import_graph.py`` to print every strongly connected component (circle) with
the lines that close it; exit status 1 when there is one. ``tests/pwb/test_architecture.py``
loads this file for its checks.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Edge:
    """One import: ``src`` imports ``dst`` at ``path:lineno`` (``local``: inside a function)."""

    src: str
    dst: str
    path: str
    lineno: int
    local: bool


def module_name(path: Path, root: Path) -> str:
    """Dotted name of the module at ``path`` (``root`` is the folder holding the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def package_modules(package: Path) -> dict[str, Path]:
    """Every module of ``package`` (a folder) by dotted name."""
    root = package.parent
    return {module_name(p, root): p for p in sorted(package.rglob("*.py"))}


def _resolve(module: str | None, level: int, src: str, is_package: bool) -> str:
    """Absolute target of ``from <level dots><module> import ...`` written in ``src``."""
    if level == 0:
        return module or ""
    base = src.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _imports(tree: ast.AST, src: str, is_package: bool) -> Iterator[tuple[list[str], int, bool]]:
    """Yield (candidate targets, line, inside a function) for every import in ``tree``."""

    def walk(node: ast.AST, local: bool) -> Iterator[tuple[list[str], int, bool]]:
        for child in ast.iter_child_nodes(node):
            inner = local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                yield [a.name for a in child.names], child.lineno, local
            elif isinstance(child, ast.ImportFrom):
                base = _resolve(child.module, child.level, src, is_package)
                yield [base] + [f"{base}.{a.name}" for a in child.names], child.lineno, local
            elif (isinstance(child, ast.Call) and child.args
                  and (getattr(child.func, "attr", "") == "import_module"
                       or getattr(child.func, "id", "") in ("import_module", "__import__"))):
                arg = child.args[0]
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    yield [arg.value], child.lineno, local
                elif (isinstance(arg, ast.JoinedStr) and arg.values
                      and isinstance(arg.values[0], ast.Constant)):
                    yield [str(arg.values[0].value).rstrip(".")], child.lineno, local
            yield from walk(child, inner)

    yield from walk(tree, False)


def import_edges(package: Path) -> tuple[dict[str, Path], list[Edge]]:
    """The modules of ``package`` and every import edge between them."""
    mods = package_modules(package)
    edges: list[Edge] = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        is_package = path.name == "__init__.py"
        for targets, lineno, local in _imports(tree, name, is_package):
            # ``import pwb.a.b`` names pwb.a.b; ``from pwb.a import b`` names pwb.a (and pwb.a.b
            # when b is a module). Drop names that are not modules of the package.
            for dst in dict.fromkeys(targets):
                if dst in mods and dst != name:
                    edges.append(Edge(name, dst, str(path.relative_to(package.parent)),
                                      lineno, local))
    return mods, edges


def strongly_connected(nodes: list[str], edges: list[Edge]) -> list[list[str]]:
    """Components with more than one module (Tarjan), each sorted, sorted by first name."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for e in edges:
        succ[e.src].append(e.dst)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(nodes) + 100))
    for n in nodes:
        if n not in index:
            visit(n)
    return sorted(out)


def circles(package: Path) -> list[tuple[list[str], list[Edge]]]:
    """Each import circle of ``package``: its modules and the edges inside it."""
    mods, edges = import_edges(package)
    found = []
    for comp in strongly_connected(list(mods), edges):
        members = set(comp)
        found.append((comp, [e for e in edges if e.src in members and e.dst in members]))
    return found


def main(argv: list[str]) -> int:
    package = Path(argv[0]) if argv else ROOT / "pwb"
    found = circles(package)
    for comp, inside in found:
        print(f"circle of {len(comp)}: {', '.join(comp)}")
        for e in inside:
            where = "in a function" if e.local else "module level"
            print(f"    {e.src} -> {e.dst}   ({e.path}:{e.lineno}, {where})")
    if not found:
        print(f"no import circle in {package}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
