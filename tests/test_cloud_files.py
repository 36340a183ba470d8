"""PCD and PLY files: every field kept, every bad file one line naming the file and the row.

Issue 12: an ASCII PCD whose rows have different numbers of values raised a ValueError traceback
from numpy. Open3D's readers were considered instead of our parser; on the same files they return
points made of uninitialised memory (ragged ASCII rows, a truncated PLY), which these tests pin.
"""
from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from readers.core.errors import LogFormatError
from readers.pcd import lzf_decompress, read_cloud

REPO = Path(__file__).resolve().parents[1]
HEAD = ("VERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\n"
        "COUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n")
POINTS = [(1.0, 2.0, 3.0, 10.0, 0), (-1.5, 0.25, 9.0, 20.0, 15), (4.0, 5.0, 6.0, 30.0, 7)]


def _pcd(path: Path, body: str, n: int = 3) -> Path:
    path.write_text(HEAD.format(n=n, data="ascii") + body)
    return path


def _lzf_literals(raw: bytes) -> bytes:
    """The simplest valid LZF stream: literal runs of up to 32 bytes (what lzf_decompress reads
    with ctrl < 32)."""
    return b"".join(bytes([len(raw[i:i + 32]) - 1]) + raw[i:i + 32]
                    for i in range(0, len(raw), 32))


def test_ragged_ascii_pcd_names_file_line_and_point(tmp_path):
    p = _pcd(tmp_path / "r.pcd", "1 2 3 10 0\n1 2 3 10\n4 5 6 30 7\n")
    with pytest.raises(LogFormatError) as exc:
        read_cloud(p)
    assert str(exc.value) == (f"{p}:12: point 2 has 4 values; the header's FIELDS and COUNT "
                              f"need 5")


def test_ragged_ascii_pcd_through_the_cli_is_one_line_and_exit_2(tmp_path):
    p = _pcd(tmp_path / "r.pcd", "1 2 3 10 0\n1 2 3 10 0 5\n4 5 6 30 7\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = subprocess.run([sys.executable, "-m", "cli.main", "icp", str(p), str(p)],
                         capture_output=True, text=True, env=env)
    assert run.returncode == 2
    assert run.stderr.strip() == (f"mapmgr: error: {p}:12: point 2 has 6 values; the header's "
                                  f"FIELDS and COUNT need 5")


@pytest.mark.parametrize("body,match", [
    ("1 2 3 10 0\n1 2 x 10 0\n4 5 6 30 7\n", r"r.pcd:12: point 2: not a number"),
    ("1 2 3 10 0\n1 2 3 10 70000\n4 5 6 30 7\n", r"field 'ring': value 70000.0 of row 2 does "
                                                 r"not fit its type uint16"),
    ("1 2 3 10 0\n1 2 3 10 nan\n4 5 6 30 7\n", r"field 'ring': value nan"),
    ("1 2 3 10 0\n", r"1 ascii rows, header says 3"),
])
def test_bad_ascii_values_are_one_error(tmp_path, body, match):
    with pytest.raises(LogFormatError, match=match):
        read_cloud(_pcd(tmp_path / "r.pcd", body))


@pytest.mark.parametrize("header,match", [
    ("FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n", "one value per field"),
    ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH a\nPOINTS 1\nDATA ascii\n", "WIDTH 'a' is not"),
    ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 1\nDATA ascii\n", "POINTS 1 but"),
    ("FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n", "size 3 for 'z'"),
    ("FIELDS x y x\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n", "not usable"),
    ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 2 1\nWIDTH 1\nPOINTS 1\nDATA ascii\n",
     "field 'y' has COUNT 2"),
    ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA\n", "unknown PCD DATA"),
    ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\n", "no DATA line"),
])
def test_bad_pcd_headers_are_one_error(tmp_path, header, match):
    p = tmp_path / "h.pcd"
    p.write_text("VERSION 0.7\n" + header + "1 2 3\n")
    with pytest.raises(LogFormatError, match=match):
        read_cloud(p)


