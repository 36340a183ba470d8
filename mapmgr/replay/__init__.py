"""The Map Manager replayed over recorded logs, as a pipeline of stages.

A LaserScan's way through the files, from the log to the workspace:

1. ``run.py`` ``replay()``: reads it from ``open_log`` (the topics chosen by ``topics.py``) and
   feeds it to the record loop;
2. ``loop.py`` ``RecordLoop.feed``: the door detector and the configuration choice
   (``choice.py``) see it; their events go to the state machine (``machine.py``), which writes
   each step as one transaction (``journal.py``) in which its actions (``actions.py``) run;
   a configuration ready to decide is decided at this scan, and the new map starts at it;
3. ``mapping.py`` ``Mapping.add_scan``: the current map's SLAM session (``sessions.py``,
   ``frames.py`` for the laser's mount) maps it; the global tracker (``tracking.py``) then
   samples the robot's pose, stored as an event through the journal;
4. at the next door KILL_SLAM (``actions.py``) writes the map's record to ``map_<id>.db``.

Front images and point clouds take the same road to ``recognition.py`` (with ``places.py``):
after a door, is the place known (image comparison, then ICP for a candidate and the laser's
check for a link point)? Without a camera the laser decides (``laserplaces.py``: the scan and
local submap against the ones stored with the place). ``topics.py`` decides the sensors before
any work (the one summary; what replaces a missing one), ``odometry.py`` turns Pose2D or /tf
into Odometry; ``decisions.py`` lists a workspace's decisions (``mapmgr events``) and
``template.py`` writes a manual commands file from detected doors.
``checkpoint.py`` stores the loop's state between records (every ``replay.checkpoint_every_s``
of log time) for ``--resume``, which loads the newest and replays only the rest of the log.
``options.py``, ``errors.py``, ``result.py``: what the caller asks, how it is refused, what it
gets back; ``sensors.py`` and ``timing.py``: the recent images kept, the time per stage.
"""
from __future__ import annotations

from mapmgr.replay.errors import ReplayError, ReplayInputError
from mapmgr.replay.options import ReplayOptions
from mapmgr.replay.result import ReplayResult
from mapmgr.replay.run import replay
from mapmgr.replay.topics import TopicChoice, select_topics

__all__ = ["replay", "ReplayOptions", "ReplayResult", "TopicChoice", "ReplayError", "ReplayInputError",
           "select_topics"]
