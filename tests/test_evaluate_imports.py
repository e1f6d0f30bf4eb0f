"""Module structure of ``skysentry.evaluate``: no import cycle between its modules (report ↔ runner was
one), and the thresholds-file loader imports nothing of the evaluator."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "python" / "skysentry" / "evaluate"


def _imports(path: Path) -> set[str]:
    """Sibling modules imported anywhere in ``path`` (functions included), except under TYPE_CHECKING."""
    tree = ast.parse(path.read_text())
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip |= {id(n) for b in node.body for n in ast.walk(b)}
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and id(node) not in skip and node.level == 1:
            if node.module:
                out.add(node.module.split(".")[0])
            else:
                out |= {a.name for a in node.names}
    return out


def test_no_import_cycle_inside_evaluate():
    graph = {p.stem: _imports(p) for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert "runner" not in graph["report"] and "report" in graph["runner"]
    state: dict[str, int] = {}

    def visit(n: str, path: list[str]) -> None:
        state[n] = 1
        for m in sorted(graph.get(n, ())):
            if m not in graph:
                continue
            assert state.get(m) != 1, "import cycle: " + " → ".join([*path, n, m])
            if m not in state:
                visit(m, [*path, n])
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [])


def test_thresholds_loader_does_not_import_the_evaluator():
    code = (
        "import sys, skysentry.detect.thresholds_file as t; "
        "bad = [m for m in sys.modules if m.startswith('skysentry.evaluate') or m.startswith('matplotlib')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