def test_ascii_pcd_keeps_intensity_and_ring(tmp_path):
    body = "".join(" ".join(str(v) for v in pt) + "\n" for pt in POINTS)
    pc = read_cloud(_pcd(tmp_path / "a.pcd", body))
    np.testing.assert_array_equal(pc.xyz_m, np.array([pt[:3] for pt in POINTS], np.float32))
    np.testing.assert_array_equal(pc.intensity, [10.0, 20.0, 30.0])
    assert pc.ring.dtype == np.uint16 and pc.ring.tolist() == [0, 15, 7]


def _binary_columns() -> bytes:
    """The three points as PCL's binary_compressed lays them out: column after column."""
    cols = [np.array([pt[k] for pt in POINTS], "<f4").tobytes() for k in range(4)]
    return b"".join(cols) + np.array([pt[4] for pt in POINTS], "<u2").tobytes()


def test_binary_compressed_pcd_roundtrip(tmp_path):
    raw = _binary_columns()
    comp = _lzf_literals(raw)
    p = tmp_path / "c.pcd"
    p.write_bytes(HEAD.format(n=3, data="binary_compressed").encode()
                  + struct.pack("<II", len(comp), len(raw)) + comp)
    pc = read_cloud(p)
    assert pc.ring.tolist() == [0, 15, 7] and pc.intensity.tolist() == [10.0, 20.0, 30.0]


@pytest.mark.parametrize("sizes,match", [((None, 60), "says 60 bytes uncompressed; 3 points "
                                                       "of 18 bytes need 54"),
                                         ((500, 54), "truncated: compressed PCD says 500")])
def test_binary_compressed_pcd_sizes_checked_before_work(tmp_path, sizes, match):
    raw = _binary_columns()
    comp = _lzf_literals(raw)
    comp_size = len(comp) if sizes[0] is None else sizes[0]
    p = tmp_path / "c.pcd"
    p.write_bytes(HEAD.format(n=3, data="binary_compressed").encode()
                  + struct.pack("<II", comp_size, sizes[1]) + comp)
    with pytest.raises(LogFormatError, match=match):
        read_cloud(p)


@pytest.mark.parametrize("stream", [bytes([5]) + b"ab",  # literal run past the end
                                    bytes([0]) + b"a" + bytes([0x20]),  # back reference cut
                                    bytes([0]) + b"a" + bytes([0xE0]),  # long reference cut
                                    bytes([0]) + b"a" + bytes([0x20, 5])])  # before the start
def test_corrupt_lzf_streams_are_errors(stream):
    with pytest.raises(LogFormatError, match="corrupt LZF"):
        lzf_decompress(stream, 100)


def test_lzf_overlapping_back_reference():
    """A reference that overlaps the bytes it writes repeats them (LZF's run encoding)."""
    assert lzf_decompress(bytes([0]) + b"a" + bytes([(5 << 5) | 0, 0]), 8) == b"aaaaaaaa"


# PLY -----------------------------------------------------------------------------------------
PLY_HEAD = ("ply\nformat {fmt} 1.0\ncomment made by hand\nelement vertex {n}\nproperty float x\n"
            "property float y\nproperty float z\nproperty float intensity\n"
            "property ushort ring\nelement face 0\nproperty list uchar int vertex_indices\n"
            "end_header\n")


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_keeps_intensity_and_ring_in_every_encoding(tmp_path, fmt):
    head = PLY_HEAD.format(fmt=fmt, n=3).encode()
    if fmt == "ascii":
        body = "".join(" ".join(str(v) for v in pt) + "\n" for pt in POINTS).encode()
    else:
        o = "<" if fmt == "binary_little_endian" else ">"
        dt = np.dtype([("x", o + "f4"), ("y", o + "f4"), ("z", o + "f4"), ("i", o + "f4"),
                       ("r", o + "u2")])
        body = np.array(POINTS, dtype=dt).tobytes()
    p = tmp_path / "c.ply"
    p.write_bytes(head + body)
    pc = read_cloud(p)
    np.testing.assert_array_equal(pc.xyz_m, np.array([pt[:3] for pt in POINTS], np.float32))
    assert pc.intensity.tolist() == [10.0, 20.0, 30.0] and pc.ring.tolist() == [0, 15, 7]


