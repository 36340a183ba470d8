"""Rebuild the committed sample logs from their world files, or check that they still match.

    .venv/bin/python sample_logs/regenerate.py           # rewrite campus.mcap, corridor.mcap (+ truth)
    .venv/bin/python sample_logs/regenerate.py --check   # rebuild in a temp dir, compare bytes

``--check`` exits 0 when every file is byte-identical, 1 otherwise (naming the files).
"""
from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from exporters.simlog import write_simulated_log  # noqa: E402
from readers.sim import truth_path  # noqa: E402

SAMPLES = ("campus", "corridor")
SIZE_LIMIT_BYTES = 40_000_000


def build(out_dir: Path, names=SAMPLES) -> list[Path]:
    written = []
    for name in names:
        log = out_dir / f"{name}.mcap"
        for p in (log, truth_path(log)):
            if p.exists():
                p.unlink()
        result = write_simulated_log(HERE / f"{name}.yaml", log, "mcap")
        written += [log, result.truth_path]
    return written


def check(names=SAMPLES) -> list[str]:
    """Names of the files that differ from (or are missing in) sample_logs/."""
    bad = []
    with tempfile.TemporaryDirectory() as tmp:
        for p in build(Path(tmp), names):
            committed = HERE / p.name
            if not committed.exists() or not filecmp.cmp(p, committed, shallow=False):
                bad.append(p.name)
    return bad


def total_size() -> int:
    return sum(p.stat().st_size for p in HERE.rglob("*") if p.is_file() and "__pycache__" not in p.parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="rebuild in a temp dir and compare bytes")
    ap.add_argument("names", nargs="*", default=list(SAMPLES), help="samples (default: all)")
    args = ap.parse_args(argv)
    if args.check:
        bad = check(args.names)
        if bad:
            print(f"sample logs differ from their world files: {', '.join(bad)}; "
                  f"run sample_logs/regenerate.py and commit", file=sys.stderr)
            return 1
        print(f"sample logs match ({', '.join(args.names)})")
        return 0
    for p in build(HERE, args.names):
        print(f"wrote {p.relative_to(HERE.parent)} ({p.stat().st_size / 1e6:.2f} MB)")
    size = total_size()
    print(f"sample_logs/ holds {size / 1e6:.1f} MB (limit {SIZE_LIMIT_BYTES / 1e6:.0f} MB)")
    return 0 if size < SIZE_LIMIT_BYTES else 1


if __name__ == "__main__":
    sys.exit(main())
