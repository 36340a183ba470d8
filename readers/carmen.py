"""CARMEN log files (``.clf`` / ``.log``, plain or gzip): FLASER, RLASER, ROBOTLASER1/2,
RAWLASER1-4, ODOM, TRUEPOS and PARAM lines, streamed line by line into the project's records.

Topics and records
------------------
===================================  ==========  ==============================================
topic                                record      content
===================================  ==========  ==============================================
``/carmen/FLASER``                   LaserScan   front laser, ``frame_id="laser_front"``
``/carmen/FLASER/laser_pose``        Pose2D      1st pose triple of the line: pose of the laser
``/carmen/FLASER/robot_pose``        Pose2D      2nd pose triple: pose of the robot (odometry)
``/carmen/RLASER`` (+ same poses)    LaserScan   rear laser, ``frame_id="laser_rear"``
``/carmen/ROBOTLASER1`` / ``2``      LaserScan   front / rear laser with its own configuration
                                                 (+ ``/laser_pose`` and ``/robot_pose`` as above)
``/carmen/RAWLASER1`` .. ``4``       LaserScan   ``frame_id="laser1"`` .. ``"laser4"``, no poses
``/carmen/ODOM``                     Odometry    ``odom`` -> ``base_link``, x y theta tv rv
``/carmen/TRUEPOS/true_pose``        Pose2D      simulator ground truth
``/carmen/TRUEPOS/odom_pose``        Pose2D      the odometry pose on the same line
===================================  ==========  ==============================================

Pose2D records carry ``frame_id="world"``: the log's own global frame. In a RAW log (mit-csail.clf)
both triples are odometry; in a GMapping-CORRECTED log (aces, fr079) both are the corrected poses.
CARMEN names the triples ``laser_pose`` and ``robot_pose`` (``carmen_robot_laser_message``); so do
we. Odometry has all-zero ``pose_cov``/``twist_cov`` (CARMEN logs carry no covariance; zero =
unknown, as in ROS), twist = (tv, 0, 0) / (0, 0, rv); the ``accel`` field has no place in the record
and is dropped. ``params()`` returns the PARAM lines as ``{name: value string}`` (the last one
wins).

Times
-----
Every message line ends with ``ipc_timestamp ipc_hostname logger_timestamp``: ``stamp_ns`` is the
ipc timestamp (when the sensor reading was made; epoch seconds in mit-csail.clf, matching its
``.relations``), ``log_time_ns`` the logger timestamp (seconds since the logger started). Both are
parsed from the decimal string into integer nanoseconds, exactly (no float rounding). Records come
in file order; the three records of one laser line share their times (scan, laser_pose, robot_pose).
PARAM lines take no part in the time order (FR079 writes them with epoch times, its data with
relative times).

Beam angles (FLASER / RLASER carry only the beam count)
-------------------------------------------------------
We follow CARMEN itself, ``carmen_string_to_robot_laser_message_orig`` in ``logtools/readlog.c``:
``start_angle = -pi/2`` and ``angular_resolution = carmen_laser_guess_angle_increment(n)``, i.e. 1
deg for 180 and 181 beams, 0.5 deg for 360 and 361 beams, else ``pi / (n - 1)``. So 181 / 361 beams
span -90..+90 deg inclusive (increment pi/(n-1)), while 180 / 360 beams start at -90 deg with the
same 1 / 0.5 deg step and end at +89 / +89.5 deg: the SICK's last beam was dropped
(``carmen_laser_guess_fov``: "179 degrees (last beam ignored)"). GMapping's own CARMEN reader
(``log/carmenconfiguration.cpp``: ``angle=-.5*M_PI``, ``resolution=1.`` for 180/181, ``.5`` for
360/361) does the same, and GMapping produced the corrected poses of the aces and fr079 logs, so
scans and poses stay consistent. (amndan/carmen_publisher instead hard-codes a symmetric
-89.5..+89.5 deg for 180 beams, half a step off; we do not follow it.) 400 / 401 beams: 0.25 deg
steps centred on CARMEN's guessed 100 deg field of view. ROBOTLASER / RAWLASER lines carry start
angle, FOV and resolution: used as given.

Maximum range and "no return"
-----------------------------
``range_max_m`` of FLASER / RLASER is PARAM ``robot_front_laser_max`` / ``robot_rear_laser_max``
when the log has it (seen up to that line), else 80.0 m, CARMEN's ``config.maximum_range`` for these
lines; ROBOTLASER / RAWLASER use their own ``maximum_range`` field.
``CarmenReader(max_range_m=...)`` overrides all of them. A reading at or above the maximum becomes
``inf`` (no return): SICK writes 81.91 m (code 8191) for it. The aces log clips no-returns to
exactly 50.0 m with no PARAM saying so; pass ``max_range_m=50.0`` to treat them as such.

Bad input: fatal or skipped
---------------------------
Fatal, ``LogFormatError`` naming file and line: a truncated or corrupt gzip stream; a line whose
first token is not a message name (upper-case identifier) or comment (non-CARMEN text); a known
message with the wrong number of fields (except as below); a token that is not a number where one is
expected; NaN / inf in a pose, velocity, count or timestamp; a file with no CARMEN message at all.
Skipped and counted in ``warnings()`` (kind, count, first line): messages this reader does not
decode (SYNC, NEFF, SONAR, ...); a last line cut short (no newline, wrong field count: the logger
was killed); a line whose logger time is earlier than the previous record's (GMapping-corrected logs
follow each FLASER with an ODOM repeating its corrected pose with a zero or garbage timestamp: 440
in aces, 4791 in fr079); but more than ``MAX_CONSECUTIVE_BACKWARDS`` such lines in a row are fatal
(a forward jump would otherwise silently drop the rest of the log). NaN range readings are kept as
NaN ("invalid reading") and counted; ROBOTLASER / RAWLASER remissions become ``intensities`` when
there is one per beam, otherwise they are dropped and counted.
"""
from __future__ import annotations

