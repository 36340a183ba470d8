"""Reader benchmarks: full reader vs a bare rosbags loop, PointCloud2 decoding, bounded memory.

    .venv/bin/python bench/bench_readers.py            # full run (writes ~1.1 GB in a temp dir)
    .venv/bin/python bench/bench_readers.py --quick    # small run

1. Throughput on LaserScan + Odometry logs (ROS1, ROS2 sqlite3, MCAP), written with rosbags'
   writers: the full reader (``open_log``, records decoded to numpy) against a bare rosbags
   read-and-deserialise loop over the same file in the same run. Target ratio >= 0.8.
2. PointCloud2 decoding (padded, reordered fields, NaNs) in points/s.
3. Peak memory (ru_maxrss of a fresh subprocess) reading a ~1 GB log vs a ~100 MB one.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from readers import open_log  # noqa: E402
from readers.pointcloud import decode_points  # noqa: E402
from tests.support import roslogs as rl  # noqa: E402

S = 10**9
T0 = 1_700_000_000 * S


def scan_odom_msgs(n: int, beams: int):
    ranges = np.linspace(0.5, 20.0, beams, dtype=np.float32)
    for i in range(n):
        t = T0 + i * S // 40
        if i % 2:
            yield rl.Msg("/odom", "nav_msgs/msg/Odometry", t, lambda s, i=i, t=t: rl.odometry(
                s, t, (0.01 * i, 0.0, 0.0), (0, 0, 0, 1)))
        else:
            yield rl.Msg("/scan", "sensor_msgs/msg/LaserScan", t, lambda s, t=t: rl.laser_scan(
                s, t, "laser", ranges, ranges))


def write_log(kind: str, path: Path, n: int, beams: int) -> Path:
    msgs = list(scan_odom_msgs(n, beams))
    if kind == "ros1":
        return rl.write_ros1(path, msgs)
    if kind == "ros2-sqlite3":
        return rl.write_ros2(path, msgs, storage="sqlite3")
    return rl.write_mcap(path, msgs, encoding="cdr")


_BARE_STORES = {}


def bare_loop(kind: str, path: Path) -> int:
    """The baseline: rosbags reads the container and deserialises every message (its store is
    built once per process, so its generated deserialisers are reused across repeats)."""
    from rosbags.typesys import Stores, get_typestore
    ros1 = kind == "ros1"
    if ros1:
        from rosbags.rosbag1 import Reader
    else:
        from rosbags.rosbag2 import Reader
    if ros1 not in _BARE_STORES:
        _BARE_STORES[ros1] = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    store = _BARE_STORES[ros1]
    des = store.deserialize_ros1 if ros1 else store.deserialize_cdr
    n = 0
    with Reader(path) as reader:
        for conn, _, data in reader.messages():
            des(data, conn.msgtype)
            n += 1
    return n


def full_reader(path: Path) -> int:
    n = 0
    with open_log(path) as log:
        for _ in log:
            n += 1
    return n


def best_rate(fn, *args, repeat: int) -> tuple[float, float, int]:
    """(best msg/s by CPU time of this process, best msg/s by wall time, count)."""
    cpu = wall = 0.0
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        n = fn(*args)
        cpu = max(cpu, n / (time.process_time() - c))
        wall = max(wall, n / (time.perf_counter() - t))
    return cpu, wall, n


def bench_throughput(tmp: Path, n: int, repeat: int) -> None:
    print(f"\n[1] throughput: {n} messages (LaserScan 720 beams + Odometry), best of {repeat}, "
          f"interleaved; msg/s by CPU time of this process (wall time in brackets: the machine "
          f"is shared)")
    print(f"{'log':<14}{'bare rosbags msg/s':>28}{'full reader msg/s':>28}{'ratio':>7}"
          f"{'(wall)':>8}")
    for kind, name in (("ros1", "t.bag"), ("ros2-sqlite3", "t2"), ("mcap", "t.mcap")):
        path = write_log(kind, tmp / name, n, 720)
        full_reader(path)  # warm both: typestore code generation, page cache
        bare_loop(kind, path)
        bare = full = bare_w = full_w = 0.0
        for _ in range(repeat):  # interleaved, best of each: the machine is shared
            b, bw, n_bare = best_rate(bare_loop, kind, path, repeat=1)
            f, fw, n_full = best_rate(full_reader, path, repeat=1)
            bare, full = max(bare, b), max(full, f)
            bare_w, full_w = max(bare_w, bw), max(full_w, fw)
        assert n_bare == n_full == n, (n_bare, n_full, n)
        print(f"{kind:<14}{bare:>18,.0f} ({bare_w:>7,.0f}){full:>18,.0f} ({full_w:>7,.0f})"
              f"{full / bare:>7.2f}{full_w / bare_w:>8.2f}")


def bench_pointcloud(n_points: int, repeat: int) -> None:
    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(n_points, 3)).astype(np.float32)
    xyz[::50] = np.nan
    rec = np.zeros(n_points, dtype=np.dtype({"names": ["x", "y", "z", "i", "r"],
                                             "formats": ["<f4", "<f4", "<f4", "<f4", "<u2"],
                                             "offsets": [0, 4, 8, 16, 20], "itemsize": 32}))
    rec["x"], rec["y"], rec["z"] = xyz.T
    rec["i"], rec["r"] = 1.0, 7
    data = rec.tobytes()
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 16, 7), ("ring", 20, 4)]
    best = 0.0
    for _ in range(repeat):
        t = time.perf_counter()
        decode_points(data, fields, height=1, width=n_points, point_step=32,
                      row_step=32 * n_points, big_endian=False)
        best = max(best, n_points / (time.perf_counter() - t))
    print(f"\n[2] PointCloud2 decode ({n_points} points, point_step 32, intensity+ring, 2% NaN): "
          f"{best / 1e6:,.1f} M points/s")
    be = data  # the same bytes read as big-endian: a byte-swapping pass on top
    t = time.perf_counter()
    decode_points(be, fields, height=1, width=n_points, point_step=32, row_step=32 * n_points,
                  big_endian=True)
    print(f"    big-endian variant: {n_points / (time.perf_counter() - t) / 1e6:,.1f} M points/s")


# VmHWM (peak RSS of this address space) rather than ru_maxrss: Linux carries ru_maxrss over
# fork+exec, so a child would report at least its parent's size.
MEM_PROBE = """
import sys, tracemalloc
sys.path.insert(0, {repo!r})
from readers import open_log
tracemalloc.start()
n = 0
with open_log(sys.argv[1]) as log:
    for r in log:
        n += 1
