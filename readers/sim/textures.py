"""Surface appearance: a procedural texture per surface from the world seed (or an image file).

Every wall gets its own random composition (base colour, panels or bricks, posters with shapes
and letters, skirting, door frames), so a revisited place looks the same and two places look
different, and SIFT/AKAZE find corners and blobs. Generation is deterministic: the generator is
seeded with the world seed and a CRC of the surface key. Textures are made lazily and cached.
"""
from __future__ import annotations

import string
import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from readers.sim.errors import WorldError

PX_PER_M = {"wall_indoor": 96, "wall_outdoor": 48, "leaf": 64, "box": 64, "tree": 64, "pole": 64,
            "pillar": 64, "person": 64}
FLOOR_PX_PER_M = 32
MIP_LEVELS = 6
FLOOR_TILE_M = 8.0


@dataclass(frozen=True)
class TextureSpec:
    key: str
    kind: str  # wall_indoor, wall_outdoor, leaf, box, tree, pole, pillar, person
    length_m: float
    height_m: float
    image_path: str | None = None
    frames: tuple[tuple[float, float, float], ...] = ()  # door openings (s0, s1, top_z)

    @property
    def px_per_m(self) -> int:
        return PX_PER_M[self.kind]


class TextureBank:
    """Lazily generated textures, uint8[H,W,3] BGR, row 0 = top of the surface."""

    def __init__(self, seed: int, specs: tuple[TextureSpec, ...]) -> None:
        self.seed = seed
        self.specs = specs
        self._cache: dict[int, np.ndarray] = {}
        self.ppm = np.array([s.px_per_m for s in specs], dtype=np.float64)
        self.floor_indoor = _floor(self._rng("floor indoor"), indoor=True)
        self.floor_outdoor = _floor(self._rng("floor outdoor"), indoor=False)
        self.ceiling = _ceiling(self._rng("ceiling"))

    def _rng(self, key: str) -> np.random.Generator:
        return np.random.default_rng([self.seed, zlib.crc32(key.encode())])

    def get(self, i: int) -> np.ndarray:
        return self.levels(i)[0]

    def levels(self, i: int) -> list[np.ndarray]:
        """Mip levels of texture i: level L has 1/2^L of the resolution (area-averaged)."""
        if i not in self._cache:
            img = self._make(self.specs[i])
            levels = [img]
            while len(levels) < MIP_LEVELS and min(levels[-1].shape[:2]) >= 8:
                levels.append(cv2.resize(levels[-1], (max(1, levels[-1].shape[1] // 2),
                                                      max(1, levels[-1].shape[0] // 2)),
                                         interpolation=cv2.INTER_AREA))
            self._cache[i] = levels
        return self._cache[i]

    def _make(self, spec: TextureSpec) -> np.ndarray:
        ppm = spec.px_per_m
        w = max(8, int(np.ceil(spec.length_m * ppm)))
        h = max(8, int(np.ceil(spec.height_m * ppm)))
        if spec.image_path:
            img = cv2.imread(spec.image_path, cv2.IMREAD_COLOR)
            if img is None:
                raise WorldError(f"texture for {spec.key}: cannot read image '{spec.image_path}'")
            return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        rng = self._rng(spec.key)
        maker = {"wall_indoor": _wall_indoor, "wall_outdoor": _facade, "leaf": _leaf, "box": _leaf,
                 "tree": _bark, "pole": _pole, "pillar": _pillar, "person": _person}[spec.kind]
        img = maker(rng, w, h, ppm)
        for s0, s1, top in spec.frames:
            _door_frame(img, s0, s1, top, ppm)
        return img


def _noise(rng, h, w, amp, blur):
    n = rng.normal(0.0, amp, (h, w)).astype(np.float32)
    return cv2.GaussianBlur(n, (0, 0), blur) if blur > 0 else n


def _color(rng, lo=40, hi=230):
    return tuple(int(c) for c in rng.integers(lo, hi, 3))


def _base(rng, w, h, color, amp=18.0):
    img = np.empty((h, w, 3), np.float32)
    img[:] = color
    img += _noise(rng, h, w, amp, 1.5)[..., None]
    return img


def _posters(rng, img, ppm, n_per_m, y_lo_m, y_hi_m):
    h, w = img.shape[:2]
    n = max(1, int(rng.poisson(n_per_m * w / ppm)))
    for _ in range(n):
        pw, ph = (rng.uniform(0.3, 1.1, 2) * ppm).astype(int)
        x0 = int(rng.integers(0, max(1, w - pw)))
        y0 = int(h - rng.uniform(y_lo_m, y_hi_m) * ppm)
        y0 = int(np.clip(y0, 0, max(0, h - ph)))
        cv2.rectangle(img, (x0, y0), (x0 + pw, y0 + ph), _color(rng), -1)
        cv2.rectangle(img, (x0, y0), (x0 + pw, y0 + ph), _color(rng, 0, 80), 2)
        for _ in range(int(rng.integers(8, 20))):
            _shape(rng, img, x0, y0, pw, ph)


def _speckle(rng, img, ppm, n_per_m2):
    """Wallpaper: small strokes and dots all over the wall, a little darker or lighter."""
    h, w = img.shape[:2]
    n = int(n_per_m2 * (w / ppm) * (h / ppm))
    xs = rng.integers(0, w, n)
    ys = rng.integers(0, h, n)
    r = np.maximum(1, (rng.uniform(0.01, 0.04, n) * ppm)).astype(int)
    shade = rng.uniform(-60, 60, n)
    kind = rng.integers(0, 2, n)
    for x, y, rr, sh, k in zip(xs, ys, r, shade, kind):
        c = tuple(float(v) for v in np.clip(img[y, x] + sh, 0, 255))
        if k == 0:
            cv2.circle(img, (int(x), int(y)), int(rr), c, -1)
        else:
            cv2.line(img, (int(x), int(y)), (int(x + 2 * rr), int(y + rr)), c, 1)


def _scatter(rng, img, ppm, n_per_m2, y_lo_m, y_hi_m):
    """Shapes of 3-15 cm in strong colours spread over a height band of the wall."""
    h, w = img.shape[:2]
    n = int(n_per_m2 * (w / ppm) * (y_hi_m - y_lo_m))
    for _ in range(n):
        x = int(rng.integers(0, w))
        y = int(h - rng.uniform(y_lo_m, y_hi_m) * ppm)
        r = int(max(2, rng.uniform(0.03, 0.15) * ppm))
        _shape(rng, img, x - r, y - r, 2 * r, 2 * r)


def _shape(rng, img, x0, y0, pw, ph):
    c = _color(rng, 0, 255)
    cx, cy = int(x0 + rng.uniform(0.1, 0.9) * pw), int(y0 + rng.uniform(0.1, 0.9) * ph)
    r = int(max(2, rng.uniform(0.05, 0.25) * min(pw, ph)))
    k = int(rng.integers(0, 4))
    if k == 0:
        cv2.circle(img, (cx, cy), r, c, -1)
    elif k == 1:
        pts = np.column_stack((cx + rng.integers(-r, r + 1, 4), cy + rng.integers(-r, r + 1, 4)))
        cv2.fillPoly(img, [pts.astype(np.int32).reshape(-1, 1, 2)], c)
    elif k == 2:
        cv2.line(img, (cx - r, cy - r), (cx + r, cy + int(rng.integers(-r, r + 1))), c, 2)
    else:
        text = "".join(rng.choice(list(string.ascii_uppercase + string.digits), 3))
        cv2.putText(img, text, (cx - r, cy), cv2.FONT_HERSHEY_SIMPLEX, max(0.3, r / 20), c, 1,
                    cv2.LINE_AA)


def _finish(img):
    return np.clip(img, 0, 255).astype(np.uint8)


def _wall_indoor(rng, w, h, ppm):
    img = _base(rng, w, h, _color(rng, 120, 235))
    if rng.random() < 0.5:  # panels
        step = int(rng.uniform(0.8, 1.6) * ppm)
        for x in range(int(rng.integers(0, step)), w, step):
            cv2.line(img, (x, 0), (x, h), _color(rng, 60, 140), 1)
    _speckle(rng, img, ppm, 40.0)
    _scatter(rng, img, ppm, 45.0, 0.2, 2.6)
    _posters(rng, img, ppm, 1.2, 0.7, 2.4)
    cv2.rectangle(img, (0, h - int(0.1 * ppm)), (w, h), _color(rng, 20, 90), -1)  # skirting
    return _finish(img)


def _facade(rng, w, h, ppm):
    img = _base(rng, w, h, _color(rng, 90, 200), 25.0)
    if rng.random() < 0.5:  # bricks
        bh, bw = max(2, int(0.12 * ppm)), max(4, int(0.3 * ppm))
        mortar = _color(rng, 150, 220)
        for r, y in enumerate(range(0, h, bh)):
            cv2.line(img, (0, y), (w, y), mortar, 1)
            for x in range((r % 2) * bw // 2, w, bw):
                cv2.line(img, (x, y), (x, y + bh), mortar, 1)
    win_w, win_h = rng.uniform(0.8, 1.6), rng.uniform(1.0, 1.8)
    pitch_x, pitch_y = win_w + rng.uniform(0.8, 2.5), 3.2
    frame, glass = _color(rng, 200, 255), _color(rng, 30, 90)
    for y_m in np.arange(1.0, h / ppm - win_h, pitch_y):
        for x_m in np.arange(rng.uniform(0.3, 1.5), w / ppm - win_w, pitch_x):
            if rng.random() < 0.15:
                continue
            p0 = (int(x_m * ppm), int(h - (y_m + win_h) * ppm))
            p1 = (int((x_m + win_w) * ppm), int(h - y_m * ppm))
            cv2.rectangle(img, p0, p1, glass, -1)
            cv2.rectangle(img, p0, p1, frame, 2)
    _scatter(rng, img, ppm, 12.0, 0.3, 3.0)
    _posters(rng, img, ppm, 0.4, 0.8, 2.5)
    return _finish(img)


def _leaf(rng, w, h, ppm):
    img = _base(rng, w, h, _color(rng, 60, 160), 12.0)
    m = max(2, int(0.08 * ppm))
    cv2.rectangle(img, (m, m), (w - m, h // 2 - m), _color(rng, 40, 120), 2)
    cv2.rectangle(img, (m, h // 2 + m), (w - m, h - m), _color(rng, 40, 120), 2)
    cv2.circle(img, (w - 2 * m, h // 2), max(2, m // 2), (200, 200, 200), -1)
    return _finish(img)


def _bark(rng, w, h, ppm):
    img = _base(rng, w, h, (30, 60, 90), 10.0)
    streaks = rng.normal(0, 30, w).astype(np.float32)
    img += cv2.GaussianBlur(streaks[None, :], (0, 0), 1.0)[0][None, :, None]
    img += _noise(rng, h, w, 25.0, 0.8)[..., None]
    return _finish(img)


def _pole(rng, w, h, ppm):
    img = _base(rng, w, h, _color(rng, 100, 180), 6.0)
    y = int(h - rng.uniform(1.5, 2.5) * ppm)
    cv2.rectangle(img, (0, y), (w, y + int(0.3 * ppm)), _color(rng), -1)
    return _finish(img)


def _pillar(rng, w, h, ppm):
    img = _base(rng, w, h, _color(rng, 140, 200), 20.0)
    _posters(rng, img, ppm, 0.8, 1.0, 1.8)
    return _finish(img)


def _person(rng, w, h, ppm):
    img = np.empty((h, w, 3), np.float32)
    legs = int(h * 0.48)
    img[h - legs:] = _color(rng, 20, 120)
    img[: h - legs] = _color(rng, 40, 240)
    img[: int(0.15 * h)] = (90, 130, 190)  # head
    img += _noise(rng, h, w, 8.0, 1.0)[..., None]
    return _finish(img)


def _door_frame(img, s0, s1, top, ppm):
    h = img.shape[0]
    m = max(2, int(0.06 * ppm))
    w = img.shape[1]  # texture columns run right to left along the edge (see camera._sample)
    x0, x1, yt = int(w - s1 * ppm), int(w - s0 * ppm), int(h - top * ppm)
    col = (40, 50, 60)
    cv2.rectangle(img, (x0 - m, max(0, yt - m)), (x0, h), col, -1)
    cv2.rectangle(img, (x1, max(0, yt - m)), (x1 + m, h), col, -1)
    cv2.rectangle(img, (x0 - m, max(0, yt - m)), (x1 + m, max(0, yt)), col, -1)


def _floor(rng, indoor: bool) -> np.ndarray:
    n = int(FLOOR_TILE_M * FLOOR_PX_PER_M)
    if indoor:
        img = _base(rng, n, n, (150, 150, 145), 6.0)
        img += _noise(rng, n, n, 25.0, 6.0)[..., None]  # mottling, no sharp corners
        step = FLOOR_PX_PER_M // 2
        for x in range(0, n, step):
            cv2.line(img, (x, 0), (x, n), (138, 138, 135), 1)
            cv2.line(img, (0, x), (n, x), (138, 138, 135), 1)
        img = cv2.GaussianBlur(img, (0, 0), 1.2)
    else:
        img = _base(rng, n, n, (70, 95, 80), 14.0)
        img += _noise(rng, n, n, 20.0, 3.0)[..., None]
    return _finish(img)


def _ceiling(rng) -> np.ndarray:
    n = int(FLOOR_TILE_M * FLOOR_PX_PER_M)
    img = _base(rng, n, n, (225, 225, 225), 3.0)
    step = int(0.6 * FLOOR_PX_PER_M)
    for x in range(0, n, step):
        cv2.line(img, (x, 0), (x, n), (205, 205, 205), 1)
        cv2.line(img, (0, x), (n, x), (205, 205, 205), 1)
    return _finish(cv2.GaussianBlur(img, (0, 0), 1.2))
