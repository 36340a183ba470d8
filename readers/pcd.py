"""Point-cloud files (PCL's PCD, and PLY) as ``PointCloud`` records.

Both formats are parsed here rather than through Open3D's readers, although Open3D's tensor API
(``o3d.t.io.read_point_cloud``) keeps fields such as ``intensity`` and ``ring``: on a bad file
Open3D returns points made of uninitialised memory (an ASCII PCD or PLY whose rows are short, a
truncated PLY), or an empty cloud, and says why only in a warning printed to stdout. A parser of
our own names the file, the line and what was expected, keeps every field, and allocates
nothing the file's size cannot back.

PCD: header, then ``DATA ascii``, ``binary`` or ``binary_compressed`` (LZF-compressed column by
column, as PCL writes it). PLY: ``readers/ply.py``. The file type is taken from the file's first
bytes, not its name. Non-finite points are dropped, as in every ``PointCloud``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from readers.core.errors import LogFormatError
from readers.ply import cast_column, read_ply_vertices
from readers.records import PointCloud

_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4",
          ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("U", 8): "<u8", ("I", 8): "<i8"}
_SCALAR_FIELDS = ("x", "y", "z", "intensity", "ring")


@dataclass(frozen=True)
class PcdLayout:
    dtype: np.dtype
    n_points: int
    width: int
    height: int
    data: str  # ascii | binary | binary_compressed
    header_lines: int  # lines before the data (ascii rows are numbered after them)


def read_cloud(path: str | Path, *, topic: str = "", stamp_ns: int = 0) -> PointCloud:
    """A PCD or PLY file as one ``PointCloud`` (frame id ``"cloud"``)."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            head = f.read(16)
    except OSError as e:
        raise LogFormatError(f"{p}: cannot read point cloud ({e.strerror})") from None
    if head.startswith(b"ply"):
        arr, width = read_ply_vertices(p)
        return cloud_record(arr, p, topic, stamp_ns, height=1, width=width)
    if head.startswith((b"#", b"VERSION", b"FIELDS")):
        return read_pcd(p, topic=topic, stamp_ns=stamp_ns)
    raise LogFormatError(f"{p}: not a PCD or PLY file (starts with {head[:8]!r})")


def read_pcd(path: str | Path, *, topic: str = "", stamp_ns: int = 0) -> PointCloud:
    p = Path(path)
    raw = p.read_bytes()
    header, body, n_lines = _split_header(raw, p)
    layout = pcd_layout(header, n_lines, p)
    if layout.data == "ascii":
        arr = _parse_ascii(body, layout, p)
    elif layout.data == "binary":
        arr = _parse_binary(body, layout, p)
    else:
        arr = _parse_compressed(body, layout, p)
    return cloud_record(arr, p, topic, stamp_ns, height=layout.height, width=layout.width)


def _split_header(raw: bytes, p: Path) -> tuple[dict[str, list[str]], bytes, int]:
    """Header keys → values, the bytes after the DATA line, and the number of header lines."""
    header: dict[str, list[str]] = {}
    pos = n_lines = 0
    while pos < len(raw):
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        line = raw[pos:end].decode("ascii", "replace").strip()
        pos, n_lines = end + 1, n_lines + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key.upper()] = vals
        if key.upper() == "DATA":
            return header, raw[pos:], n_lines
    raise LogFormatError(f"{p}: PCD header has no DATA line")


def _header_int(header, key: str, p: Path, default: int | None = None) -> int:
    vals = header.get(key)
    if not vals:
        if default is None:
            raise LogFormatError(f"{p}: PCD header has no {key} value")
        return default
    try:
        n = int(vals[0])
    except ValueError:
        raise LogFormatError(f"{p}: PCD header {key} {vals[0]!r} is not an integer") from None
    if n < 0:
        raise LogFormatError(f"{p}: PCD header {key} {n} is negative")
    return n


