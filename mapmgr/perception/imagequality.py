"""Noise of a depth image measured by PSNR and SSIM against a denoised copy of itself.

The seed measures "the noise of the depth images" by PSNR or SSIM without saying against what;
there is no clean image on a robot. The reference here is the image's own median-filtered
version (``median_ksize`` x ``median_ksize``): a median keeps the edges of real structure and
removes speckle, so what the filter changes is the noise. Both images are depth scaled to [0, 1]
by ``depth_peak_m`` (beyond it and "no reading" are 0, as in a 16UC1 depth image where 0 means
no reading), so dropouts count as noise too. Outdoors the depth camera sees far (noise grows with
the square of the range) and misses many pixels: low PSNR, low SSIM. Indoors, near walls: high.

- PSNR = 10 log10(1 / MSE) dB (peak 1 after scaling), MSE over all pixels: a dropout among
  readings is noise (the seed: "noise too strong, e.g. because of too high distances").
- SSIM: Wang et al. 2004, Gaussian window 11 x 11, sigma 1.5, K1 = 0.01, K2 = 0.03, L = 1,
  the mean of the SSIM map over the pixels WITH a reading (0 if fewer than 50): areas without
  any reading are zeros in both images, trivially "similar", and outdoors they are most of the
  image, which would hide the noise of the few far readings.

Measured on the simulated sample logs (campus, corridor; 160 x 120 depth) per image: PSNR indoor
median 21 dB (min 15.6), outdoor median 15.3 dB (max 17.3); SSIM indoor median 0.45 (5th
percentile 0.25), outdoor median 0.10 (95th percentile 0.15). Real indoor RGB-D frames
(slambook2, 640 x 480): PSNR 26-31 dB, SSIM 0.9+. Per map (median of 5 images) indoor 18.4-23 dB, outdoor 15.8-15.9 dB. Hence psnr_thr 17 dB and
ssim_thr 0.2, on the median of the last ``num_depth_imgs`` images.
"""
from __future__ import annotations

import cv2
import numpy as np

from mapmgr.perception.errors import PerceptionError


def scaled_depth(depth_m: np.ndarray, depth_peak_m: float) -> np.ndarray:
    """float32 in [0, 1]; NaN, <= 0 and > peak become 0 (no reading)."""
    d = np.asarray(depth_m, dtype=np.float32)
    if d.ndim != 2 or d.size == 0:
        raise PerceptionError(f"depth image must be 2-D and non-empty, got shape {d.shape}")
    ok = np.isfinite(d) & (d > 0) & (d <= depth_peak_m)
    return np.where(ok, d / depth_peak_m, 0.0).astype(np.float32)


def median_reference(x: np.ndarray, ksize: int) -> np.ndarray:
    return cv2.medianBlur(x, ksize) if ksize in (3, 5) else _median_u8(x, ksize)


def _median_u8(x: np.ndarray, ksize: int) -> np.ndarray:
    # OpenCV's median of float images is limited to 3 and 5; larger kernels need 8 bits
    u8 = np.round(x * 255.0).astype(np.uint8)
    return cv2.medianBlur(u8, ksize).astype(np.float32) / 255.0


def psnr_db(x: np.ndarray, ref: np.ndarray) -> float:
    mse = float(np.mean((x.astype(np.float64) - ref) ** 2))
    return float("inf") if mse == 0.0 else 10.0 * np.log10(1.0 / mse)


def ssim(x: np.ndarray, ref: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean SSIM over ``mask`` (all pixels if None; 0.0 if the mask has fewer than 50)."""
    if mask is not None and int(mask.sum()) < 50:
        return 0.0
    x = x.astype(np.float64)
    y = ref.astype(np.float64)
    c1, c2 = 0.01 ** 2, 0.03 ** 2

    def blur(a):
        return cv2.GaussianBlur(a, (11, 11), 1.5, borderType=cv2.BORDER_REFLECT)

    mx, my = blur(x), blur(y)
    sxx = blur(x * x) - mx * mx
    syy = blur(y * y) - my * my
    sxy = blur(x * y) - mx * my
    m = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return float(m.mean() if mask is None else m[mask].mean())


def depth_noise(depth_m: np.ndarray, depth_peak_m: float = 10.0, median_ksize: int = 5) -> tuple[float, float]:
    """(PSNR dB, SSIM) of the scaled depth image against its median-filtered self."""
    x = scaled_depth(depth_m, depth_peak_m)
    ref = median_reference(x, median_ksize)
    return psnr_db(x, ref), ssim(x, ref, x > 0)
