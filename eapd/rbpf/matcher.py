"""GMapping's scan matcher, vectorised over particles and candidate poses.

Score and likelihood (``ScanMatcher::score`` / ``likelihoodAndScore``): each beam's end point is
looked up in the particle's own map; among the cells of the ``(2 kernelSize + 1)^2`` kernel
around it that hold hits, the one whose hit mean is nearest gives the distance ``d``. The score
adds ``exp(-d^2 / sigma)`` per beam with a hit found; the log-likelihood adds ``-d^2 / lsigma``,
or ``-0.5 / lsigma`` when none is. GMapping also asks that the cell "one step back along the beam"
be free, but it computes that cell as ``world2map`` of a *difference* vector, which adds the
map's half size: the cell tested lies about half the map away from the beam, almost always in
unknown space, so the test does not reject. It is left out here.

The proposal (``ScanMatcher::optimize``): hill climbing from the motion-model sample, trying
+-``lstep`` in x and y (map frame) and +-``astep`` in yaw, taking the best improving move; when
none improves, both steps halve, and the climb ends after ``iterations`` halvings with no
improvement. All particles climb in lockstep; each round evaluates the six moves of every
particle still climbing in one batch.
"""
from __future__ import annotations

import numpy as np

from eapd.rbpf.tiles import FOUND_LIMIT, TILE, TILE_SHIFT, TiledMaps
from readers.core.geometry import wrap_angle

# GMapping's move order (Front, Back, Left, Right, TurnLeft, TurnRight): ties go to the first
MOVES = np.array([[1, 0, 0], [-1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]], float)
NULL_LIKELIHOOD = -0.5


class Scratch:
    """Reused work buffers. The matcher's (K, K, C, B) temporaries are megabytes; allocated
    afresh each round they are mapped and faulted in anew, which tripled the CPU time."""

    def __init__(self) -> None:
        self._bufs: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple, dtype) -> np.ndarray:
        n = int(np.prod(shape))
        buf = self._bufs.get(name)
        if buf is None or buf.dtype != dtype or buf.size < n:
            buf = self._bufs[name] = np.empty(max(n, 1), dtype)
        return buf[:n].reshape(shape)


def nearest_hit_d2(maps: TiledMaps, particle: np.ndarray, poses: np.ndarray, beams_xy: np.ndarray,
                   kernel: int, scratch: Scratch | None = None) -> np.ndarray:
    """float32[C, B]: squared distance (cells^2) from each beam end point, the beams placed at
    ``poses[c]`` in particle ``particle[c]``'s map, to the nearest hit mean in the kernel
    (``>= FOUND_LIMIT`` where there is none).

    Written for numpy's speed: the kernel axes lead (long inner loops), points are float32 in
    cells relative to the table, the final gathers use intp indices (int32 ones are copied), and
    the big temporaries live in ``scratch``."""
    scratch = scratch if scratch is not None else Scratch()
    org = maps.cell_origin()
    px = (poses[:, 0] / maps.delta_m - org[0]).astype(np.float32)[:, None]
    py = (poses[:, 1] / maps.delta_m - org[1]).astype(np.float32)[:, None]
    c = np.cos(poses[:, 2]).astype(np.float32)[:, None]
    s = np.sin(poses[:, 2]).astype(np.float32)[:, None]
    bx = (beams_xy[:, 0] / maps.delta_m).astype(np.float32)
    by = (beams_xy[:, 1] / maps.delta_m).astype(np.float32)
    ux = px + c * bx - s * by  # (C, B) cells
    uy = py + s * bx + c * by
    cx, cy = np.floor(ux + 0.5), np.floor(uy + 0.5)
    pt = np.empty(ux.shape, np.complex64)
    pt.real, pt.imag = ux - cx, uy - cy
    nx, ny = maps.tables.shape[1:]
    np.clip(cx, kernel, nx * TILE - 1 - kernel, out=cx)
    np.clip(cy, kernel, ny * TILE - 1 - kernel, out=cy)
    idx = _kernel_cells(maps, particle, cx.astype(np.int64), cy.astype(np.int64), kernel, scratch)
    shape = idx.shape
    z = np.take(maps.means_c, idx, out=scratch.get("z", shape, np.complex64))
    np.subtract(pt, z, out=z)
    z -= _kernel_offsets(kernel)[1]
    v = z.view(np.float32)
    v *= v
    v = v.reshape(shape + (2,))
    d2 = np.add(v[..., 0], v[..., 1], out=scratch.get("d2", shape, np.float32))
    return d2.reshape(-1, *shape[2:]).min(axis=0)


