"""JPEG images from the simulator: an ``Image`` record that also carries its JPEG bytes.

A camera in a recording delivers JPEG (``sensor_msgs/CompressedImage``); reading the log
decodes it. The simulator yields exactly those decoded pixels, and keeps the bytes so that the
log writer stores the very same JPEG instead of encoding a second time.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from readers.records import Image


@dataclass(frozen=True)
class JpegImage(Image):
    jpeg: bytes = b""


def encode_jpeg(bgr: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()


def jpeg_image(topic: str, stamp_ns: int, log_time_ns: int, frame_id: str, bgr: np.ndarray,
               quality: int) -> JpegImage:
    data = encode_jpeg(bgr, quality)
    pixels = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return JpegImage(topic=topic, stamp_ns=stamp_ns, log_time_ns=log_time_ns, frame_id=frame_id,
                     pixels=pixels, encoding="bgr8", jpeg=data)
