"""Cut a CARMEN log (plain or gzip) into consecutive pieces at log times: several recordings of
one tour, as ``split_mcap`` does for MCAP.

The pieces are consecutive runs of the file's lines: a piece begins at the first message line
(laser, odometry, true pose) whose logger timestamp (the last field) reaches its cut; other
lines (GMapping's NEFF) stay with the message before them; PARAM and comment lines go to every
piece (a new recording writes its parameters again)."""
from __future__ import annotations

import gzip
from pathlib import Path


MESSAGES = ("FLASER", "RLASER", "ODOM", "TRUEPOS", "ROBOTLASER1", "ROBOTLASER2",
            "RAWLASER1", "RAWLASER2", "RAWLASER3", "RAWLASER4")


def _open(path: Path):
    with open(path, "rb") as f:
        gz = f.read(2) == b"\x1f\x8b"
    return gzip.open(path, "rt") if gz else open(path, "rt")


def split_carmen(src: Path, cuts_s: list[float], out_dir: Path) -> list[Path]:
    """``src`` cut at ``cuts_s`` seconds after its first message line: len(cuts_s) + 1 files."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with _open(src) as f:
        lines = f.readlines()
    common, timed = [], []
    t = float("-inf")
    for ln in lines:
        word = ln.split(maxsplit=1)[0] if ln.strip() else ""
        if not word or word.startswith("#") or word == "PARAM":
            common.append(ln)
            continue
        if word in MESSAGES:
            t = float(ln.split()[-1])
        timed.append((t, ln))
    t0 = min(t for t, _ in timed if t != float("-inf"))
    # cut in file order, at the first message logged at or after each cut (a log whose logger
    # times step back a little keeps its lines where they were)
    bounds, k = [], 0
    for i, (t, _) in enumerate(timed):
        while k < len(cuts_s) and t >= t0 + sorted(cuts_s)[k]:
            bounds.append(i)
            k += 1
    bounds += [len(timed)] * (len(cuts_s) - len(bounds))
    stem = src.name.split(".")[0]
    paths = []
    for k, (lo, hi) in enumerate(zip([0] + bounds, bounds + [len(timed)])):
        path = out_dir / f"{stem}.part{k}.log"
        path.write_text("".join(common) + "".join(ln for _, ln in timed[lo:hi]))
        paths.append(path)
    return paths
