"""CHOOSE_CONFIG's answer: the SLAM configuration of the map that starts after a door.

The seed measures the new environment for a moment before it decides. ``ConfigChoice`` is
asked by CHOOSE_CONFIG, lets ``settle_s`` of log time pass (the robot is still in the door),
then feeds the chooser (``mapmgr.perception.configchoice``) the records its criterion measures
until it holds its window; the record loop then has it ``decide`` at the next scan, which is
where the new map starts (its first SLAM pose is the map's origin).
"""
from __future__ import annotations

from mapmgr.events import ConfigChosen
from mapmgr.perception.configchoice import ConfigChooser
from mapmgr.replay.timing import StageTimes


class ConfigChoice:
    def __init__(self, chooser: ConfigChooser, settle_s: float, times: StageTimes) -> None:
        self.chooser, self.times = chooser, times
        self.settle_ns = int(settle_s * 1e9)
        self.asked_ns: int | None = None  # when CHOOSE_CONFIG asked (None: not asked)
        self.ready = False  # the chooser holds its window: decide at the next scan

    def ask(self, t_ns: int) -> None:
        self.chooser.reset()
        self.asked_ns, self.ready = t_ns, False

    def update(self, record) -> None:
        """A record the criterion may measure (scan, cloud, depth or camera image)."""
        if self.asked_ns is None or self.ready:
            return
        if record.log_time_ns < self.asked_ns + self.settle_ns:
            return
        with self.times.timed("config"):
            self.chooser.update(record)
            self.ready = self.chooser.n_values >= self.chooser.n_needed

    def decide(self, t_ns: int) -> ConfigChosen:
        with self.times.timed("config"):
            ev = self.chooser.decide(t_ns)
        self.asked_ns, self.ready = None, False
        return ev