def pcd_layout(header: dict[str, list[str]], header_lines: int, p: Path) -> PcdLayout:
    """The point layout a PCD header declares, checked for consistency."""
    names = header.get("FIELDS") or []
    sizes, types = header.get("SIZE") or [], header.get("TYPE") or []
    counts = header.get("COUNT") or ["1"] * len(names)
    if not names or not len(names) == len(sizes) == len(types) == len(counts):
        raise LogFormatError(f"{p}: PCD header FIELDS, SIZE, TYPE and COUNT must list one value "
                             f"per field (got {len(names)}, {len(sizes)}, {len(types)}, "
                             f"{len(counts)})")
    width, height = _header_int(header, "WIDTH", p), _header_int(header, "HEIGHT", p, 1)
    n_points = _header_int(header, "POINTS", p, width * height)
    if n_points != width * height:
        raise LogFormatError(f"{p}: PCD header says POINTS {n_points} but WIDTH x HEIGHT is "
                             f"{width} x {height}")
    data = (header.get("DATA") or [""])[0].lower()
    if data not in ("ascii", "binary", "binary_compressed"):
        raise LogFormatError(f"{p}: unknown PCD DATA '{data}'; expected ascii, binary or "
                             f"binary_compressed")
    fields = [_field(i, *spec, p) for i, spec in enumerate(zip(names, sizes, types, counts))]
    try:
        dtype = np.dtype(fields)
    except ValueError as e:  # a field name given twice
        raise LogFormatError(f"{p}: PCD FIELDS {' '.join(names)} are not usable ({e})") from None
    return PcdLayout(dtype, n_points, width, height, data, header_lines)


def _field(i: int, name: str, size: str, typ: str, count: str, p: Path):
    base = _TYPES.get((typ.upper(), int(size) if size.isdigit() else -1))
    if base is None:
        raise LogFormatError(f"{p}: unsupported PCD field type {typ} of size {size} for "
                             f"'{name}'; expected F 4/8, I or U 1/2/4/8")
    if not count.isdigit() or int(count) < 1:
        raise LogFormatError(f"{p}: PCD COUNT {count!r} of field '{name}' is not a positive "
                             f"integer")
    name = name if name != "_" else f"_pad{i}"
    if name in _SCALAR_FIELDS and int(count) != 1:
        raise LogFormatError(f"{p}: PCD field '{name}' has COUNT {count}; expected 1")
    return (name, base, (int(count),)) if int(count) > 1 else (name, base)


def _values_per_point(dtype: np.dtype) -> int:
    return sum(int(np.prod(dtype[n].shape)) if dtype[n].shape else 1 for n in dtype.names)


def _parse_ascii(body: bytes, layout: PcdLayout, p: Path) -> np.ndarray:
    lines = body.decode("ascii", "replace").split("\n")
    rows = [(k, ln.split()) for k, ln in enumerate(lines) if ln.strip()][:layout.n_points]
    if len(rows) < layout.n_points:
        raise LogFormatError(f"{p}: {len(rows)} ascii rows, header says {layout.n_points}")
    width = _values_per_point(layout.dtype)
    flat = np.empty((layout.n_points, width), dtype=np.float64)
    for i, (k, vals) in enumerate(rows):
        where = f"{p}:{layout.header_lines + k + 1}: point {i + 1}"
        if len(vals) != width:
            raise LogFormatError(f"{where} has {len(vals)} values; the header's FIELDS and "
                                 f"COUNT need {width}")
        try:
            flat[i] = [float(v) for v in vals]
        except ValueError:
            raise LogFormatError(f"{where}: not a number in {' '.join(vals)[:60]!r}") from None
    return _columns(flat, layout.dtype, p)


def _columns(flat: np.ndarray, dtype: np.dtype, p: Path) -> np.ndarray:
    """Rows of numbers into the structured array (point = row)."""
    arr = np.zeros(len(flat), dtype=dtype)
    col = 0
    for name in dtype.names:
        sub = dtype[name]
        width = int(np.prod(sub.shape)) if sub.shape else 1
        vals = cast_column(flat[:, col:col + width], sub.base, f"{p}: field '{name}'")
        arr[name] = vals.reshape(arr[name].shape)
        col += width
    return arr


def _parse_binary(body: bytes, layout: PcdLayout, p: Path) -> np.ndarray:
    need = layout.n_points * layout.dtype.itemsize
    if len(body) < need:
        raise LogFormatError(f"{p}: truncated: {len(body)} data bytes, header says "
                             f"{layout.n_points} points of {layout.dtype.itemsize} bytes")
    return np.frombuffer(body, dtype=layout.dtype, count=layout.n_points)