def test_ply_written_by_open3d(tmp_path):
    import open3d as o3d

    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.array([[0.0, 0, 0], [1, 2, 3], [np.nan, 0, 0]]))
    o3d.io.write_point_cloud(str(tmp_path / "c.ply"), pc)
    assert read_cloud(tmp_path / "c.ply").xyz_m.tolist() == [[0, 0, 0], [1, 2, 3]]


def test_truncated_binary_ply_is_an_error_where_open3d_returns_garbage(tmp_path):
    import open3d as o3d

    dt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty double x\n"
            "property double y\nproperty double z\nend_header\n").encode()
    p = tmp_path / "t.ply"
    p.write_bytes(head + np.ones(10, dtype=dt).tobytes())
    with pytest.raises(LogFormatError, match="truncated: 240 data bytes, the header's "
                                             "elements need 24000"):
        read_cloud(p)
    theirs = np.asarray(o3d.io.read_point_cloud(str(p)).points)
    assert len(theirs) in (0, 1000)  # Open3D: either nothing or 990 invented points


@pytest.mark.parametrize("text,match", [
    ("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
     "property float z\nend_header\n1 2 3\n1 2\n", r"t.ply:9: vertex 2 has 2 values"),
    ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
     "property float z\nend_header\n1 2 3\n", "truncated: 2 vertex lines, header says 3"),
    ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
     "no x y z fields"),
    ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n",
     r"t.ply:4: expected 'property TYPE NAME'"),
    ("ply\nformat binary_middle_endian 1.0\nend_header\n", "PLY format 'binary_middle_endian"),
    ("ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", "expected 'element NAME COUNT'"),
    ("ply\nformat ascii 1.0\nelement face 1\nend_header\n", "no 'vertex' element"),
    ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "no 'end_header'"),
    ("ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uchar int v\n"
     "element vertex 1\nproperty float x\nend_header\n", "before 'vertex' cannot be skipped"),
])
def test_bad_ply_files_are_one_error(tmp_path, text, match):
    p = tmp_path / "t.ply"
    p.write_text(text)
    with pytest.raises(LogFormatError, match=match):
        read_cloud(p)


def test_ragged_ascii_pcd_is_garbage_through_open3d(tmp_path):
    """Why the parser is ours: Open3D turns the short row into invented numbers, silently."""
    import open3d as o3d

    p = tmp_path / "r.pcd"
    p.write_text("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
                 "HEIGHT 1\nPOINTS 3\nDATA ascii\n1 2 3\n1 2\n4 5 6\n")
    theirs = o3d.t.io.read_point_cloud(str(p)).point.positions.numpy()
    assert theirs.shape == (3, 3)  # three points from two complete rows, and no error
    with pytest.raises(LogFormatError, match=r"r.pcd:11: point 2 has 2 values"):
        read_cloud(p)


def test_an_empty_ascii_pcd_with_an_integer_field_is_an_empty_cloud(tmp_path):
    """Found by fuzzing: 0 points and a ``U`` field raised a numpy reshape error."""
    p = tmp_path / "e.pcd"
    p.write_text("VERSION 0.7\nFIELDS x y z ring\nSIZE 4 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 1\n"
                 "WIDTH 0\nHEIGHT 1\nPOINTS 0\nDATA ascii\n")
    pc = read_cloud(p)
    assert pc.n_points == 0 and pc.ring.tolist() == [] and pc.ring.dtype == np.uint16
