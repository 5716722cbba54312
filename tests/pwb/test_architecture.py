"""The shape of ``pwb`` read from its source: who may import the command line, no import
circles, no long modules without a reason.

Beside :mod:`tests.pwb.test_seam` (``pwb`` imports neither ``twin`` nor ``drivers``). The
import graph comes from ``scripts/import_graph.py`` (``ast``; module-level, function-level and
``TYPE_CHECKING`` imports alike, ``from pwb.x import y`` as ``pwb.x`` and, when ``y`` is a
module, ``pwb.x.y``); run that script to see the circles with the lines that close them.
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PWB = REPO / "pwb"
#: The command-line package; only it and the ``python -m pwb`` entry point may import it.
CLI = "pwb.cli"
ENTRY_POINTS = {"pwb.__main__"}
#: A module longer than this says why at its top, on a docstring line starting with the marker.
MAX_LINES = 500
LONG_MARKER = "Long module:"


@functools.cache
def _graph():
    """``scripts/import_graph.py``, loaded as a module (it is a script, not a package)."""
    name = "_pwb_import_graph"
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # its dataclass looks its module up while being defined
    spec.loader.exec_module(mod)
    return mod


def _is_cli(name: str) -> bool:
    return name == CLI or name.startswith(CLI + ".")


def test_only_the_command_line_imports_pwb_cli():
    """No algorithm package (calibration, segmentation, tracking, pointing, reconstruction,
    output, ...) nor any other module outside ``pwb.cli`` imports the command line, at module
    level or inside a function: the data flows from the packages up to the CLI, never back."""
    _, edges = _graph().import_edges(PWB)
    offenders = [f"{e.path}:{e.lineno} {e.src} -> {e.dst}"
                 + (" (in a function)" if e.local else "")
                 for e in edges
                 if _is_cli(e.dst) and not _is_cli(e.src) and e.src not in ENTRY_POINTS]
    assert not offenders, ("only pwb.cli (and pwb/__main__.py) may import pwb.cli; move what "
                           "these need out of the CLI into the package it belongs to:\n  "
                           + "\n  ".join(offenders))


def test_command_line_code_lives_in_pwb_cli():
    """No ``cli.py`` / ``*_cli.py`` and no ``argparse`` outside the command-line package."""
    mods = _graph().package_modules(PWB)
    offenders = []
    for name, path in mods.items():
        if _is_cli(name) or name in ENTRY_POINTS:
            continue
        if path.stem == "cli" or path.stem.endswith("_cli"):
            offenders.append(f"{path.relative_to(REPO)}: a CLI module outside pwb/cli/")
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if "argparse" in names:
                offenders.append(f"{path.relative_to(REPO)}:{node.lineno} imports argparse")
    assert not offenders, ("command-line code belongs in pwb/cli/ (one module per command "
                           "group):\n  " + "\n  ".join(offenders))


def test_no_import_circle_in_pwb():
    found = _graph().circles(PWB)
    lines = []
    for comp, inside in found:
        lines.append(f"circle of {len(comp)}: {', '.join(comp)}")
        lines += [f"    {e.src} -> {e.dst} ({e.path}:{e.lineno}"
                  + (", in a function)" if e.local else ")") for e in inside]
    assert not found, ("import circles in pwb/ (a function-level import does not break one: "
                       "move the shared part to a module both can import):\n"
                       + "\n".join(lines))


def test_no_long_module_without_a_reason():
    offenders = []
    for path in sorted(PWB.rglob("*.py")):
        text = path.read_text()
        n = len(text.splitlines())
        if n <= MAX_LINES:
            continue
        doc = ast.get_docstring(ast.parse(text, filename=str(path))) or ""
        if not any(line.strip().startswith(LONG_MARKER) for line in doc.splitlines()):
            offenders.append(f"{path.relative_to(REPO)}: {n} lines")
    assert not offenders, (f"modules over {MAX_LINES} lines: split them, or say why at the top "
                           f"on a docstring line starting with {LONG_MARKER!r}:\n  "
                           + "\n  ".join(offenders))


def test_the_graph_reader_sees_every_kind_of_import(tmp_path):
    """The checks above are only as good as the graph: a small package with each import form."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "",
        "a.py": "from pkg.sub import b\n",                        # from-import of a module
        "sub/__init__.py": "",
        "sub/b.py": "def f():\n    from .. import c\n",           # relative, in a function
        "c.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.a\n"),
        "d.py": "import importlib\nimportlib.import_module('pkg.e')\n",
        "e.py": "from pkg.sub.b import f\n",                       # from-import of a name
    }
    for rel, src in files.items():
        (pkg / rel).write_text(src)
    g = _graph()
    _, edges = g.import_edges(pkg)
    got = {(e.src, e.dst, e.local) for e in edges}
    assert got == {("pkg.a", "pkg.sub", False), ("pkg.a", "pkg.sub.b", False),
                   ("pkg.sub.b", "pkg", True), ("pkg.sub.b", "pkg.c", True),
                   ("pkg.c", "pkg.a", False), ("pkg.d", "pkg.e", False),
                   ("pkg.e", "pkg.sub.b", False)}
    assert [comp for comp, _ in g.circles(pkg)] == [["pkg.a", "pkg.c", "pkg.sub.b"]]