peak_py = tracemalloc.get_traced_memory()[1]
hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]
print(n, hwm, peak_py)
"""


def peak_rss_kb(path: Path) -> tuple[int, int, int]:
    """(records read, peak RSS in KiB, peak Python allocations in bytes) of a fresh process."""
    out = subprocess.run([sys.executable, "-c", MEM_PROBE.format(repo=str(REPO)), str(path)],
                         capture_output=True, text=True, check=True).stdout.split()
    return int(out[0]), int(out[1]), int(out[2])


def _payloads(ros_version: int, beams: int) -> tuple[bytes, bytes]:
    store = rl.store_for(ros_version)
    ser = store.serialize_ros1 if ros_version == 1 else store.serialize_cdr
    ranges = np.random.default_rng(0).uniform(0.1, 30.0, beams).astype(np.float32)
    scan = ser(rl.laser_scan(store, T0, "laser", ranges), "sensor_msgs/msg/LaserScan")
    odom = ser(rl.odometry(store, T0, (1, 2, 3), (0, 0, 0, 1)), "nav_msgs/msg/Odometry")
    return bytes(scan), bytes(odom)


def write_sized(kind: str, path: Path, target_bytes: int, beams: int) -> Path:
    """A LaserScan + Odometry log of about ``target_bytes`` (payloads serialised once)."""
    scan, odom = _payloads(1 if kind == "ros1" else 2, beams)
    n = max(2, 2 * (target_bytes // (len(scan) + len(odom) + 120)))
    items = ((i % 2, T0 + i * S // 40) for i in range(n))
    store = rl.store_for(1 if kind == "ros1" else 2)
    if kind == "mcap":
        from mcap.writer import CompressionType, Writer
        with path.open("wb") as f:
            w = Writer(f, compression=CompressionType.NONE)  # sizes on disk = data read
            w.start(profile="ros2", library="bench")
            cids = []
            for topic, mtype in (("/scan", "sensor_msgs/msg/LaserScan"),
                                 ("/odom", "nav_msgs/msg/Odometry")):
                sid = w.register_schema(mtype, "ros2msg",
                                        store.generate_msgdef(mtype, ros_version=2)[0].encode())
                cids.append(w.register_channel(topic, "cdr", sid))
            for which, t in items:
                w.add_message(cids[which], log_time=t, data=odom if which else scan,
                              publish_time=t)
            w.finish()
        return path
    if kind == "ros1":
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer
        writer = Writer(path, version=9)
    with writer as w:
        conns = [w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store),
                 w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)]
        for which, t in items:
            w.write(conns[which], t, odom if which else scan)
    return path


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size


def bench_memory(tmp: Path, small_mb: int, big_mb: int, beams: int) -> None:
    print(f"\n[3] peak memory (VmHWM of a fresh subprocess that streams the whole log), "
          f"LaserScan ({beams} beams) + Odometry")
    for kind, name in (("ros1", "m.bag"), ("ros2-sqlite3", "m2"), ("mcap", "m.mcap")):
        rss = []
        for mb in (small_mb, big_mb):
            path = write_sized(kind, tmp / f"{mb}_{name}", mb * 2**20, beams)
            n, kb, py = peak_rss_kb(path)
            rss.append(kb)
            print(f"    {kind:<13}{_size(path) / 2**20:8.0f} MiB, {n:>8} records: peak RSS "
                  f"{kb / 1024:7.1f} MiB, peak Python allocations {py / 2**20:6.1f} MiB")
            shutil.rmtree(path) if path.is_dir() else path.unlink()
        print(f"    {kind:<13}ratio big/small: {rss[1] / rss[0]:.2f} (target <= 1.20)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small logs, fewer repeats")
    args = ap.parse_args(argv)
    n, repeat = (10000, 3) if args.quick else (60000, 5)
    with tempfile.TemporaryDirectory(prefix="bench_readers_") as d:
        tmp = Path(d)
        bench_throughput(tmp, n, repeat)
        bench_pointcloud(100_000 if args.quick else 1_000_000, repeat)
        if args.quick:
            bench_memory(tmp, 10, 100, 1440)
        else:
            bench_memory(tmp, 100, 1024, 1440)


if __name__ == "__main__":
    main()
