"""GMapping's parameters, by the names and with the defaults of ``slam_gmapping`` (the ROS node
the EAPD seed runs, thesis 3.3), as one frozen dataclass.

The names are GMapping's own (camelCase as in the launch files), so a ``params.yaml`` written for
``slam_gmapping`` overlays this config unchanged (``readers.core.config.overlay``). Two rules are
the ROS wrapper's, not constants:

- ``maxRange`` None: the first scan's ``range_max - 0.01`` (``initMapper``); ``maxUrange`` None:
  ``maxRange``. A beam longer than ``maxRange`` is no return; beyond ``maxUrange`` it is unused.
- ``xmin`` .. ``ymax``: the initial map extent. GMapping's are absolute and its particles start at
  the odometry pose; here the extent is taken around the first pose (the CSAIL odometry starts at
  x = 576 m) and the tiled maps grow on demand in any case, as GMapping's maps do.

``llsamplerange`` .. ``lasamplestep`` only parameterise GMapping's sampled likelihood
(``ScanMatcher::likelihood``), which its ``processScan`` never calls; they are carried so a GMapping
configuration round-trips, and unused here too. ``seed`` is the ROS node's constructor argument
(``sampleGaussian(1, seed)``): one seed, one run.
"""
from __future__ import annotations

from dataclasses import dataclass

from readers.core.errors import ConfigError


@dataclass(frozen=True)
class RbpfConfig:
    # filter
    particles: int = 30
    resampleThreshold: float = 0.5  # resample when Neff < resampleThreshold * particles
    # when a scan is processed (robot motion since the last processed scan; -1 = no timer)
    linearUpdate: float = 1.0  # m
    angularUpdate: float = 0.5  # rad
    temporalUpdate: float = -1.0  # s
    throttle_scans: int = 1  # use every n-th scan
    # laser
    maxUrange: float | None = None  # m; usable range (None: maxRange)
    maxRange: float | None = None  # m; sensor range (None: first scan's range_max - 0.01)
    # scan matcher (hill climbing on GMapping's score, weights from its likelihood)
    sigma: float = 0.05  # score of a beam: exp(-d^2 / sigma), d to the nearest hit mean (m)
    kernelSize: int = 1  # cells searched around a beam's end point (1 = 3 x 3)
    lstep: float = 0.05  # m; initial translational step
    astep: float = 0.05  # rad; initial rotational step
    iterations: int = 5  # step halvings before the climb stops
    lsigma: float = 0.075  # likelihood of a beam: -d^2 / lsigma (no hit: -0.5 / lsigma)
    ogain: float = 3.0  # weights: exp((L - Lmax) / (ogain * particles)), smoothing the likelihood
    lskip: int = 0  # use every (lskip + 1)-th beam for matching
    minimumScore: float = 0.0  # a match scoring no more keeps the odometry pose
    # motion model (standard deviations per unit of motion)
    srr: float = 0.1  # translation from translation
    srt: float = 0.2  # rotation from translation
    str: float = 0.1  # translation from rotation
    stt: float = 0.2  # rotation from rotation
    # map
    delta: float = 0.05  # m; cell size
    xmin: float = -100.0
    ymin: float = -100.0
    xmax: float = 100.0
    ymax: float = 100.0
    occ_thresh: float = 0.25  # rendered grid: occupied where hits / visits exceeds this
    # sampled likelihood (unused by processScan; carried for GMapping configurations)
    llsamplerange: float = 0.01
    llsamplestep: float = 0.01
    lasamplerange: float = 0.005
    lasamplestep: float = 0.005
    seed: int = 0

    def __post_init__(self) -> None:
        _positive_int(self, "particles", "throttle_scans", "iterations")
        _positive(self, "delta", "sigma", "lsigma", "ogain", "lstep", "astep")
        _non_negative(self, "linearUpdate", "angularUpdate", "resampleThreshold", "srr", "srt", "str", "stt")
        if self.kernelSize < 0 or self.lskip < 0:
            raise ConfigError(f"kernelSize and lskip must be >= 0, got {self.kernelSize} and {self.lskip}")
        if self.xmin >= self.xmax or self.ymin >= self.ymax:
            raise ConfigError(f"map extent is empty: x {self.xmin}..{self.xmax}, y {self.ymin}..{self.ymax}")
        for name in ("maxUrange", "maxRange"):
            v = getattr(self, name)
            if v is not None and v <= 0:
                raise ConfigError(f"{name} must be > 0 (or unset for the scan's range), got {v}")

    def ranges_for(self, scan_range_max_m: float) -> tuple[float, float]:
        """(maxRange, maxUrange) in m for a laser whose ``range_max`` is given, by the ROS rule."""
        max_range = self.maxRange if self.maxRange is not None else float(scan_range_max_m) - 0.01
        usable = self.maxUrange if self.maxUrange is not None else max_range
        return max_range, min(usable, max_range)


def _positive_int(cfg, *names) -> None:
    for n in names:
        v = getattr(cfg, n)
        if not isinstance(v, int) or v < 1:
            raise ConfigError(f"{n} must be an integer >= 1, got {v!r}")


def _positive(cfg, *names) -> None:
    for n in names:
        if not getattr(cfg, n) > 0:
            raise ConfigError(f"{n} must be > 0, got {getattr(cfg, n)!r}")


def _non_negative(cfg, *names) -> None:
    for n in names:
        if not getattr(cfg, n) >= 0:
            raise ConfigError(f"{n} must be >= 0, got {getattr(cfg, n)!r}")
