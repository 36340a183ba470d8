"""The simulated cameras' JPEG: encode a rendered frame and yield it as a ``JpegImage`` record.

A camera in a recording delivers JPEG (``sensor_msgs/CompressedImage``); reading the log
decodes it. The simulator yields exactly those decoded pixels, and keeps the bytes in the
record (``readers.records.JpegImage``) so that the log writer stores the very same JPEG.
"""
from __future__ import annotations

import cv2
import numpy as np

from readers.records import JpegImage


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