import gzip
import math
import re
import zlib
from collections import Counter
from dataclasses import dataclass
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from readers.base import TopicInfo
from readers.core.errors import LogFormatError, MapmgrError, TopicError
from readers.core.geometry import quat_from_yaw
from readers.records import LaserScan, Odometry, Pose2D, Record

GZIP_MAGIC = b"\x1f\x8b"
DEFAULT_LASER_MAX_M = 80.0  # readlog.c: laser->config.maximum_range = 80.0
SNIFF_BYTES = 64 * 1024
MAX_CONSECUTIVE_BACKWARDS = 50  # more backwards lines in a row than this: fatal, not skipped
_NAME_RE = re.compile(r"[A-Z][A-Z0-9_]*\Z")
_PLAIN_DECIMAL_RE = re.compile(r"(-?)(\d+)(?:\.(\d*))?\Z")
_CONTROL_BYTES_RE = re.compile(rb"[\x00-\x08\x0e-\x1a\x1c-\x1f]")
_ZERO6 = np.zeros((6, 6))
_ZERO6.setflags(write=False)

_FRONT_REAR = {"FLASER": ("laser_front", "robot_front_laser_max"),
               "RLASER": ("laser_rear", "robot_rear_laser_max")}
_ROBOTLASER_FRAMES = {"ROBOTLASER1": "laser_front", "ROBOTLASER2": "laser_rear"}
_RAWLASER_FRAMES = {f"RAWLASER{i}": f"laser{i}" for i in range(1, 5)}
DECODED = frozenset({*_FRONT_REAR, *_ROBOTLASER_FRAMES, *_RAWLASER_FRAMES, "ODOM", "TRUEPOS"})
KNOWN_MESSAGES = DECODED | {"PARAM", "SYNC", "SONAR", "BUMPER", "GPSNMEA", "GPSNMEARMC", "LASER1",
                            "LASER2", "LASER3", "LASER4", "ROBOTVELOCITY", "VELOCITY", "ODOM_ACK",
                            "TRUEPOS_ACK", "IMU", "VECTORMOVE", "FLASER_ACK", "BASEVELOCITY"}


class ReaderNotOpenError(MapmgrError):
    """A reader method was called outside ``with CarmenReader(path) as r:``."""


@dataclass(frozen=True)
class CarmenWarning:
    kind: str  # "undecoded message", "backwards log time", "truncated last line", "NaN ranges",
    #            "remissions dropped" (ROBOTLASER/RAWLASER remission count differs from beam count)
    detail: str  # e.g. the message name
    count: int
    first_line: int

    def __str__(self) -> str:
        return f"{self.kind} ({self.detail}): {self.count} lines, first at line {self.first_line}"


