"""The seam: pwb depends on the device protocols alone, never on twin or drivers."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PWB = Path(__file__).resolve().parents[2] / "pwb"


def test_no_pwb_module_imports_twin_or_drivers():
    offenders = []
    for path in PWB.rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module"
                  and node.args and isinstance(node.args[0], ast.Constant)):
                names = [str(node.args[0].value)]
            offenders += [f"{path.name}:{node.lineno} {n}" for n in names
                          if n.split(".")[0] in ("twin", "drivers")]
    assert not offenders, f"pwb must not import twin/drivers: {offenders}"


def test_importing_every_pwb_module_loads_neither():
    mods = [f"pwb.{p.stem}" for p in PWB.glob("*.py") if p.stem not in ("__init__", "__main__")]
    code = ("import importlib, sys\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('twin', 'drivers')]\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
