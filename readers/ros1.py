"""ROS1 bags (format 2.0): uncompressed, bz2 and lz4 chunks, chunks in any order.

Storage is rosbags' ``rosbag1.Reader``; messages are deserialised with a typestore built from
the connection definitions the bag carries.

rosbags keeps every message's index entry in memory (about 130 bytes a message, so memory grows
with the log). ``StreamingBag`` keeps rosbags' parsing but, when the chunks do not overlap in
time (what recorders write, even when the chunks sit out of order in the file), skips the
per-message index and streams chunk after chunk in time order, sorting each chunk's messages:
memory is bounded by two chunks (the next one is decompressed while this one is read). Bags whose chunks overlap in time use rosbags' full index merge.
"""
from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from io import BytesIO
from operator import itemgetter
from pathlib import Path
from typing import Iterator

from rosbags.rosbag1 import Reader as Bag1Reader
from rosbags.rosbag1.reader import Header, RecordType, decompressors, read_bytes, read_uint32

from readers.decode import make_channel
from readers.core.errors import LogFormatError
from readers.rosbase import EmptyLogError, RosReaderBase, one_line, starts_with
from readers.typesys import Definition, build_typestore

MAGIC = b"#ROSBAG V"


def sniff(path: str | Path) -> bool:
    return starts_with(path, MAGIC)


def _explain(path: Path, exc: Exception) -> str:
    text = one_line(exc)
    size = path.stat().st_size
    if "not indexed" in text:
        return (f"{path}: ROS1 bag has no index (recording interrupted?); rebuild it with "
                f"`rosbag reindex {path.name}`")
    if "seems to be empty" in text:
        return f"{path}: empty file (0 bytes)"
    if "magic" in text.lower() or "version" in text.lower():
        return f"{path}: not a ROS1 bag version 2.0 ({text})"
    return (f"{path}: ROS1 bag is truncated or damaged ({size} bytes; {type(exc).__name__}: "
            f"{text or 'unreadable record'}); if the recording was cut, try `rosbag reindex`")


def chunks_overlap(chunk_infos) -> bool:
    """Whether any two chunks share a time span (end_time is exclusive in rosbags)."""
    cis = sorted(chunk_infos, key=lambda c: (c.start_time, c.pos))
    return any(a.end_time > b.start_time for a, b in zip(cis, cis[1:]))


class StreamingBag(Bag1Reader):
    """rosbags' ROS1 reader without the per-message index when chunks do not overlap in time."""

    lean: bool | None = None
    prefetch: bool = True  # decompress the next chunk on a thread (False: the baseline of bench_slam)

    def read_index_data(self, pos, indexes) -> None:
        if self.lean is None:
            self.lean = not chunks_overlap(self.chunk_infos)
        if not self.lean:
            super().read_index_data(pos, indexes)
            return
        _ = self.bio.seek(read_uint32(self.bio), os.SEEK_CUR)  # index record header
        _ = self.bio.seek(read_uint32(self.bio), os.SEEK_CUR)  # its data

    def counts(self) -> dict[int, int]:
        """Messages per connection id, from the chunk infos."""
        out: dict[int, int] = {}
        for ci in self.chunk_infos:
            for cid, n in ci.connection_counts.items():
                out[cid] = out.get(cid, 0) + n
        return out

    def stream(self, conn_ids: set) -> Iterator[tuple[int, int, bytes]]:
        """(connection id, time, payload) in time order; ties keep file order."""
        if not self.lean:
            conns = [c for c in self.connections if c.id in conn_ids]
            for conn, t, data in self.messages(conns):
                yield conn.id, t, data
            return
        wanted = [ci.pos for ci in sorted(self.chunk_infos, key=lambda c: (c.start_time, c.pos))
                  if conn_ids & ci.connection_counts.keys()]
        if not wanted:
            return
        if not self.prefetch:
            for pos in wanted:
                chunk = self.chunks[pos]
                _ = self.bio.seek(chunk.datapos)
                yield from self._chunk_messages(chunk.decompressor(read_bytes(self.bio, chunk.datasize)), conn_ids)
            return
        # The next chunk is decompressed on a worker thread while the caller consumes this one:
        # bz2 and lz4 release the GIL, so on a bz2 bag the decompression (a third of a
        # `mapmgr slam` run of the cartographer_ros bag) overlaps the SLAM instead of adding to it.
        # At most two decompressed chunks are held at once.
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="ros1-chunk") as pool:
            ahead = self._submit(pool, wanted[0])
            for i in range(len(wanted)):
                raw = ahead.result()
                ahead = self._submit(pool, wanted[i + 1]) if i + 1 < len(wanted) else None
                yield from self._chunk_messages(raw, conn_ids)

    def _submit(self, pool: ThreadPoolExecutor, pos: int) -> Future:
        chunk = self.chunks[pos]
        _ = self.bio.seek(chunk.datapos)
        return pool.submit(chunk.decompressor, read_bytes(self.bio, chunk.datasize))

    @staticmethod
    def _chunk_messages(raw: bytes, conn_ids: set) -> list[tuple[int, int, bytes]]:
        buf, end, out = BytesIO(raw), len(raw), []
        while buf.tell() < end:
            header = Header.read(buf)
            size = read_uint32(buf)
            if header.get_uint8("op") == RecordType.MSGDATA and \
                    (cid := header.get_uint32("conn")) in conn_ids:
                out.append((cid, header.get_time("time"), read_bytes(buf, size)))
            else:
                _ = buf.seek(size, os.SEEK_CUR)
        out.sort(key=itemgetter(1))
        return out


class Ros1Reader(RosReaderBase):
    format_name = "ROS1 bag"
    count_source = "the bag's chunk index"

    def _open(self) -> None:
        try:
            bag = StreamingBag(self.path)
            bag.open()
        except Exception as exc:  # rosbags ReaderError, struct/assert errors on cut files
            raise LogFormatError(_explain(self.path, exc)) from None
        self._bag = bag
        try:
            self._load()
        except BaseException:
            self._close()
            raise

    def _load(self) -> None:
        bag = self._bag
        counts = bag.counts()
        total = sum(counts.values())
        if total == 0:
            what = (f"declares {len(bag.connections)} connection(s) but" if bag.connections
                    else "has a valid header but no chunks and")
            raise EmptyLogError(f"{self.path}: ROS1 bag {what} holds 0 messages")
        defs = {c.msgtype: Definition(c.msgtype, "msg", c.msgdef.data) for c in bag.connections}
        store = build_typestore(defs.values(), ros_version=1, where=str(self.path))
        self.stores = {"ros1": store}
        self.channels = {c.id: make_channel(store, c.id, c.topic, c.msgtype, "ros1",
                                            counts.get(c.id, 0)) for c in bag.connections}
        names = {fn: name for name, fn in decompressors.items()}
        kinds = sorted({names.get(ch.decompressor, "?") for ch in bag.chunks.values()})
        self.compression = ", ".join(kinds) if kinds else "none"

    def _close(self) -> None:
        bag, self._bag = self._bag, None
        if bag is not None:
            bag.close()

    def _raw(self, keys: set) -> Iterator[tuple[object, int, bytes]]:
        return self._bag.stream(keys)

    @property
    def start_ns(self) -> int:
        return self._bag.start_time

    @property
    def end_ns(self) -> int:
        return self._bag.end_time - 1