# ------------------------------------------------------------------------------------------- sniff
def _read_head(path: Path) -> bytes:
    with open(path, "rb") as f:
        raw = f.read(SNIFF_BYTES)
    if not raw.startswith(GZIP_MAGIC):
        return raw
    inflate, out = zlib.decompressobj(16 + zlib.MAX_WBITS), bytearray()
    for i in range(0, len(raw), 256):  # in pieces: a corrupt stream still shows its start
        try:
            out += inflate.decompress(raw[i:i + 256], SNIFF_BYTES - len(out))
        except zlib.error:
            break
        if len(out) >= SNIFF_BYTES:
            break
    return bytes(out)


def sniff(path) -> bool:
    """True when the file's content (gunzipped if it has the gzip magic) reads as a CARMEN log: text
    whose first message line starts with a known CARMEN message name (comments may come first)."""
    try:
        head = _read_head(Path(path))
    except OSError:
        return False
    lines = head.split(b"\n")
    if len(head) >= SNIFF_BYTES and len(lines) > 1:
        lines = lines[:-1]  # the last one may be cut
    carmen_comment = False
    for raw_line in lines:
        if _CONTROL_BYTES_RE.search(raw_line):
            return False  # binary, not text
        text = raw_line.decode("latin-1").strip()
        if text.startswith("#"):
            carmen_comment |= "CARMEN" in text.upper() or "message formats" in text
            continue
        if text:
            return text.split(None, 1)[0] in KNOWN_MESSAGES
    return carmen_comment


# ----------------------------------------------------------------------------------------- numbers
def parse_time_ns(token: str) -> int:
    """Decimal seconds string -> integer nanoseconds, exactly (half-even beyond 9 decimals)."""
    m = _PLAIN_DECIMAL_RE.match(token)
    if m and len(m.group(3) or "") <= 9:
        sign, whole, frac = m.groups()
        ns = int(whole) * 1_000_000_000 + int((frac or "").ljust(9, "0"))
        return -ns if sign else ns
    try:
        d = Decimal(token)
    except InvalidOperation:
        raise ValueError(f"timestamp {token!r} is not a decimal number") from None
    if not d.is_finite():
        raise ValueError(f"timestamp {token!r} is not finite")
    return int((d * 1_000_000_000).to_integral_value(ROUND_HALF_EVEN))


def _finite(token: str, what: str) -> float:
    v = float(token)  # ValueError for non-numbers
    if not math.isfinite(v):
        raise ValueError(f"{what} {token!r} is not finite")
    return v


def _count(token: str, what: str) -> int:
    try:
        n = int(token)
    except ValueError:
        raise ValueError(f"{what} {token!r} is not an integer") from None
    if n < 0:
        raise ValueError(f"{what} {n} is negative")
    return n


def flaser_angles(n_beams: int) -> tuple[float, float]:
    """(angle_min_rad, angle_increment_rad) of an n-beam FLASER/RLASER line (module docstring)."""
    if n_beams in (180, 181):
        return -math.pi / 2, math.pi / 180
    if n_beams in (360, 361):
        return -math.pi / 2, math.pi / 360
    if n_beams in (400, 401):
        return -math.radians(50.0), math.pi / 720
    return -math.pi / 2, math.pi / max(n_beams - 1, 1)


# ------------------------------------------------------------------------------------- line layout
def _expected_fields(name: str, t: list[str]) -> int:
    """Number of tokens a well-formed line of this message has (ValueError for bad counts)."""
    if name in _FRONT_REAR:  # NAME n r*n  lx ly lth  rx ry rth  ts host lts
        return _count(t[1], "beam count") + 11 if len(t) > 1 else 2
    if name in ("ODOM", "TRUEPOS"):  # NAME 6 numbers ts host lts
        return 10
    # ROBOTLASERi / RAWLASERi: NAME type start fov res max acc mode n r*n m rem*m [...] ts host lts
    if len(t) < 9:
        return 9
    n = _count(t[8], "beam count")
    if len(t) < 10 + n:
        return 10 + n
    tail = 11 + 3 if name.startswith("ROBOTLASER") else 3  # poses + 5 speeds/safety | nothing
    return 10 + n + _count(t[9 + n], "remission count") + tail


