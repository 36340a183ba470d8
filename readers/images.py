"""sensor_msgs Image / CompressedImage → ``Image`` or ``DepthImage`` (numpy, no per-pixel Python).

Colour images become BGR uint8 [H,W,3]; mono8 stays uint8 [H,W], mono16 uint16 [H,W]. Depth
images (16UC1 millimetres, 32FC1 metres, and the ``compressedDepth`` PNG transport) become float32
metres with NaN where there is no reading (0, NaN or ±inf in the source). A CompressedImage
whose payload is JPEG becomes a ``JpegImage`` that keeps those bytes, so that storing the image
again (a link point's images in the workspace) keeps exactly the pixels the replay compared.
"""
from __future__ import annotations

import struct

import cv2
import numpy as np

from readers.core.errors import LogFormatError
from readers.records import DepthImage, Image, JpegImage

DEPTH_ENCODINGS = ("16UC1", "32FC1")
JPEG_MAGIC = b"\xff\xd8\xff"  # a CompressedImage whose payload is JPEG (by its bytes, not its format string)
# encoding → (numpy kind, channels)
RAW_LAYOUTS = {
    "rgb8": ("u1", 3), "bgr8": ("u1", 3), "rgba8": ("u1", 4), "bgra8": ("u1", 4),
    "mono8": ("u1", 1), "8UC1": ("u1", 1), "8UC3": ("u1", 3),
    "mono16": ("u2", 1), "16UC1": ("u2", 1), "32FC1": ("f4", 1),
}


def is_depth_encoding(encoding: str) -> bool:
    return encoding in DEPTH_ENCODINGS


def is_compressed_depth(fmt: str) -> bool:
    return "compresseddepth" in fmt.lower()


def raw_array(data, *, height: int, width: int, step: int, encoding: str,
              big_endian: bool) -> np.ndarray:
    """The pixel array of a raw Image, row padding removed, native byte order."""
    if encoding not in RAW_LAYOUTS:
        raise ValueError(f"unsupported image encoding {encoding!r} (supported: "
                         f"{', '.join(RAW_LAYOUTS)})")
    kind, channels = RAW_LAYOUTS[encoding]
    dtype = np.dtype(kind).newbyteorder(">" if big_endian else "<")
    row_bytes = width * channels * dtype.itemsize
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if step < row_bytes or buf.size < step * (height - 1) + row_bytes:
        raise ValueError(f"{encoding} image {width}x{height} needs step >= {row_bytes} and "
                         f"{step * height} bytes; has step {step}, {buf.size} bytes")
    if buf.size < step * height:
        buf = np.concatenate([buf, np.zeros(step * height - buf.size, np.uint8)])
    rows = buf[: step * height].reshape(height, step)[:, :row_bytes]
    arr = np.ascontiguousarray(rows).view(dtype).reshape(height, width, channels)
    arr = arr.astype(dtype.newbyteorder("="), copy=False)
    return arr[:, :, 0] if channels == 1 else arr


def to_bgr(arr: np.ndarray, encoding: str) -> tuple[np.ndarray, str]:
    """Colour → BGR uint8; mono stays as it is. Returns (pixels, encoding after conversion)."""
    if encoding in ("rgb8",):
        return np.ascontiguousarray(arr[:, :, ::-1]), "bgr8"
    if encoding == "rgba8":
        return np.ascontiguousarray(arr[:, :, 2::-1]), "bgr8"
    if encoding == "bgra8":
        return np.ascontiguousarray(arr[:, :, :3]), "bgr8"
    if encoding in ("bgr8", "8UC3"):
        return arr, "bgr8"
    if arr.dtype == np.uint16:
        return arr, "mono16"
    return arr, "mono8"


def depth_metres(arr: np.ndarray, encoding: str) -> np.ndarray:
    """16UC1 millimetres or 32FC1 metres → float32 metres, NaN where there is no reading."""
    if encoding == "16UC1":
        depth = arr.astype(np.float32) * np.float32(0.001)
        depth[arr == 0] = np.nan
        return depth
    depth = arr.astype(np.float32, copy=True)
    depth[~np.isfinite(depth) | (depth <= 0.0)] = np.nan
    return depth


def decode_compressed(data, fmt: str) -> tuple[np.ndarray, str] | np.ndarray:
    """cv2.imdecode of a CompressedImage payload: (pixels, encoding), BGR for colour."""
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"cv2.imdecode could not decode {buf.size} bytes of format {fmt!r}")
    if img.ndim == 3 and img.shape[2] == 4:
        img = np.ascontiguousarray(img[:, :, :3])
    if img.ndim == 3:
        return img, "bgr8"
    return img, ("mono16" if img.dtype == np.uint16 else "mono8")


def decode_compressed_depth(data, fmt: str) -> np.ndarray:
    """image_transport's compressedDepth: a 12-byte config header, then a PNG.

    16UC1: the PNG holds millimetres. 32FC1: the PNG holds quantised inverse depth,
    depth = depthQuantA / (value - depthQuantB), 0 meaning no reading.
    """
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if buf.size <= 12:
        raise ValueError(f"compressedDepth payload of {buf.size} bytes has no image")
    _, quant_a, quant_b = struct.unpack("<iff", buf[:12].tobytes())
    png = cv2.imdecode(buf[12:], cv2.IMREAD_UNCHANGED)
    if png is None or png.dtype != np.uint16:
        raise ValueError(f"compressedDepth payload of format {fmt!r} holds no 16-bit PNG")
    if fmt.split(";")[0].strip() == "32FC1":
        depth = np.full(png.shape, np.nan, dtype=np.float32)
        ok = png != 0
        depth[ok] = quant_a / (png[ok].astype(np.float32) - quant_b)
        return depth_metres(depth, "32FC1")
    return depth_metres(png, "16UC1")


def _fail(topic: str, log_time_ns: int, exc: Exception) -> LogFormatError:
    return LogFormatError(f"topic {topic} at log time {log_time_ns} ns: bad image: {exc}")


def raw_image(msg, topic: str, log_time_ns: int, stamp_ns: int, frame_id: str):
    try:
        arr = raw_array(msg.data, height=int(msg.height), width=int(msg.width),
                        step=int(msg.step), encoding=msg.encoding,
                        big_endian=bool(msg.is_bigendian))
    except ValueError as exc:
        raise _fail(topic, log_time_ns, exc) from None
    if is_depth_encoding(msg.encoding):
        return DepthImage(topic, stamp_ns, log_time_ns, frame_id, depth_metres(arr, msg.encoding))
    pixels, enc = to_bgr(arr, msg.encoding)
    return Image(topic, stamp_ns, log_time_ns, frame_id, pixels, enc)


def compressed_image(msg, topic: str, log_time_ns: int, stamp_ns: int, frame_id: str):
    try:
        if is_compressed_depth(msg.format):
            return DepthImage(topic, stamp_ns, log_time_ns, frame_id,
                              decode_compressed_depth(msg.data, msg.format))
        pixels, enc = decode_compressed(msg.data, msg.format)
    except ValueError as exc:
        raise _fail(topic, log_time_ns, exc) from None
    data = bytes(msg.data[:3])
    if data == JPEG_MAGIC:  # the bytes themselves kept: whoever stores the image again stores these
        return JpegImage(topic, stamp_ns, log_time_ns, frame_id, pixels, enc, jpeg=bytes(msg.data))
    return Image(topic, stamp_ns, log_time_ns, frame_id, pixels, enc)
