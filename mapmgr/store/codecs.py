"""How values become columns and back: image and point-cloud blobs, covariances, poses, payloads.

Images are stored as PNG or JPEG bytes (checked by their magic bytes when given encoded);
point clouds as zlib-compressed little-endian float32 xyz (codec ``zlib-float32-xyz``); a
covariance as the JSON list of its 9 entries; an event payload as sorted-key JSON.
"""
from __future__ import annotations

import json
import zlib
from typing import Any

import numpy as np

from mapmgr import posecov as pc
from mapmgr.store.errors import StoreError

IMAGE_MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "jpeg": b"\xff\xd8\xff"}
CLOUD_CODEC = "zlib-float32-xyz"


# --- images and clouds -----------------------------------------------------------------------
def encode_image(image: np.ndarray | bytes, fmt: str) -> bytes:
    """PNG/JPEG bytes of an image array (BGR or mono), or checked bytes as given."""
    if fmt not in IMAGE_MAGIC:
        raise StoreError(f"image format must be png or jpeg, got {fmt!r}")
    if isinstance(image, (bytes, bytearray, memoryview)):
        data = bytes(image)
        if not data.startswith(IMAGE_MAGIC[fmt]):
            raise StoreError(f"image bytes are not {fmt.upper()} (wrong magic bytes)")
        return data
    import cv2
    ok, buf = cv2.imencode(".png" if fmt == "png" else ".jpg", np.asarray(image))
    if not ok:
        raise StoreError(f"cannot encode an image of shape {np.asarray(image).shape} as {fmt}")
    return buf.tobytes()


def decode_image(data: bytes) -> np.ndarray:
    import cv2
    return cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)


def encode_cloud(xyz_m: np.ndarray) -> bytes:
    xyz = np.ascontiguousarray(np.asarray(xyz_m, dtype="<f4").reshape(-1, 3))
    return zlib.compress(xyz.tobytes(), 6)


def decode_cloud(data: bytes, n_points: int) -> np.ndarray:
    return np.frombuffer(zlib.decompress(data), dtype="<f4").reshape(n_points, 3).copy()


# --- poses, covariances, payloads ------------------------------------------------------------
def cov_json(cov) -> str:
    return json.dumps([float(v) for v in np.asarray(cov, dtype=np.float64).ravel()])


def cov_from_json(text: str | None) -> np.ndarray | None:
    return None if text is None else np.array(json.loads(text), dtype=np.float64).reshape(3, 3)


def pose_cols(p: pc.PoseCov | None) -> tuple:
    """The four columns (x, y, yaw, cov) of a pose; all NULL for no pose."""
    if p is None:
        return (None, None, None, None)
    return (float(p.mean[0]), float(p.mean[1]), float(p.mean[2]), cov_json(p.cov))


def pose_from_cols(x, y, yaw, cov_text) -> pc.PoseCov | None:
    if x is None:
        return None
    return pc.PoseCov(np.array([x, y, yaw]), cov_from_json(cov_text))


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (set, frozenset, tuple)):
        return list(v)
    raise TypeError(f"cannot store {type(v).__name__} in an event payload")


def payload_json(payload: dict[str, Any] | None) -> str:
    return json.dumps(payload or {}, default=_json_default, sort_keys=True)
