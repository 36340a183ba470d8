"""TUM trajectories: one line per pose, ``t x y z qx qy qz qw`` (seconds, metres), readable by
evo. 2D poses are written with z = 0 and a yaw-only quaternion."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from readers.core.config import not_text
from readers.core.errors import MapmgrError
from readers.core.geometry import quat_from_yaw, yaw_from_quat


class TrajectoryFileError(MapmgrError):
    """A TUM trajectory file cannot be read or written."""


def write_tum(path: str | Path, stamps_ns: np.ndarray, poses: np.ndarray, *, overwrite: bool = False) -> Path:
    p = Path(path)
    if p.exists() and not overwrite:
        raise TrajectoryFileError(f"{p} exists; refusing to overwrite")
    lines = []
    for t, (x, y, yaw) in zip(np.asarray(stamps_ns, dtype=np.int64), np.asarray(poses, dtype=np.float64)):
        q = quat_from_yaw(yaw)
        sec, ns = divmod(int(t), 1_000_000_000)
        lines.append(f"{sec}.{ns:09d} {x:.6f} {y:.6f} 0.000000 {q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}")
    p.write_text("\n".join(lines) + "\n")
    return p


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Times in seconds (float64[N]) and (x, y, yaw) poses (float64[N,3])."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise TrajectoryFileError(f"{p}: cannot read trajectory ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise TrajectoryFileError(not_text(p, e, "a TUM trajectory (text lines "
                                              "'t x y z qx qy qz qw')")) from None
    t, poses = [], []
    for n, line in enumerate(text.splitlines(), 1):
        f = line.split()
        if not f or f[0].startswith("#"):
            continue
        if len(f) != 8:
            raise TrajectoryFileError(f"{p}:{n}: expected 't x y z qx qy qz qw', got {len(f)} fields")
        try:
            v = [float(x) for x in f]
        except ValueError:
            raise TrajectoryFileError(f"{p}:{n}: not a number in {line.strip()!r}") from None
        t.append(v[0])
        poses.append([v[1], v[2], yaw_from_quat(v[4:8])])
    if not t:
        raise TrajectoryFileError(f"{p}: no poses in the file")
    return np.asarray(t), np.asarray(poses)