def _parse_compressed(body: bytes, layout: PcdLayout, p: Path) -> np.ndarray:
    if len(body) < 8:
        raise LogFormatError(f"{p}: truncated: binary_compressed data needs an 8-byte size "
                             f"header, file has {len(body)} bytes after DATA")
    comp, uncomp = (int(v) for v in np.frombuffer(body[:8], "<u4"))
    need = layout.n_points * layout.dtype.itemsize
    if uncomp != need:
        raise LogFormatError(f"{p}: compressed PCD says {uncomp} bytes uncompressed; "
                             f"{layout.n_points} points of {layout.dtype.itemsize} bytes need "
                             f"{need}")
    if comp > len(body) - 8:
        raise LogFormatError(f"{p}: truncated: compressed PCD says {comp} bytes, file has "
                             f"{len(body) - 8}")
    try:
        out = lzf_decompress(body[8:8 + comp], uncomp)
    except LogFormatError as e:
        raise LogFormatError(f"{p}: {e}") from None
    arr = np.zeros(layout.n_points, dtype=layout.dtype)
    off = 0
    for name in layout.dtype.names:  # PCL stores the columns one after another
        sub = layout.dtype[name]
        nbytes = layout.n_points * sub.itemsize
        arr[name] = np.frombuffer(out[off:off + nbytes], dtype=sub.base).reshape(arr[name].shape)
        off += nbytes
    return arr


def lzf_decompress(src: bytes, out_len: int) -> bytes:
    """LibLZF decompression (the codec PCL's binary_compressed uses); a stream that reads past
    its end, refers before its start or grows past ``out_len`` is a ``LogFormatError``."""
    out = bytearray()
    i, n = 0, len(src)
    while i < n:
        ctrl = src[i]
        i += 1
        if ctrl < 32:  # literal run of ctrl+1 bytes
            if i + ctrl + 1 > n:
                raise LogFormatError("corrupt LZF data in compressed PCD (literal run past the end)")
            out += src[i:i + ctrl + 1]
            i += ctrl + 1
        else:
            length = ctrl >> 5
            if i + (length == 7) >= n:
                raise LogFormatError("corrupt LZF data in compressed PCD (back reference cut)")
            if length == 7:
                length += src[i]
                i += 1
            ref = len(out) - ((ctrl & 0x1F) << 8) - 1 - src[i]
            i += 1
            if ref < 0:
                raise LogFormatError("corrupt LZF data in compressed PCD (back reference before "
                                     "start)")
            _copy_back(out, ref, length + 2)
        if len(out) > out_len:
            break
    if len(out) != out_len:
        raise LogFormatError(f"compressed PCD: LZF gave {len(out)} bytes, header says {out_len}")
    return bytes(out)


def _copy_back(out: bytearray, ref: int, length: int) -> None:
    if ref + length <= len(out):  # no overlap with the bytes being written
        out += out[ref:ref + length]
        return
    for k in range(length):
        out.append(out[ref + k])


def cloud_record(arr: np.ndarray, p: Path, topic: str, stamp_ns: int, *, height: int,
                 width: int) -> PointCloud:
    """A structured array with x, y, z (and optional intensity, ring) as a ``PointCloud``."""
    names = arr.dtype.names or ()
    if not {"x", "y", "z"} <= set(names):
        raise LogFormatError(f"{p}: point cloud has no x y z fields (fields: {' '.join(names)})")
    xyz = np.column_stack([arr["x"], arr["y"], arr["z"]]).astype(np.float32)
    keep = np.isfinite(xyz).all(axis=1)
    inten = arr["intensity"].astype(np.float32)[keep] if "intensity" in names else None
    ring = _ring(arr["ring"][keep], p) if "ring" in names else None
    return PointCloud(topic, stamp_ns, stamp_ns, "cloud", np.ascontiguousarray(xyz[keep]),
                      inten, ring, height, width)


def _ring(ring: np.ndarray, p: Path) -> np.ndarray:
    ok = np.isfinite(ring) & (ring >= 0) & (ring <= np.iinfo(np.uint16).max)
    if not ok.all():
        raise LogFormatError(f"{p}: field 'ring' holds {ring[~ok][0]!r}; expected a laser ring "
                             f"number 0..65535")
    return ring.astype(np.uint16)
