"""Fuzz targets: one per reader, each taking the bytes of one input file.

A target writes the bytes where the reader expects a file, reads everything the reader offers
(topics, every record, every header stamp) and returns what it saw. The only acceptable outcomes
are records or the project's own error: a ``MapmgrError`` whose message is one line. Anything
else propagates and is a finding (``check`` is what the fuzzer and the regression tests call).
"""
from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from readers.core.errors import MapmgrError

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data"
COMMANDS_READERS = ("readers.commands",)
SIM_RECORDS = 20  # records pulled from a fuzzed world (a world may describe hours of driving)


class NotOneLineError(AssertionError):
    """A MapmgrError whose message is empty or spans lines: not the project's one-line error."""


@dataclass(frozen=True)
class Target:
    name: str
    file_name: str  # what the bytes are written as, in the target's scratch folder
    read: Callable[[Path], int]  # reads everything; returns the number of items seen
    modules: tuple[str, ...]  # what ``read`` imports: instrumented for coverage by the runner
    parsers: tuple[str, ...] = ()  # the libraries underneath, instrumented too with --deep
    setup: Callable[[Path], None] | None = None  # fills the scratch folder once (fixed files)


def _drain(reader) -> int:
    """Everything a LogReader offers: topics, then every record."""
    with reader as r:
        n = len(r.topics())
        for _ in r.iter_records():
            n += 1
        return n


def _ros(cls) -> Callable[[Path], int]:
    def read(path: Path) -> int:
        with cls(path) as r:
            n = len(r.topics())
            for _ in r.iter_records():
                n += 1
            for _ in r.iter_stamps():  # the header-stamp scan of `mapmgr info`
                n += 1
        return n
    return read


def read_ros1(path: Path) -> int:
    from readers.ros1 import Ros1Reader
    return _ros(Ros1Reader)(path)


def read_ros2(path: Path) -> int:
    from readers.ros2 import Ros2Reader
    return _ros(Ros2Reader)(path)


def read_ros2_dir(path: Path) -> int:
    """The bytes are metadata.yaml of a bag folder that holds real storage files."""
    return read_ros2(path.parent)


def setup_ros2_dir(folder: Path) -> None:
    for rel in ("bags/rosbag2/sqlite3_talker/talker.db3", "bags/rosbag2/mcap_talker/talker.mcap"):
        src = DATA / rel
        if src.is_file():
            shutil.copy(src, folder / src.name)


def read_mcap(path: Path) -> int:
    from readers.mcap_reader import McapLogReader
    return _ros(McapLogReader)(path)


def read_carmen(path: Path) -> int:
    from readers.carmen import CarmenReader
    reader = CarmenReader(path)
    n = _drain(reader)
    with reader as r:
        return n + len(r.params()) + len(r.warnings())


def read_cloud_file(path: Path) -> int:
    from readers.pcd import read_cloud
    return read_cloud(path).n_points


def read_world(path: Path) -> int:
    from readers.sim import SimReader
    with SimReader(path) as r:
        n = len(r.topics())
        for n, _ in enumerate(r.iter_records(), n + 1):
            if n >= SIM_RECORDS:
                break
        return n


def in_checkout(module: str) -> bool:
    """Whether this checkout holds ``module`` (a module file or a package)."""
    base = REPO / module.replace(".", "/")
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def read_commands_file(path: Path) -> int:
    from readers.commands import read_commands
    return len(read_commands(path))


def read_config(path: Path) -> int:
    from mapmgr.config import load_config
    from readers.core.config import load_yaml
    n = len(load_yaml(path))
    load_config(path)
    return n


TARGETS: dict[str, Target] = {t.name: t for t in [
    Target("ros1", "x.bag", read_ros1, ("readers.ros1",), ("rosbags.rosbag1",)),
    Target("ros2_sqlite3", "x.db3", read_ros2, ("readers.ros2",), ("rosbags.rosbag2",)),
    Target("ros2_metadata", "metadata.yaml", read_ros2_dir, ("readers.ros2",),
           ("rosbags.rosbag2", "ruamel.yaml"), setup_ros2_dir),
    Target("mcap", "x.mcap", read_mcap, ("readers.mcap_reader",), ("mcap",)),
    Target("carmen", "x.log", read_carmen, ("readers.carmen",)),
    Target("cloud", "x.pcd", read_cloud_file, ("readers.pcd",)),
    Target("world", "world.yaml", read_world, ("readers.sim",), ("yaml",)),
    Target("commands", "commands.txt", read_commands_file, COMMANDS_READERS, ("yaml", "csv")),
    Target("config", "config.yaml", read_config, ("mapmgr.config", "readers.core.config"),
           ("yaml",)),
]}


class Scratch:
    """A target's scratch folder: the input file is rewritten there for every run."""

    def __init__(self, target: Target, root: Path | None = None) -> None:
        self.target = target
        base = Path("/dev/shm") if Path("/dev/shm").is_dir() else None
        self.folder = Path(tempfile.mkdtemp(prefix=f"mapmgr-fuzz-{target.name}-",
                                            dir=root or base))
        if target.setup is not None:
            target.setup(self.folder)
        self.path = self.folder / target.file_name

    def check(self, data: bytes) -> str:
        """Run the target on ``data``; the outcome as a short string. Raises on a finding."""
        self.path.write_bytes(data)
        try:
            return f"read {self.target.read(self.path)}"
        except MapmgrError as e:
            text = str(e)
            if not text.strip() or "\n" in text.strip():
                raise NotOneLineError(f"{type(e).__name__} message is not one line: "
                                      f"{text[:300]!r}") from e
            return f"{type(e).__name__}"

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
