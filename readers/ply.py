"""The vertices of a PLY file (ascii, binary little or big endian) as a structured array.

Only the ``vertex`` element is read, with every scalar property it has (x, y, z, and
intensity, ring or colours when present); elements after it are ignored. Elements before it are
skipped, which a binary file allows only when their properties have a fixed size. Why not
Open3D's reader: see ``readers/pcd.py``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from readers.core.errors import LogFormatError

_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
          "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
          "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
          "float64": "f8"}
_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}


@dataclass
class Element:
    name: str
    count: int
    props: list[tuple[str, str]]  # (name, numpy type) of scalar properties
    has_lists: bool = False
    line: int = 0  # header line that declared it


def read_ply_vertices(path: Path) -> tuple[np.ndarray, int]:
    """(vertices as a structured array, number of vertices) of the PLY file at ``path``."""
    raw = path.read_bytes()
    fmt, elements, body, n_lines = _header(raw, path)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise LogFormatError(f"{path}: PLY file has no 'vertex' element")
    if not vertex.props or vertex.has_lists:
        raise LogFormatError(f"{path}:{vertex.line}: PLY 'vertex' element needs scalar "
                             f"properties (x, y, z, ...) and no lists")
    before = elements[:elements.index(vertex)]
    if fmt == "ascii":
        arr = _ascii_vertices(body, before, vertex, n_lines, path)
    else:
        arr = _binary_vertices(body, before, vertex, _FORMATS[fmt], path)
    return arr, vertex.count


def _header(raw: bytes, path: Path):
    end = raw.find(b"end_header")
    if end < 0:
        raise LogFormatError(f"{path}: PLY header has no 'end_header' line")
    nl = raw.find(b"\n", end)
    body = raw[nl + 1:] if nl >= 0 else b""
    lines = raw[:end].decode("ascii", "replace").splitlines()
    fmt, elements = None, []
    for n, line in enumerate(lines, 1):
        words = line.split()
        if not words or words[0] in ("ply", "comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = _format(words, n, path)
        elif words[0] == "element":
            elements.append(_element(words, n, path))
        elif words[0] == "property":
            if not elements:
                raise LogFormatError(f"{path}:{n}: PLY property before any element")
            _property(elements[-1], words, n, path)
        else:
            raise LogFormatError(f"{path}:{n}: unknown PLY header line {line.strip()[:40]!r}")
    if fmt is None:
        raise LogFormatError(f"{path}: PLY header has no 'format' line")
    return fmt, elements, body, len(lines) + 1


def _format(words: list[str], n: int, path: Path) -> str:
    if len(words) < 2 or words[1] not in _FORMATS:
        raise LogFormatError(f"{path}:{n}: PLY format {' '.join(words[1:])[:40]!r}; expected "
                             f"{', '.join(_FORMATS)}")
    return words[1]


def _element(words: list[str], n: int, path: Path) -> Element:
    if len(words) != 3 or not words[2].isdigit():
        raise LogFormatError(f"{path}:{n}: expected 'element NAME COUNT', got "
                             f"{' '.join(words)[:60]!r}")
    return Element(words[1], int(words[2]), [], line=n)


def _property(element: Element, words: list[str], n: int, path: Path) -> None:
    if len(words) == 5 and words[1] == "list" and words[2] in _TYPES and words[3] in _TYPES:
        element.has_lists = True
        return
    if len(words) != 3 or words[1] not in _TYPES:
        raise LogFormatError(f"{path}:{n}: expected 'property TYPE NAME' with TYPE one of "
                             f"{', '.join(sorted(_TYPES))}; got {' '.join(words)[:60]!r}")
    if words[2] in (name for name, _ in element.props):
        raise LogFormatError(f"{path}:{n}: PLY property '{words[2]}' declared twice")
    element.props.append((words[2], _TYPES[words[1]]))


def _ascii_vertices(body: bytes, before: list[Element], vertex: Element, header_lines: int,
                    path: Path) -> np.ndarray:
    lines = body.decode("ascii", "replace").split("\n")
    first = sum(e.count for e in before)
    rows = lines[first:first + vertex.count]
    if len(rows) < vertex.count:
        raise LogFormatError(f"{path}: truncated: {max(len(rows), 0)} vertex lines, header "
                             f"says {vertex.count}")
    width = len(vertex.props)
    flat = np.empty((vertex.count, width), dtype=np.float64)
    for i, line in enumerate(rows):
        vals = line.split()
        where = f"{path}:{header_lines + first + i + 1}: vertex {i + 1}"
        if len(vals) != width:
            raise LogFormatError(f"{where} has {len(vals)} values; the header declares {width} "
                                 f"properties")
        try:
            flat[i] = [float(v) for v in vals]
        except ValueError:
            raise LogFormatError(f"{where}: not a number in {line.strip()[:60]!r}") from None
    arr = np.zeros(vertex.count, dtype=[(name, t) for name, t in vertex.props])
    for k, (name, t) in enumerate(vertex.props):
        arr[name] = cast_column(flat[:, k], np.dtype(t), f"{path}: vertex property '{name}'")
    return arr


def cast_column(vals: np.ndarray, dtype: np.dtype, where: str) -> np.ndarray:
    """Text values as ``dtype``, refusing what an integer type cannot hold (NaN, out of range,
    which numpy would wrap silently)."""
    if dtype.kind in "iu" and vals.size:  # (an empty cloud has nothing to check: found by fuzzing)
        info = np.iinfo(dtype)
        rows = vals.reshape(len(vals), -1)
        bad = ~(np.isfinite(rows) & (rows >= info.min) & (rows <= info.max))
        if bad.any():
            i = int(np.argmax(bad.any(axis=1)))
            raise LogFormatError(f"{where}: value {float(rows[i][bad[i]][0])!r} of row {i + 1} "
                                 f"does not fit its type {dtype.name}")
    return vals.astype(dtype)


def _binary_vertices(body: bytes, before: list[Element], vertex: Element, order: str,
                     path: Path) -> np.ndarray:
    offset = 0
    for e in before:
        if e.has_lists:
            raise LogFormatError(f"{path}:{e.line}: binary PLY element '{e.name}' with list "
                                 f"properties before 'vertex' cannot be skipped; write the "
                                 f"vertices first")
        offset += e.count * np.dtype([(n, order + t) for n, t in e.props]).itemsize
    dtype = np.dtype([(name, order + t) for name, t in vertex.props])
    need = offset + vertex.count * dtype.itemsize
    if len(body) < need:
        raise LogFormatError(f"{path}: truncated: {len(body)} data bytes, the header's "
                             f"elements need {need}")
    return np.frombuffer(body, dtype=dtype, count=vertex.count, offset=offset)