def _kernel_cells(maps: TiledMaps, particle: np.ndarray, cx: np.ndarray, cy: np.ndarray, kernel: int,
                  scratch: Scratch) -> np.ndarray:
    """int64[K, K, C, B]: pool indices of the kernel's cells around table cells (cx, cy).

    Most kernels lie inside one tile: those take one table lookup and fixed offsets; only the
    kernels that straddle a tile border look up each cell's tile."""
    nx, ny = maps.tables.shape[1:]
    k = 2 * kernel + 1
    lx, ly = cx & (TILE - 1), cy & (TILE - 1)
    slot = maps.tables.reshape(-1)[(particle[:, None] * nx + (cx >> TILE_SHIFT)) * ny + (cy >> TILE_SHIFT)]
    base = (slot.astype(np.int64) << (2 * TILE_SHIFT)) + (lx << TILE_SHIFT) + ly
    idx = np.add(base, _kernel_offsets(kernel)[0], out=scratch.get("idx", (k, k) + cx.shape, np.int64))
    edge = np.flatnonzero((lx < kernel) | (lx >= TILE - kernel) | (ly < kernel) | (ly >= TILE - kernel))
    if len(edge):
        off = np.arange(-kernel, kernel + 1)[:, None]
        p = np.broadcast_to(particle[:, None], cx.shape).reshape(-1)[edge]
        ex = cx.reshape(-1)[edge] + off  # (K, E)
        ey = cy.reshape(-1)[edge] + off
        rows = (p * nx + (ex >> TILE_SHIFT)) * ny
        slots = maps.tables.reshape(-1)[rows[:, None] + (ey >> TILE_SHIFT)[None, :]].astype(np.int64)
        cells = (slots << (2 * TILE_SHIFT)) + ((ex & (TILE - 1)) << TILE_SHIFT)[:, None] + (ey & (TILE - 1))[None, :]
        idx.reshape(k, k, -1)[:, :, edge] = cells
    return idx


def _kernel_offsets(kernel: int) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's cell offsets inside one tile (int64[K, K, 1, 1]) and as complex cells."""
    if kernel not in _OFFSETS:
        _OFFSETS[kernel] = _offsets(kernel)
    return _OFFSETS[kernel]


def _offsets(kernel: int) -> tuple[np.ndarray, np.ndarray]:
    off = np.arange(-kernel, kernel + 1)
    cells = ((off[:, None] << TILE_SHIFT) + off[None, :])[:, :, None, None]  # inside one tile
    f = off.astype(np.float32)
    return cells, (f[:, None] + 1j * f[None, :]).astype(np.complex64)[:, :, None, None]


_OFFSETS = {k: _offsets(k) for k in range(4)}  # kernelSize 0..3; others made on first use


def score(d2: np.ndarray, delta_m: float, sigma: float) -> np.ndarray:
    """GMapping's score per candidate: sum of exp(-d^2 / sigma) (d in m)."""
    return np.exp(d2 * np.float32(-(delta_m ** 2) / sigma)).sum(axis=-1, dtype=np.float64)


def likelihood(d2: np.ndarray, delta_m: float, lsigma: float) -> np.ndarray:
    """GMapping's log-likelihood per candidate: -d^2 / lsigma per beam, -0.5 / lsigma without a hit."""
    per_beam = np.where(d2 < FOUND_LIMIT, d2 * np.float32(-(delta_m ** 2) / lsigma),
                        np.float32(NULL_LIKELIHOOD / lsigma))
    return per_beam.sum(axis=-1, dtype=np.float64)


def hill_climb(maps: TiledMaps, init: np.ndarray, beams_xy: np.ndarray, cfg,
               scratch: Scratch | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each particle's pose from ``init`` (float[P, 3]) climbed on its own map, and its score."""
    scratch = scratch if scratch is not None else Scratch()
    n = len(init)
    ids = np.arange(n)
    cur = np.array(init, dtype=np.float64)
    cur_s = score(nearest_hit_d2(maps, ids, cur, beams_xy, cfg.kernelSize, scratch), maps.delta_m, cfg.sigma)
    best_s = np.full(n, -1.0)
    steps = np.tile([cfg.lstep, cfg.lstep, cfg.astep], (n, 1))
    refinements = np.zeros(n, np.int64)
    active = ids
    while len(active):
        stall = best_s[active] >= cur_s[active]
        refinements[active[stall]] += 1
        steps[active[stall]] *= 0.5
        best_s[active] = cur_s[active]
        cand = cur[active, None, :] + MOVES[None] * steps[active, None, :]  # (A, 6, 3)
        d2 = nearest_hit_d2(maps, np.repeat(active, len(MOVES)), cand.reshape(-1, 3), beams_xy, cfg.kernelSize,
                            scratch)
        s = score(d2, maps.delta_m, cfg.sigma).reshape(len(active), len(MOVES))
        k = np.argmax(s, axis=1)
        s_best = s[np.arange(len(active)), k]
        up = s_best > cur_s[active]
        cur[active[up]] = cand[np.flatnonzero(up), k[up]]
        cur_s[active[up]] = s_best[up]
        go = (cur_s[active] > best_s[active]) | (refinements[active] < cfg.iterations)
        active = active[go]
    cur[:, 2] = wrap_angle(cur[:, 2])
    return cur, best_s


def match_particles(maps: TiledMaps, predicted: np.ndarray, beams_xy: np.ndarray, cfg,
                    scratch: Scratch | None = None):
    """GMapping's ``scanMatch``: the climbed pose where its score beats ``minimumScore`` (else the
    prediction), the score, and the log-likelihood at the pose kept."""
    scratch = scratch if scratch is not None else Scratch()
    climbed, s = hill_climb(maps, predicted, beams_xy, cfg, scratch)
    ok = s > cfg.minimumScore
    poses = np.where(ok[:, None], climbed, predicted)
    d2 = nearest_hit_d2(maps, np.arange(len(poses)), poses, beams_xy, cfg.kernelSize, scratch)
    return poses, s, likelihood(d2, maps.delta_m, cfg.lsigma)
