"""PointCloud2 → ``PointCloud``, vectorised: any field layout, offsets, endianness, padding.

The fields x, y, z (and intensity, ring when present) are read through one numpy structured
dtype built from the message's own field table, so point_step padding, unusual offsets, big-endian
data, row_step padding and organised (height > 1) clouds need no per-point Python. Points with a
non-finite coordinate are dropped.
"""
from __future__ import annotations

import numpy as np

from readers.core.errors import LogFormatError
from readers.records import PointCloud

# sensor_msgs/PointField datatype constants → numpy scalar kinds
POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
WANTED_FIELDS = ("x", "y", "z", "intensity", "ring")


def field_dtype(fields: list[tuple[str, int, int]], point_step: int, big_endian: bool) -> np.dtype:
    """A structured dtype over one point: the wanted fields at their offsets, itemsize point_step.

    ``fields`` are (name, offset, datatype) triples from the message.
    """
    order = ">" if big_endian else "<"
    names, formats, offsets = [], [], []
    for name, offset, datatype in fields:
        if name not in WANTED_FIELDS or name in names:
            continue
        kind = POINTFIELD_DTYPES.get(int(datatype))
        if kind is None:
            raise ValueError(f"field {name!r} has unknown PointField datatype {datatype}")
        size = np.dtype(kind).itemsize
        if offset < 0 or offset + size > point_step:
            raise ValueError(f"field {name!r} at offset {offset} (+{size} bytes) does not fit "
                             f"point_step {point_step}")
        names.append(name)
        formats.append(order + kind if size > 1 else kind)
        offsets.append(int(offset))
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": int(point_step)})


def _rows(data: np.ndarray, height: int, width: int, point_step: int, row_step: int) -> np.ndarray:
    """The cloud's bytes without row padding, as a contiguous uint8 buffer."""
    need_row = width * point_step
    if row_step < need_row:
        raise ValueError(f"row_step {row_step} is smaller than width*point_step {need_row}")
    if data.size < height * row_step - (row_step - need_row):
        raise ValueError(f"data holds {data.size} bytes, {height} rows of {row_step} need "
                         f"{height * row_step}")
    if row_step == need_row:
        return data[: height * need_row]
    padded = np.zeros(height * row_step, dtype=np.uint8)
    padded[: data.size] = data[: height * row_step]
    return np.ascontiguousarray(padded.reshape(height, row_step)[:, :need_row]).reshape(-1)


def decode_points(data, fields, *, height: int, width: int, point_step: int, row_step: int,
                  big_endian: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(xyz float32[N,3], intensity float32[N] | None, ring uint16[N] | None), finite points only."""
    dtype = field_dtype(fields, point_step, big_endian)
    missing = [c for c in ("x", "y", "z") if c not in dtype.names]
    if missing:
        raise ValueError(f"cloud has no field(s) {', '.join(missing)}")
    raw = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    buf = _rows(raw.view(np.uint8).reshape(-1), height, width, point_step, row_step)
    pts = np.frombuffer(buf, dtype=dtype, count=height * width)
    xyz = np.empty((pts.shape[0], 3), dtype=np.float32)
    xyz[:, 0], xyz[:, 1], xyz[:, 2] = pts["x"], pts["y"], pts["z"]
    keep = np.isfinite(xyz).all(axis=1)
    all_kept = bool(keep.all())
    if not all_kept:
        xyz = xyz[keep]
    intensity = ring = None
    if "intensity" in dtype.names:
        intensity = pts["intensity"].astype(np.float32)
        intensity = intensity if all_kept else intensity[keep]
    if "ring" in dtype.names:
        ring = pts["ring"].astype(np.uint16)
        ring = ring if all_kept else ring[keep]
    return xyz, intensity, ring


def pointcloud2(msg, topic: str, log_time_ns: int, stamp_ns: int, frame_id: str) -> PointCloud:
    fields = [(f.name, f.offset, f.datatype) for f in msg.fields]
    try:
        xyz, intensity, ring = decode_points(
            msg.data, fields, height=int(msg.height), width=int(msg.width),
            point_step=int(msg.point_step), row_step=int(msg.row_step),
            big_endian=bool(msg.is_bigendian))
    except ValueError as exc:
        raise LogFormatError(f"topic {topic} at log time {log_time_ns} ns: bad PointCloud2: "
                             f"{exc}") from None
    return PointCloud(topic, stamp_ns, log_time_ns, frame_id, xyz, intensity, ring,
                      int(msg.height), int(msg.width))