def _ranges(tokens: list[str], max_m: float, warn: Callable[[str, str], None]) -> np.ndarray:
    r = np.array(tokens, dtype=np.float32)
    if np.isnan(r).any():
        warn("NaN ranges", "kept as NaN")
    r[r >= max_m] = np.inf
    return r


# ---------------------------------------------------------------------------------------- decoders
class _Decoder:
    """Turns one validated message line into records; knows the params seen so far."""

    def __init__(self, params: dict[str, str], max_range_m: float | None, warn) -> None:
        self.params = params
        self.max_range_m = max_range_m
        self.warn = warn

    def decode(self, name: str, t: list[str], stamp_ns: int, log_ns: int) -> list[Record]:
        if name in _FRONT_REAR:
            return self._flaser(name, t, stamp_ns, log_ns)
        if name == "ODOM":
            return [self._odom(t, stamp_ns, log_ns)]
        if name == "TRUEPOS":
            return self._poses("/carmen/TRUEPOS", ("true_pose", "odom_pose"), t[1:7],
                               stamp_ns, log_ns)
        return self._configured_laser(name, t, stamp_ns, log_ns)

    def _laser_max(self, param: str) -> float:
        if self.max_range_m is not None:
            return self.max_range_m
        value = self.params.get(param)
        try:
            return float(value) if value is not None else DEFAULT_LASER_MAX_M
        except ValueError:
            return DEFAULT_LASER_MAX_M

    def _flaser(self, name, t, stamp_ns, log_ns) -> list[Record]:
        n = int(t[1])
        frame, max_param = _FRONT_REAR[name]
        max_m = self._laser_max(max_param)
        angle_min, inc = flaser_angles(n)
        scan = LaserScan(f"/carmen/{name}", stamp_ns, log_ns, frame, angle_min, inc,
                         _ranges(t[2:2 + n], max_m, self.warn), 0.0, max_m)
        poses = self._poses(f"/carmen/{name}", ("laser_pose", "robot_pose"), t[2 + n:8 + n],
                            stamp_ns, log_ns)
        return [scan, *poses]

    def _configured_laser(self, name, t, stamp_ns, log_ns) -> list[Record]:
        start, fov, res, max_m = (_finite(v, "laser configuration value") for v in t[2:6])
        max_m = self.max_range_m if self.max_range_m is not None else max_m
        n = int(t[8])
        m = int(t[9 + n])
        intens = np.array(t[10 + n:10 + n + m], dtype=np.float32) if m == n and n > 0 else None
        if m and m != n:
            self.warn("remissions dropped", f"{name}: {m} remissions for {n} beams")
        frame = _ROBOTLASER_FRAMES.get(name) or _RAWLASER_FRAMES[name]
        scan = LaserScan(f"/carmen/{name}", stamp_ns, log_ns, frame, start, res,
                         _ranges(t[9:9 + n], max_m, self.warn), 0.0, max_m, intens)
        if name in _RAWLASER_FRAMES:
            return [scan]
        pose_tokens = t[10 + n + m:16 + n + m]
        return [scan, *self._poses(f"/carmen/{name}", ("laser_pose", "robot_pose"), pose_tokens,
                                   stamp_ns, log_ns)]

    @staticmethod
    def _poses(prefix, names, tokens, stamp_ns, log_ns) -> list[Pose2D]:
        v = [_finite(x, "pose value") for x in tokens]
        return [Pose2D(f"{prefix}/{names[0]}", stamp_ns, log_ns, "world", v[0], v[1], v[2]),
                Pose2D(f"{prefix}/{names[1]}", stamp_ns, log_ns, "world", v[3], v[4], v[5])]

    @staticmethod
    def _odom(t, stamp_ns, log_ns) -> Odometry:
        x, y, th, tv, rv, _accel = (_finite(v, "odometry value") for v in t[1:7])
        return Odometry("/carmen/ODOM", stamp_ns, log_ns, "odom", "base_link",
                        np.array([x, y, 0.0]), quat_from_yaw(th), _ZERO6,
                        np.array([tv, 0.0, 0.0]), np.array([0.0, 0.0, rv]), _ZERO6)


