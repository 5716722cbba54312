"""The pointing stage is a one-way pipeline of views: no import circle, geometry reads no image."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[3] / "pwb" / "pointing"


def _graph() -> dict[str, set[str]]:
    """Module -> the pwb.pointing modules it imports (anywhere in its body)."""
    g = {}
    for p in PKG.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(p.read_text())):
            names = ([node.module] if isinstance(node, ast.ImportFrom) and node.module
                     else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            deps |= {n.split(".")[2] for n in names if n.startswith("pwb.pointing.")}
        g[p.stem] = deps
    return g


def test_no_import_circle_in_pointing():
    g = _graph()
    done, active = set(), []

    def visit(m):
        assert m not in active, f"import circle: {' -> '.join(active[active.index(m):] + [m])}"
        if m in done:
            return
        active.append(m)
        for d in g.get(m, ()):
            visit(d)
        active.pop()
        done.add(m)

    for m in g:
        visit(m)


def test_triangulation_calls_no_image_analysis():
    g = _graph()
    assert not g["triangulation"] & {"border", "shadow_view", "side_view", "tracker"}
    assert not g["side_view"] & {"triangulation", "tracker", "shadow_view"}
    assert not g["shadow_view"] & {"triangulation", "tracker", "side_view"}
