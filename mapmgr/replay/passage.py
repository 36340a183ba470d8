"""A door passage a log ended in, carried over to the log that continues it (issue 17).

A log cut just after a door (the robot crossed, the place check found nothing, the link point
was begun, and the configuration choice was still measuring the new side) used to lose the
link point: EndOfLog finished the run, and the next session was localised somewhere (or not)
and mapped the new side into an old map. The link point needs the robot's motion from the
crossing to the new map's first scan, which only a log that *continues* the first one has.

So at EndOfLog with a link point begun (state START_MAPPING), or with the image place check
still comparing (KILL_MAPPING: the place the door leads to not yet known), the run stores its open passage
in the workspace (``meta`` key ``open_passage``, JSON): the map left and the robot's pose there
at the crossing, its covariance, the crossing time, the odometry from the crossing to the log's
end, the images kept around the crossing (for the link point's front and rear images) and the
laser's view of the place. A run that ends otherwise clears it.

The next replay into the workspace takes it up (``replay.start``) only when its log begins
within ``carry_passage_max_gap_s`` of the first log's end (one recording split in two files, as
``rosbag record --split`` makes; a log of another day does not continue any passage): it
starts as "record a new map" with the link point begun, the configuration choice measures its
first seconds, and the new map starts with the link point into it, as in one replay (event
``PassageCarried``, no global search). A passage whose image check was still running is first
checked again with the next log's front images (the same places and sides, ``places.PlaceCheck``):
not recognised, it is carried; recognised, or undecided by the log's end, it is not (the place
behind the door is known: the global search finds the robot there). Otherwise the passage is
left, and the session is localised as any other. A laser place check (no camera) still running
at the end is not carried.
"""
from __future__ import annotations

import base64
import json
from dataclasses import dataclass

import numpy as np

from readers.records import Image, JpegImage

KEY = "open_passage"


@dataclass(frozen=True)
class OpenPassage:
    map_a: int  # the map left
    pose_a: np.ndarray  # the robot's base pose in it at the crossing
    cov: np.ndarray  # 3x3
    crossing_log_ns: int  # the crossing, log time
    crossing_stamp_ns: int  # the crossing on the scans' stamp clock
    end_log_ns: int  # the first log's last record
    odometry: np.ndarray  # (K, 4): stamp_ns, x, y, yaw from just before the crossing to the end
    images: tuple[tuple[str, Image], ...]  # (front | rear, image) kept around the crossing
    laser_view: np.ndarray | None  # (N, 2) the laser's view of the place, in the crossing pose's frame
    check: dict | None = None  # the image place check still running at the end: {"sides": {place key:
    # [sides]}, "started_ns"}; None: it had answered (not recognised) and the link point was begun

    def to_json(self) -> str:
        imgs = []
        for side, im in self.images:
            if isinstance(im, JpegImage) and im.jpeg:
                data, fmt = bytes(im.jpeg), "jpeg"
            else:
                from mapmgr.store import encode_image
                data, fmt = encode_image(np.asarray(im.pixels), "png"), "png"
            imgs.append({"side": side, "topic": im.topic, "stamp_ns": int(im.stamp_ns), "log_time_ns": int(im.log_time_ns),
                         "frame_id": im.frame_id, "encoding": im.encoding, "format": fmt,
                         "data": base64.b64encode(data).decode("ascii")})
        return json.dumps({"map_a": int(self.map_a), "pose_a": [float(v) for v in self.pose_a],
                           "cov": np.asarray(self.cov, dtype=float).tolist(), "crossing_log_ns": int(self.crossing_log_ns),
                           "crossing_stamp_ns": int(self.crossing_stamp_ns), "end_log_ns": int(self.end_log_ns),
                           "odometry": [[int(r[0]), float(r[1]), float(r[2]), float(r[3])] for r in self.odometry],
                           "images": imgs,
                           "laser_view": None if self.laser_view is None else
                           np.round(np.asarray(self.laser_view, dtype=float), 4).tolist(), "check": self.check})

    @classmethod
    def from_json(cls, text: str) -> "OpenPassage":
        d = json.loads(text)
        from mapmgr.store import decode_image
        imgs = []
        for i in d["images"]:
            data = base64.b64decode(i["data"])
            px = decode_image(data)
            kw = dict(topic=i["topic"], stamp_ns=int(i["stamp_ns"]), log_time_ns=int(i["log_time_ns"]),
                      frame_id=i["frame_id"], pixels=px, encoding=i["encoding"])
            imgs.append((i["side"], JpegImage(**kw, jpeg=data) if i["format"] == "jpeg" else Image(**kw)))
        odo = np.array(d["odometry"], dtype=np.float64).reshape(-1, 4)
        return cls(int(d["map_a"]), np.array(d["pose_a"], dtype=np.float64), np.array(d["cov"], dtype=np.float64),
                   int(d["crossing_log_ns"]), int(d["crossing_stamp_ns"]), int(d["end_log_ns"]), odo, tuple(imgs),
                   None if d["laser_view"] is None else np.array(d["laser_view"], dtype=np.float64).reshape(-1, 2),
                   d.get("check"))

    def summary(self) -> dict:
        return {"map_left": self.map_a, "pose_at_crossing": [round(float(v), 4) for v in self.pose_a],
                "crossing_log_time_ns": self.crossing_log_ns, "first_log_end_ns": self.end_log_ns}


def stored(ws) -> OpenPassage | None:
    """The workspace's open passage (None: the last run did not end in one)."""
    text = ws.meta(KEY)
    return OpenPassage.from_json(text) if text else None


def first_log_time(log, topics) -> int | None:
    """The log time of the log's first replayed record."""
    for rec in log.iter_records(topics):
        return int(rec.log_time_ns)
    return None