def _topics_of(name: str) -> tuple[str, ...]:
    if name in _RAWLASER_FRAMES or name == "ODOM":
        return (f"/carmen/{name}",)
    if name == "TRUEPOS":
        return ("/carmen/TRUEPOS/true_pose", "/carmen/TRUEPOS/odom_pose")
    return (f"/carmen/{name}", f"/carmen/{name}/laser_pose", f"/carmen/{name}/robot_pose")


_TOPICS = {name: _topics_of(name) for name in DECODED}


# ---------------------------------------------------------------------------------------- one pass
def _text_lines(path: Path) -> Iterator[tuple[int, str]]:
    """(line number, line with its newline) of a plain or gzip file; gzip errors: LogFormatError."""
    with open(path, "rb") as f:
        is_gzip = f.read(2) == GZIP_MAGIC
    opener = gzip.open if is_gzip else open
    lineno = 0
    with opener(path, "rt", encoding="latin-1", newline="") as f:
        try:
            for line in f:
                lineno += 1
                yield lineno, line
        except (EOFError, OSError, zlib.error) as e:
            raise LogFormatError(f"{path}: gzip stream is truncated or corrupt after line {lineno} "
                                 f"({e}); the lines before it can be read") from None


class _Pass:
    """One streaming pass over the file: validation, skip rules, params and warnings as it goes."""

    def __init__(self, path: Path, max_range_m: float | None) -> None:
        self.path = path
        self.params: dict[str, str] = {}
        self.counts: Counter = Counter()
        self.first_line: dict[tuple[str, str], int] = {}
        self.lineno = 0
        self.n_messages = 0
        self.decoder = _Decoder(self.params, max_range_m, self.warn)

    def warn(self, kind: str, detail: str) -> None:
        self.counts[(kind, detail)] += 1
        self.first_line.setdefault((kind, detail), self.lineno)

    def warnings(self) -> list[CarmenWarning]:
        return [CarmenWarning(k, d, c, self.first_line[(k, d)])
                for (k, d), c in self.counts.items()]

    def _param(self, t: list[str]) -> None:
        # "PARAM name value [ipc_ts] host logger_ts"; aces writes "PARAM name value nohost 0"
        if len(t) >= 3:
            self.params[t[1]] = t[2] if len(t) <= 6 else " ".join(t[2:-3])

    def records(self, wanted: frozenset[str] | None) -> Iterator[Record]:
        last_log_ns, last_line, n_back = None, 0, 0
        for self.lineno, line in _text_lines(self.path):
            t = line.split()
            if not t or t[0].startswith("#"):
                continue
            name = t[0]
            if name not in DECODED:
                self._other(name, t)
                continue
            try:
                log_ns = self._checked_log_time(name, t, line)
                if log_ns is None or (last_log_ns is not None and log_ns < last_log_ns):
                    if log_ns is not None:
                        self.warn("backwards log time", name)
                        n_back = self._check_recovers(n_back + 1, last_line, last_log_ns)
                    continue
                last_log_ns, last_line, n_back = log_ns, self.lineno, 0
                self.n_messages += 1
                if wanted is not None and wanted.isdisjoint(_TOPICS[name]):
                    continue
                recs = self.decoder.decode(name, t, parse_time_ns(t[-3]), log_ns)
            except ValueError as e:
                raise LogFormatError(f"{self.path}:{self.lineno}: {name} line: {e}") from None
            yield from (r for r in recs if wanted is None or r.topic in wanted)
        if self.n_messages == 0 and not self.params:
            raise LogFormatError(f"{self.path}: no CARMEN message lines (FLASER, ODOM, PARAM, ...)")

    def _check_recovers(self, n_back: int, last_line: int, last_log_ns: int) -> int:
        """Isolated backwards lines are skipped; a log time that never comes back is fatal."""
        if n_back > MAX_CONSECUTIVE_BACKWARDS:
            raise LogFormatError(
                f"{self.path}:{self.lineno}: the last {n_back} message lines all have logger times "
                f"before {last_log_ns / 1e9:.6f} s, set by line {last_line}; the log is not in "
                "time order (a jump forward at that line?)")
        return n_back

    def _other(self, name: str, t: list[str]) -> None:
        if name == "PARAM":
            self._param(t)
        elif _NAME_RE.match(name):
            self.warn("undecoded message", name)
        else:
            raise LogFormatError(f"{self.path}:{self.lineno}: {name[:30]!r} is not a CARMEN "
                                 "message name or comment; this is not CARMEN text")

    def _checked_log_time(self, name: str, t: list[str], line: str) -> int | None:
        """Logger time of a well-formed line; None for a truncated last line (warned)."""
        expected = _expected_fields(name, t)
        if len(t) != expected:
            if not line.endswith("\n"):
                self.warn("truncated last line", name)
                return None
            raise ValueError(f"{len(t)} fields, expected {expected}")
        return parse_time_ns(t[-1])


