"""Shrink a fuzzing finding before it becomes a regression file (run it before the fix).

    python -m tests.fuzz.minimize TARGET CRASH_FILE OUT_FILE [--tries N]

Removes ever smaller pieces of the input while the target still fails the same way (same
exception type raised from the same function). Length-prefixed formats (bags) shrink little;
text formats shrink to a few lines.
"""
from __future__ import annotations

import argparse
import logging
import traceback
from pathlib import Path

from tests.fuzz.targets import TARGETS, Scratch


def signature(scratch: Scratch, data: bytes) -> tuple | None:
    """(exception type, file, function) of the failure on ``data``; None if it passes."""
    try:
        scratch.check(data)
    except Exception as exc:  # a finding: that is what we are looking for
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        return type(exc).__name__, Path(frame.filename).name, frame.name
    return None


def minimize(scratch: Scratch, data: bytes, tries: int) -> bytes:
    want = signature(scratch, data)
    if want is None:
        raise SystemExit("the input does not fail: nothing to minimize (run before the fix)")
    chunk = max(1, len(data) // 2)
    while chunk >= 1 and tries > 0:
        i = 0
        while i < len(data) and tries > 0:
            candidate = data[:i] + data[i + chunk:]
            tries -= 1
            if candidate and signature(scratch, candidate) == want:
                data = candidate
            else:
                i += chunk
        chunk //= 2
    return data


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m tests.fuzz.minimize")
    parser.add_argument("target", choices=sorted(TARGETS))
    parser.add_argument("crash", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--tries", type=int, default=3000)
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    scratch = Scratch(TARGETS[args.target])
    try:
        data = args.crash.read_bytes()
        small = minimize(scratch, data, args.tries)
        print(f"{args.crash}: {len(data)} -> {len(small)} bytes, "
              f"{' '.join(signature(scratch, small))}")
    finally:
        scratch.close()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(small)


if __name__ == "__main__":
    main()
