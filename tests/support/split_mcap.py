"""Cut an MCAP log into consecutive pieces at log times: several recordings of one tour.

The messages are copied raw (schemas, channels and bytes as recorded). Static transforms
(``/tf_static``, latched in ROS) are repeated at the start of every piece, as a new recording
would publish them again."""
from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

STATIC_TOPICS = ("/tf_static",)


def split_mcap(src: Path, cuts_s: list[float], out_dir: Path) -> list[Path]:
    """``src`` cut at ``cuts_s`` seconds after its first message: len(cuts_s) + 1 files."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(src, "rb") as f:
        msgs = list(make_reader(f).iter_messages())
    t0 = min(m.log_time for _, _, m in msgs)
    edges = [t0 + int(c * 1e9) for c in sorted(cuts_s)]
    bounds = list(zip([t0] + edges, edges + [max(m.log_time for _, _, m in msgs) + 1]))
    static = [(s, c, m) for s, c, m in msgs if c.topic in STATIC_TOPICS]
    paths = []
    for k, (lo, hi) in enumerate(bounds):
        path = out_dir / f"{src.stem}.part{k}.mcap"
        piece = [(s, c, m) for s, c, m in msgs if lo <= m.log_time < hi and c.topic not in STATIC_TOPICS]
        _write(path, [(s, c, m, lo) for s, c, m in static] + [(s, c, m, m.log_time) for s, c, m in piece])
        paths.append(path)
    return paths


def _write(path: Path, rows) -> None:
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start()
        schemas, channels = {}, {}
        for schema, channel, msg, log_time in rows:
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas.get(schema.id, 0) if schema else 0,
                                                          dict(channel.metadata))
            w.add_message(channels[channel.id], log_time, msg.data,
                          max(msg.publish_time, log_time) if msg.publish_time else log_time, msg.sequence)
        w.finish()