# ------------------------------------------------------------------------------------------ reader
_RECORD_TYPE_OF = {"/laser_pose": "Pose2D", "/robot_pose": "Pose2D", "/true_pose": "Pose2D",
                   "/odom_pose": "Pose2D"}


class CarmenReader:
    """A CARMEN log as a ``LogReader``: ``with CarmenReader(path) as r: r.iter_records()``."""

    format_name = "carmen"
    count_source = "the reader's first pass"

    def __init__(self, path, *, max_range_m: float | None = None) -> None:
        self.path = Path(path)
        self.max_range_m = max_range_m
        self._open = False
        self._index: _Pass | None = None
        self._topics: list[TopicInfo] | None = None

    def __enter__(self) -> "CarmenReader":
        if not self.path.is_file():
            raise LogFormatError(f"{self.path}: no such file")
        if not sniff(self.path):
            raise LogFormatError(f"{self.path}: not a CARMEN log (its first message line is not "
                                 "FLASER, ODOM, PARAM, ROBOTLASER1, ...)")
        self._open = True
        return self

    def __exit__(self, *exc) -> None:
        self._open = False

    @property
    def compression(self) -> str:
        """"gzip" or "none", from the file's magic bytes."""
        with open(self.path, "rb") as f:
            return "gzip" if f.read(2) == GZIP_MAGIC else "none"

    def _check_open(self) -> None:
        if not self._open:
            raise ReaderNotOpenError(f"CarmenReader({self.path}) is not open; "
                                     "use it in a with-block")

    def _ensure_index(self) -> _Pass:
        """One full decoding pass (about 0.5 s for fr079): topic counts, params, warnings."""
        self._check_open()
        if self._index is None:
            index = _Pass(self.path, self.max_range_m)
            counts: Counter = Counter()
            beams: dict[str, set] = {}
            for rec in index.records(None):
                counts[rec.topic] += 1
                if isinstance(rec, LaserScan):
                    beams.setdefault(rec.topic, set()).add(rec.n_beams)
            self._topics = [self._topic_info(name, n, beams.get(name), index)
                            for name, n in counts.items()]
            self._index = index
        return self._index

    @staticmethod
    def _topic_info(name: str, count: int, beams: set | None, index: _Pass) -> TopicInfo:
        message = name.split("/")[2]
        suffix = name[len("/carmen/") + len(message):]
        record_type = _RECORD_TYPE_OF.get(suffix) or (
            "Odometry" if message == "ODOM" else "LaserScan")
        skipped = sum(c for (k, d), c in index.counts.items() if d == message and k != "NaN ranges")
        extra = {"skipped_lines": skipped}
        if beams:
            extra["n_beams"] = sorted(beams)
        return TopicInfo(name, f"carmen/{message}", count, record_type, extra)

    def topics(self) -> list[TopicInfo]:
        self._ensure_index()
        return list(self._topics or [])

    def params(self) -> dict[str, str]:
        return dict(self._ensure_index().params)

    def warnings(self) -> list[CarmenWarning]:
        """Anomalies skipped or kept (see module docstring), from a full pass over the file."""
        return self._ensure_index().warnings()

    def iter_records(self, topics: Sequence[str] | None = None) -> Iterator[Record]:
        """Records of the given topics (all if None), streamed in log-time (= file) order."""
        self._check_open()
        wanted = None if topics is None else self._resolve(topics)
        return _Pass(self.path, self.max_range_m).records(wanted)

    def _resolve(self, topics: Sequence[str]) -> frozenset[str]:
        if isinstance(topics, str):
            topics = [topics]
        names = {"/" + t.lstrip("/") for t in topics}
        present = {info.name for info in self.topics()}
        missing = sorted(names - present)
        if missing:
            raise TopicError(f"topic(s) {', '.join(missing)} not in {self.path}; topics present: "
                             f"{', '.join(sorted(present)) or 'none'}")
        return frozenset(names)
