"""The layering of ARCHITECTURE.md, checked: the import-linter contracts in ``.importlinter`` and a
module import graph without a circle."""
from __future__ import annotations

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
