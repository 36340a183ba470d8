"""Broken and foreign input: one-line LogFormatError naming the file and the problem; the CLI
prints one line on stderr, exits 2 and shows no traceback."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from readers import open_log
from readers.core.errors import LogFormatError
from readers.rosbase import EmptyLogError
from tests.support import roslogs as rl
from tests.support.roslogs import base_msgs, one_tf_type

REPO = Path(__file__).resolve().parents[1]
MAPMGR = REPO / ".venv" / "bin" / "mapmgr"

# path under bags/ → words the message must contain
BROKEN = {
    "rosbag.js/empty-file.bag": ["empty file", "0 bytes"],
    "rosbag.js/no-messages.bag": ["no chunks", "0 messages"],
    "rosbag.js/asci-file.txt": ["not a log", "12345678"],
    "rosbag2/mcap_wrong_rmw_test": ["serialization format", "wrong_format"],
    "rosbag2/sqlite3_wrong_rmw_test": ["serialization format", "wrong_format"],
    "rosbag2/mcap_wrong_rmw_test/wrong_rmw_test_0.mcap": ["message encoding", "wrong_format"],
    "rosbag2/mcap_reindex_test_bags_multiple_files": [
        "without metadata.yaml", "read directly", "mapmgr info", "multiple_files_0.mcap",
        "multiple_files_2.mcap"],
    "rosbag2/empty_bag": ["declares 2 topic(s)", "0 messages"],
}


def _read(path):
    with open_log(path) as log:
        return list(log)


@pytest.mark.parametrize("rel", sorted(BROKEN))
def test_broken_real_file_one_line_error(rel, shared_data):
    path = shared_data / "bags" / rel
    with pytest.raises(LogFormatError) as err:
        _read(path)
    text = str(err.value)
    assert "\n" not in text and str(path) in text
    for word in BROKEN[rel]:
        assert word in text


def test_empty_logs_are_their_own_error_class(shared_data):
    for rel in ("rosbag.js/no-messages.bag", "rosbag2/empty_bag"):
        with pytest.raises(EmptyLogError):
            _read(shared_data / "bags" / rel)


def test_reindex_bag_files_are_readable_directly(shared_data):
    """The split bag without metadata.yaml: its .mcap files read on their own, as advertised."""
    folder = shared_data / "bags/rosbag2/mcap_reindex_test_bags_multiple_files"
    with open_log(sorted(folder.glob("*.mcap"))) as log:
        assert {t.name: t.count for t in log.topics()} == {"/chatter": 1324 + 1324 + 529}


@pytest.mark.parametrize("rel", sorted(BROKEN))
def test_cli_info_on_broken_file(rel, shared_data):
    path = shared_data / "bags" / rel
    out = subprocess.run([str(MAPMGR), "info", str(path)], capture_output=True, text=True)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mapmgr: error: ") and str(path) in lines[0]
    assert "Traceback" not in out.stderr and out.stdout == ""


# Truncated files --------------------------------------------------------------------------
def _cut(src: Path, dst: Path, keep: int) -> Path:
    dst.write_bytes(src.read_bytes()[:keep])
    return dst


def _cut_points(size: int) -> list[int]:
    return [16, 200, size // 3, size // 2, size - 40, size - 1]


@pytest.mark.parametrize("kind", ["ros1", "ros1-lz4", "mcap-cdr", "ros2-mcap-file"])
def test_truncated_file_raises_log_format_error(kind, tmp_path):
    msgs = base_msgs(40)
    if kind == "ros1" or kind == "ros1-lz4":
        full = rl.write_ros1(tmp_path / "full.bag", msgs, compression=kind[5:] or None,
                             chunk_threshold=2000)
    elif kind == "mcap-cdr":
        full = rl.write_mcap(tmp_path / "full.mcap", one_tf_type(msgs))
    else:
        bag = rl.write_ros2(tmp_path / "bag", one_tf_type(msgs), storage="mcap")
        full = next(bag.glob("*.mcap"))
    size = full.stat().st_size
    for keep in _cut_points(size):
        cut = _cut(full, tmp_path / f"cut_{keep}", keep)
        with pytest.raises(LogFormatError) as err:
            _read(cut)
        text = str(err.value)
        assert "\n" not in text and str(cut) in text, text


def test_truncated_sqlite_bag(tmp_path):
    bag = rl.write_ros2(tmp_path / "bag", one_tf_type(base_msgs(40)), storage="sqlite3")
    db = next(bag.glob("*.db3"))
    size = db.stat().st_size
    db.write_bytes(db.read_bytes()[: size // 2])
    with pytest.raises(LogFormatError) as err:
        _read(bag)
    assert str(bag) in str(err.value) and "\n" not in str(err.value)


def test_cli_on_truncated_bag(tmp_path):
    full = rl.write_ros1(tmp_path / "full.bag", base_msgs(40))
    cut = _cut(full, tmp_path / "cut.bag", full.stat().st_size // 2)
    out = subprocess.run([str(MAPMGR), "info", str(cut)], capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "cut.bag" in out.stderr


def test_missing_path_and_no_paths(tmp_path):
    with pytest.raises(LogFormatError, match="no such file"):
        _read(tmp_path / "nope.bag")
    with pytest.raises(LogFormatError, match="no log given"):
        _read([])
