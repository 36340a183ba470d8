"""The layering of ARCHITECTURE.md, checked: the import-linter contracts in ``.importlinter``, a
module import graph without a circle, and test modules that share helpers through ``tests/support/``
and fixtures through ``tests/conftest.py``, never by importing each other."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import grimp
import networkx as nx

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("readers", "mapmgr", "eapd", "exporters", "cli")


def test_import_linter_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    r = subprocess.run([str(lint), str(REPO / ".importlinter"), "--no-cache"], cwd=REPO,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "Contracts: " in r.stdout and " broken." in r.stdout  # the linter ran its contracts


def _module_graph() -> nx.DiGraph:
    g = grimp.build_graph(*PACKAGES, cache_dir=None)
    out = nx.DiGraph()
    for m in g.modules:
        out.add_node(m)
        for imported in g.find_modules_directly_imported_by(m):
            out.add_edge(m, imported)
    return out


def _circles(graph: nx.DiGraph) -> list[list[str]]:
    """Every set of modules that import each other round a circle (directly or through others)."""
    return sorted(sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1)


def test_the_import_graph_has_no_circle():
    assert _circles(_module_graph()) == []


def test_the_circle_finder_finds_a_planted_circle():
    g = nx.DiGraph([("a.x", "a.y"), ("a.y", "a.x"), ("a", "a.x"), ("a.x", "b")])
    assert _circles(g) == [["a.x", "a.y"]]


def _is_test_module(dotted: str) -> bool:
    parts = dotted.split(".")
    return parts[0] == "tests" and any(p.startswith("test_") or p == "conftest" for p in parts[1:])


def _imports_of_test_modules(source: str) -> list[str]:
    """The test modules and conftest (``tests.test_*``, ``tests.conftest``) that ``source``'s import
    statements name, also as ``from tests import test_x`` or relatively (read as inside ``tests``)."""
    bad = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            bad.update(a.name for a in node.names if _is_test_module(a.name))
        elif isinstance(node, ast.ImportFrom):
            module = "tests" + (f".{node.module}" if node.module else "") if node.level else node.module or ""
            if _is_test_module(module):
                bad.add(module)
            else:
                bad.update(f"{module}.{a.name}" for a in node.names if _is_test_module(f"{module}.{a.name}"))
    return sorted(bad)


def test_no_test_module_imports_another_test_module_or_conftest():
    files = sorted((REPO / "tests").glob("test_*.py")) + sorted((REPO / "tests" / "support").glob("*.py"))
    found = {p.relative_to(REPO).as_posix(): _imports_of_test_modules(p.read_text()) for p in files}
    assert len(found) > 40  # the globs found the test modules
    assert {name: bad for name, bad in found.items() if bad} == {}


def test_the_test_import_finder_finds_planted_imports():
    planted = ("import numpy\nfrom tests.support.roslogs import Msg\nfrom tests.test_replay import small_log\n"
               "import tests.conftest\nfrom tests import test_slam_world\nfrom .conftest import REPO\n"
               "def f():\n    from tests.test_x import y\n")
    assert _imports_of_test_modules(planted) == ["tests.conftest", "tests.test_replay",
                                                  "tests.test_slam_world", "tests.test_x"]
