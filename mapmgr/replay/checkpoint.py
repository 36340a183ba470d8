"""Checkpoints: the replay's state between two records, stored so that ``--resume`` starts there.

A resume used to replay the whole log again (writing nothing until it passed the last committed
event): 91 % of a fresh run's time. Now the run stores its state every
``replay.checkpoint_every_s`` of log time, between two records, in the workspace
(``Workspace.checkpoint``: one transaction, the run's older checkpoint replaced). A resume loads
the newest one, skips the records it had seen, and replays only the rest; the events committed
after the checkpoint are replayed without writing (``journal``), as before.

What is stored is the record loop and every stage it reaches (detector, configuration choice,
SLAM sessions and their map records, place memory, tracker, topology, ids, state machine), pickled
as one object graph so that what the stages share stays shared. Three things are not state but
the run's surroundings, stored by name and handed the resumed run's own: the workspace, the
journal and the stage timer. gtsam's iSAM2 cannot be pickled: the pose graph stores the updates it
was built from and rebuilds it on load (``mapmgr.slam.graph``), giving the same estimate.

The first checkpoint is the state before the first record, stored in the transaction that adds
the run (``Journal.open_run``), so every run can be resumed, a workspace's second run too: its
state holds the workspace as it was before the run began. A record after which the replay read a
map or a place's images from the workspace is followed by a checkpoint too: what it read can
change later in the run (a map's database is rewritten when its SLAM is killed), and a resume
from an older checkpoint would read the changed one.
"""
from __future__ import annotations

import io
import pickle
from typing import Any

from mapmgr.replay.errors import ReplayError
from mapmgr.replay.journal import Journal
from mapmgr.replay.loop import RecordLoop
from mapmgr.replay.timing import StageTimes
from mapmgr.store import CheckpointRow, Workspace

FORMAT = 1  # the first byte of a stored state; a resume refuses another
_SURROUNDINGS = ("workspace", "journal", "times")


class _Pickler(pickle.Pickler):
    def __init__(self, file, surroundings: dict[str, Any]) -> None:
        super().__init__(file, protocol=5)
        self._names = {id(obj): name for name, obj in surroundings.items()}

    def persistent_id(self, obj: Any) -> str | None:
        return self._names.get(id(obj))


class _Unpickler(pickle.Unpickler):
    def __init__(self, file, surroundings: dict[str, Any]) -> None:
        super().__init__(file)
        self._objs = surroundings

    def persistent_load(self, name: str) -> Any:
        return self._objs[name]


def dumps(loop: RecordLoop, ws: Workspace, journal: Journal, times: StageTimes) -> bytes:
    """The loop's state as bytes, the run's surroundings by name."""
    buf = io.BytesIO()
    buf.write(bytes([FORMAT]))
    _Pickler(buf, dict(zip(_SURROUNDINGS, (ws, journal, times)))).dump(loop)
    return buf.getvalue()


def loads(state: bytes, ws: Workspace, journal: Journal, times: StageTimes) -> RecordLoop:
    """The loop stored by ``dumps``, wired to this run's workspace, journal and timer."""
    if not state or state[0] != FORMAT:
        raise ReplayError(f"cannot resume: the stored checkpoint has format {state[:1].hex() or 'none'}, "
                          f"this mapmgr reads {FORMAT}; replay again with --force")
    loop = _Unpickler(io.BytesIO(state[1:]), dict(zip(_SURROUNDINGS, (ws, journal, times)))).load()
    if not isinstance(loop, RecordLoop):
        raise ReplayError("cannot resume: the stored checkpoint is not a replay's state; replay again with --force")
    return loop


def workspace_reads(loop: RecordLoop) -> int:
    """How often the replay has read a map or a place from the workspace so far."""
    actions = loop.machine.actions
    return actions.workspace_reads + actions.memory.workspace_reads


class Checkpoints:
    """When to store the state: every ``every_s`` of log time, and after a record in which the
    replay read from the workspace (see the module)."""

    def __init__(self, ws: Workspace, journal: Journal, times: StageTimes, every_s: float, loop: RecordLoop,
                 resumed_from: CheckpointRow | None = None) -> None:
        """A new run's state before its first record goes to the journal, for the transaction
        that adds the run; a resumed run counts its period from the checkpoint it started at."""
        self.ws, self.journal, self.times = ws, journal, times
        self.every_ns = int(round(every_s * 1e9))
        self._last_ns = None if resumed_from is None else resumed_from.log_time_ns
        self._reads = workspace_reads(loop)
        self.n_stored = 0
        if resumed_from is None:
            journal.initial_state = dumps(loop, ws, journal, times)

    def after(self, loop: RecordLoop) -> None:
        """Called after each record: store the state when due."""
        if self.journal.run_id is None or loop.machine.finished:
            return
        reads = workspace_reads(loop)
        if self._last_ns is None:
            self._last_ns = loop.last_time_ns
        if loop.last_time_ns - self._last_ns < self.every_ns and reads == self._reads:
            return
        with self.times.timed("store"):
            self.ws.checkpoint(CheckpointRow(int(self.journal.run_id), loop.n_records, self.journal.n_events,
                                             loop.last_time_ns, dumps(loop, self.ws, self.journal, self.times)))
        self._last_ns, self._reads = loop.last_time_ns, reads
        self.n_stored += 1
