"""Point-cloud files (PCL's PCD, and PLY) as ``PointCloud`` records.

PCD is parsed directly (header, then ``DATA ascii``, ``binary`` or ``binary_compressed``, the
latter LZF-compressed column by column as PCL writes it), so that fields such as ``intensity``
and ``ring`` survive, which open3d's reader drops. PLY goes through open3d (x, y, z only).
The file type is taken from the file's first bytes, not its name. Non-finite points are dropped,
as in every ``PointCloud``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from readers.core.errors import LogFormatError
from readers.records import PointCloud

_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4",
          ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("U", 8): "<u8", ("I", 8): "<i8"}


def read_cloud(path: str | Path, *, topic: str = "", stamp_ns: int = 0) -> PointCloud:
    """A PCD or PLY file as one ``PointCloud`` (frame id ``"cloud"``)."""
    p = Path(path)
    try:
        head = p.open("rb").read(16)
    except OSError as e:
        raise LogFormatError(f"{p}: cannot read point cloud ({e.strerror})") from None
    if head.startswith(b"ply"):
        return _read_ply(p, topic, stamp_ns)
    if head.startswith(b"#") or head.startswith(b"VERSION") or head.startswith(b"FIELDS"):
        return read_pcd(p, topic=topic, stamp_ns=stamp_ns)
    raise LogFormatError(f"{p}: not a PCD or PLY file (starts with {head[:8]!r})")


def read_pcd(path: str | Path, *, topic: str = "", stamp_ns: int = 0) -> PointCloud:
    p = Path(path)
    raw = p.read_bytes()
    header, body = _split_header(raw, p)
    dtype, n_points = _dtype(header, p)
    data = header["DATA"][0].lower()
    if data == "ascii":
        arr = _parse_ascii(body, dtype, n_points, p)
    elif data == "binary":
        if len(body) < n_points * dtype.itemsize:
            raise LogFormatError(f"{p}: truncated: {len(body)} data bytes, header says "
                                 f"{n_points} points of {dtype.itemsize} bytes")
        arr = np.frombuffer(body, dtype=dtype, count=n_points)
    elif data == "binary_compressed":
        arr = _parse_compressed(body, dtype, n_points, p)
    else:
        raise LogFormatError(f"{p}: unknown PCD DATA '{data}'; expected ascii, binary or "
                             f"binary_compressed")
    return _to_record(arr, header, topic, stamp_ns, p)


def _split_header(raw: bytes, p: Path):
    header: dict[str, list[str]] = {}
    pos = 0
    while pos < len(raw):
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        line = raw[pos:end].decode("ascii", "replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key.upper()] = vals
        if key.upper() == "DATA":
            return header, raw[pos:]
    raise LogFormatError(f"{p}: PCD header has no DATA line")


def _dtype(header, p: Path):
    try:
        names, sizes, types = header["FIELDS"], header["SIZE"], header["TYPE"]
        counts = header.get("COUNT", ["1"] * len(names))
        n_points = int(header.get("POINTS", [int(header["WIDTH"][0]) * int(header["HEIGHT"][0])])[0])
    except (KeyError, ValueError) as e:
        raise LogFormatError(f"{p}: PCD header incomplete or invalid ({e})") from None
    fields = []
    for i, (name, size, typ, cnt) in enumerate(zip(names, sizes, types, counts)):
        base = _TYPES.get((typ.upper(), int(size)))
        if base is None:
            raise LogFormatError(f"{p}: unsupported PCD field type {typ}{size} for '{name}'")
        name = name if name != "_" else f"_pad{i}"
        fields.append((name, base, (int(cnt),)) if int(cnt) > 1 else (name, base))
    return np.dtype(fields), n_points


def _parse_ascii(body: bytes, dtype, n_points, p: Path):
    rows = [ln.split() for ln in body.decode("ascii", "replace").splitlines() if ln.strip()]
    if len(rows) < n_points:
        raise LogFormatError(f"{p}: {len(rows)} ascii rows, header says {n_points}")
    flat = np.array([[float(v) for v in r] for r in rows[:n_points]], dtype=np.float64)
    arr = np.zeros(n_points, dtype=dtype)
    col = 0
    for name in dtype.names:
        width = int(np.prod(dtype[name].shape)) if dtype[name].shape else 1
        vals = flat[:, col:col + width]
        arr[name] = vals.reshape(arr[name].shape)
        col += width
    return arr


def _parse_compressed(body: bytes, dtype, n_points, p: Path):
    comp, uncomp = np.frombuffer(body[:8], "<u4")
    out = lzf_decompress(body[8:8 + int(comp)], int(uncomp))
    # PCL stores the columns one after another (structure of arrays)
    arr = np.zeros(n_points, dtype=dtype)
    off = 0
    for name in dtype.names:
        sub = dtype[name]
        nbytes = n_points * sub.itemsize
        arr[name] = np.frombuffer(out[off:off + nbytes], dtype=sub.base,
                                  count=n_points * max(1, int(np.prod(sub.shape)))).reshape(arr[name].shape)
        off += nbytes
    if off != len(out):
        raise LogFormatError(f"{p}: compressed PCD holds {len(out)} bytes, fields need {off}")
    return arr


def lzf_decompress(src: bytes, out_len: int) -> bytes:
    """LibLZF decompression (the codec PCL's binary_compressed uses)."""
    out = bytearray()
    i = 0
    while i < len(src):
        ctrl = src[i]
        i += 1
        if ctrl < 32:  # literal run of ctrl+1 bytes
            out += src[i:i + ctrl + 1]
            i += ctrl + 1
            continue
        length = ctrl >> 5
        ref = len(out) - ((ctrl & 0x1F) << 8) - 1
        if length == 7:
            length += src[i]
            i += 1
        ref -= src[i]
        i += 1
        if ref < 0:
            raise LogFormatError("corrupt LZF data in compressed PCD (back reference before start)")
        for k in range(length + 2):
            out.append(out[ref + k])
    if len(out) != out_len:
        raise LogFormatError(f"compressed PCD: LZF gave {len(out)} bytes, header says {out_len}")
    return bytes(out)


def _to_record(arr, header, topic, stamp_ns, p: Path) -> PointCloud:
    names = arr.dtype.names
    if not {"x", "y", "z"} <= set(names):
        raise LogFormatError(f"{p}: PCD has no x y z fields (fields: {' '.join(names)})")
    xyz = np.column_stack([arr["x"], arr["y"], arr["z"]]).astype(np.float32)
    keep = np.isfinite(xyz).all(axis=1)
    inten = arr["intensity"].astype(np.float32)[keep] if "intensity" in names else None
    ring = arr["ring"].astype(np.uint16)[keep] if "ring" in names else None
    width = int(header.get("WIDTH", [len(arr)])[0])
    height = int(header.get("HEIGHT", [1])[0])
    return PointCloud(topic, stamp_ns, stamp_ns, "cloud", np.ascontiguousarray(xyz[keep]),
                      inten, ring, height, width)


def _read_ply(p: Path, topic, stamp_ns) -> PointCloud:
    import open3d as o3d

    pc = o3d.io.read_point_cloud(str(p), format="ply")
    xyz = np.asarray(pc.points, dtype=np.float32)
    if xyz.size == 0:
        raise LogFormatError(f"{p}: PLY file holds no points")
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    return PointCloud(topic, stamp_ns, stamp_ns, "cloud", np.ascontiguousarray(xyz), None, None,
                      1, len(xyz))
