"""The format registry of ``readers.open``: every registered module simply imports; a broken
one raises instead of silently leaving the registry."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

from readers import open as open_mod
from readers.core.errors import LogFormatError

CORRIDOR = Path(__file__).resolve().parent.parent / "sample_logs" / "corridor.yaml"


def test_a_registered_module_that_is_missing_raises(monkeypatch, tmp_path):
    monkeypatch.setitem(open_mod.FORMATS, "lost", ("readers.no_such_format_module", "LostReader"))
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a log at all")
    with pytest.raises(ModuleNotFoundError, match="no_such_format_module"):
        open_mod.detect_format(junk)


def test_a_registered_module_that_fails_inside_raises(monkeypatch, tmp_path):
    (tmp_path / "half_built_reader.py").write_text("import no_such_dependency_of_a_reader\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "half_built_reader", raising=False)
    # registered first, so even a file another format recognises reaches it
    monkeypatch.setattr(open_mod, "FORMATS", {"half": ("half_built_reader", "HalfReader"),
                                              **open_mod.FORMATS})
    with pytest.raises(ModuleNotFoundError, match="no_such_dependency_of_a_reader"):
        open_mod.detect_format(CORRIDOR)


def test_every_registered_format_imports_and_sniffs(tmp_path):
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"not a log at all")
    for name, (module, cls) in open_mod.FORMATS.items():
        mod = importlib.import_module(module)
        assert callable(mod.sniff) and isinstance(getattr(mod, cls), type), name
        assert mod.sniff(junk) is False, name
    with pytest.raises(LogFormatError, match="not a log mapmgr can read"):
        open_mod.detect_format(junk)
    assert open_mod.detect_format(CORRIDOR) == "sim"
