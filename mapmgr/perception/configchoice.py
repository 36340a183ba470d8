"""The SLAM-configuration choice for a new map (seed: ``config_criterion``, ``range_thr``,
``psnr_thr``, ``ssim_thr``, ``num_depth_imgs``).

A stage: ``update(record)`` buffers what the chosen criterion needs, ``decide(t_ns)`` returns a
``ConfigChosen`` event (indoor or outdoor profile), ``reset()`` starts over for the next map.

- ``range``: the seed takes the MAXIMUM of the low-pass filtered ranges. One far beam is enough
  for that maximum: an open door of an indoor room, or the end of a long corridor, and every
  indoor map became "outdoor" on the simulated logs. Here the statistic is the
  ``range_percentile`` (default 50: the median) of the low-pass filtered ranges (moving average of
  ``range_filter_size`` beams; no return counts as ``range_cap_m``) within ``range_window_deg``
  of straight ahead, median over the last ``num_range_scans`` scans; above ``range_thr`` ->
  outdoor (``range_percentile: 100`` restores the seed's maximum). Measured per scan on the
  sample logs: indoor medians 1.6-8.3 m, outdoor 9.8-30 m.
- ``psnr`` / ``ssim``: the depth-image noise of ``imagequality`` (the image against its own
  median-filtered version), median over the last ``num_depth_imgs`` images, below the threshold
  -> outdoor.
- ``cnn``: an indoor/outdoor scene classifier (the seed: ResNet18 on Places365) run on the front
  camera image through OpenCV's dnn module from the ONNX file ``cnn_model_path``. A 2-output
  model gives (indoor, outdoor) scores; a model with more outputs (Places365: 365 classes) needs
  ``cnn_io_labels_path``, a file with one line per class ending in 1 (indoor) or 2 (outdoor), as
  Places365's ``IO_places365.txt``. Scores are soft-maxed; P(outdoor) is the mass of the outdoor
  classes, median over the last ``num_depth_imgs`` images, above ``cnn_outdoor_thr`` -> outdoor.
  A missing or unreadable model is a ``ModelFileError``; there is no fallback.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from mapmgr.events import ConfigChosen
from mapmgr.perception.errors import ModelFileError, PerceptionError
from mapmgr.perception.imagequality import depth_noise
from mapmgr.perception.laserproj import LaserProjConfig, cloud_to_scan
from readers.core.config import ranged
from readers.records import DepthImage, Image, LaserScan, PointCloud


@dataclass(frozen=True)
class ConfigChoiceConfig:
    config_criterion: Literal["range", "psnr", "ssim", "cnn"] = "range"
    range_thr: float = ranged(9.0, gt=0.0)  # m
    psnr_thr: float = ranged(17.0, ge=0.0)  # dB
    ssim_thr: float = ranged(0.2, ge=-1.0, le=1.0)
    num_depth_imgs: int = ranged(5, ge=1)
    num_range_scans: int = ranged(5, ge=1)
    range_filter_size: int = ranged(5, ge=1)  # beams (the detector's low_pass_filter_size_env)
    range_window_deg: float = ranged(180.0, gt=0.0, le=180.0)  # the whole scan
    range_percentile: float = ranged(50.0, ge=0.0, le=100.0)
    range_cap_m: float = ranged(30.0, gt=0.0)
    depth_peak_m: float = ranged(10.0, gt=0.0)
    median_ksize: int = ranged(5, ge=1)
    cnn_model_path: str = ""
    cnn_io_labels_path: str = ""
    cnn_input_size: int = ranged(224, ge=1)
    cnn_outdoor_thr: float = ranged(0.5, ge=0.0, le=1.0)


def range_statistic(scan: LaserScan, cfg: ConfigChoiceConfig) -> float:
    """``range_percentile`` of the moving-average filtered ranges in the window, m."""
    r = np.asarray(scan.ranges_m, dtype=np.float64)
    r = np.where(np.isnan(r), 0.0, np.minimum(r, cfg.range_cap_m))
    a = scan.angles_rad()
    r = r[np.abs(np.arctan2(np.sin(a), np.cos(a))) <= math.radians(cfg.range_window_deg)]
    if r.size == 0:
        raise PerceptionError(f"scan on {scan.topic} has no beam within +-{cfg.range_window_deg} deg")
    k = min(cfg.range_filter_size, r.size)
    return float(np.percentile(np.convolve(r, np.ones(k) / k, mode="valid"), cfg.range_percentile))


class SceneClassifier:
    """P(outdoor) of a BGR image by an ONNX model through cv2.dnn."""

    def __init__(self, model_path: str | Path, io_labels_path: str | Path | None = None,
                 input_size: int = 224):
        p = Path(model_path) if model_path else None
        if p is None or not p.is_file():
            raise ModelFileError(f"scene-classifier model {str(model_path)!r} not found; set "
                                 f"cnn_model_path to an ONNX file (e.g. ResNet18 on Places365)")
        try:
            self.net = cv2.dnn.readNetFromONNX(str(p))
        except cv2.error as e:
            msg = str(e).strip().splitlines()[-1] if str(e).strip() else "unknown error"
            raise ModelFileError(f"{p}: OpenCV cannot load this ONNX model ({msg})") from None
        self.outdoor = _io_labels(io_labels_path) if io_labels_path else None
        self.input_size = int(input_size)

    def p_outdoor(self, pixels_bgr: np.ndarray) -> float:
        img = pixels_bgr if pixels_bgr.ndim == 3 else cv2.cvtColor(pixels_bgr, cv2.COLOR_GRAY2BGR)
        # ImageNet normalisation as torchvision models expect (R G B order after swapRB)
        blob = cv2.dnn.blobFromImage(img, 1.0 / 255.0, (self.input_size, self.input_size),
                                     swapRB=True, crop=False)
        blob = (blob - np.array([0.485, 0.456, 0.406]).reshape(1, 3, 1, 1)) / \
            np.array([0.229, 0.224, 0.225]).reshape(1, 3, 1, 1)
        self.net.setInput(blob.astype(np.float32))
        out = np.asarray(self.net.forward(), dtype=np.float64).ravel()
        prob = np.exp(out - out.max())
        prob /= prob.sum()
        if self.outdoor is None:
            if prob.size != 2:
                raise ModelFileError(f"model gives {prob.size} scores; set cnn_io_labels_path to "
                                     f"map its classes to indoor (1) / outdoor (2)")
            return float(prob[1])
        if self.outdoor.size != prob.size:
            raise ModelFileError(f"model gives {prob.size} scores but the IO labels list "
                                 f"{self.outdoor.size} classes")
        return float(prob[self.outdoor].sum())


def _io_labels(path) -> np.ndarray:
    try:
        lines = [ln.split() for ln in Path(path).read_text().splitlines() if ln.strip()]
    except OSError as e:
        raise ModelFileError(f"{path}: cannot read IO labels ({e.strerror})") from None
    try:
        return np.array([int(parts[-1]) == 2 for parts in lines], dtype=bool)
    except ValueError:
        raise ModelFileError(f"{path}: each line must end in 1 (indoor) or 2 (outdoor)") from None


class ConfigChooser:
    """Stage: buffers the chosen criterion's measurements; see the module docstring."""

    def __init__(self, cfg: ConfigChoiceConfig = ConfigChoiceConfig(),
                 projection: LaserProjConfig | None = None):
        self.cfg = cfg
        self.projection = projection
        n = cfg.num_range_scans if cfg.config_criterion == "range" else cfg.num_depth_imgs
        self._values: deque[float] = deque(maxlen=n)
        self._classifier = None
        if cfg.config_criterion == "cnn":
            self._classifier = SceneClassifier(cfg.cnn_model_path, cfg.cnn_io_labels_path or None,
                                               cfg.cnn_input_size)

    def reset(self) -> None:
        self._values.clear()

    @property
    def n_values(self) -> int:
        return len(self._values)

    @property
    def n_needed(self) -> int:
        """Measurements in a full window (num_range_scans or num_depth_imgs)."""
        return int(self._values.maxlen)

    def update(self, record) -> list:
        crit = self.cfg.config_criterion
        if crit == "range":
            if isinstance(record, PointCloud) and self.projection is not None:
                record = cloud_to_scan(record, self.projection)
            if isinstance(record, LaserScan):
                self._values.append(range_statistic(record, self.cfg))
        elif crit in ("psnr", "ssim") and isinstance(record, DepthImage):
            psnr, ssim = depth_noise(record.depth_m, self.cfg.depth_peak_m, self.cfg.median_ksize)
            self._values.append(psnr if crit == "psnr" else ssim)
        elif crit == "cnn" and isinstance(record, Image):
            self._values.append(self._classifier.p_outdoor(np.asarray(record.pixels)))
        return []

    def decide(self, t_ns: int) -> ConfigChosen:
        if not self._values:
            raise PerceptionError(f"no measurement for config_criterion "
                                  f"'{self.cfg.config_criterion}' yet (no matching records)")
        c = self.cfg
        value = float(np.median(self._values))
        crit = c.config_criterion
        thr = {"range": c.range_thr, "psnr": c.psnr_thr, "ssim": c.ssim_thr,
               "cnn": c.cnn_outdoor_thr}[crit]
        outdoor = value > thr if crit in ("range", "cnn") else value < thr
        return ConfigChosen(t_ns, "outdoor" if outdoor else "indoor", crit, value, thr)
