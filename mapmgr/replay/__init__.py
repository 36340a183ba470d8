"""The Map Manager replayed over recorded logs, as a pipeline of stages.

Read the files in the order a record flows through them:

- ``run.py``: ``replay(logs, workspace, ...)``, the entry: opens the logs and the workspace,
  builds the stages, feeds the record stream to the loop, returns a ``ReplayResult``;
- ``options.py``, ``errors.py``, ``result.py``: what the caller asks, how it is refused, what
  it gets back; ``topics.py``: which topics are read and what the mode needs;
- ``loop.py``: the record loop, dispatching each record by type to the stages;
- ``choice.py`` (the SLAM configuration of a new map), ``recognition.py`` with ``places.py``
  (is the place behind a door known: image comparison and ICP), ``tracking.py`` (the global
  pose), ``mapping.py`` with ``sessions.py`` and ``frames.py`` (the per-map SLAM and the robot's
  pose in the current map);
- ``machine.py``: the state machine, one workspace transaction per step; ``actions.py``: what
  each of its actions does; ``journal.py``: the run in the workspace, and ``--resume``;
- ``sensors.py``, ``timing.py``: the recent images and cloud kept for the actions, the time per
  stage.
"""
from __future__ import annotations

from mapmgr.replay.errors import ReplayError, ReplayInputError
from mapmgr.replay.options import ReplayOptions
from mapmgr.replay.result import ReplayResult
from mapmgr.replay.run import replay
from mapmgr.replay.topics import TopicChoice, select_topics

__all__ = ["replay", "ReplayOptions", "ReplayResult", "TopicChoice", "ReplayError", "ReplayInputError",
           "select_topics"]
