"""The state machine driven: each step it takes is one event in the workspace.

``trigger(event, scan)`` hands the event to ``mapmgr.statemachine.StateMachine``; every step it
returns is written in one transaction (the trigger's kind and fields, the state change) inside
which the step's actions run in order. Events the actions answer at once (PlaceNotRecognised
when there is nothing to compare with; in the manual variant the main-menu choice after
set_linkpoint's check) are taken next, each a step of its own.
"""
from __future__ import annotations

from collections import deque

from mapmgr.events import Event, PlaceNotRecognised, PlaceRecognised, event_to_dict
from mapmgr.replay.actions import Actions
from mapmgr.replay.journal import Journal
from mapmgr.statemachine import State, StateMachine, Step
from readers.records import Command, LaserScan


class Machine:
    def __init__(self, sm: StateMachine, actions: Actions, journal: Journal) -> None:
        self.sm, self.actions, self.journal = sm, actions, journal
        self.last_command: Command | None = None  # the manual variant's last service call

    @property
    def finished(self) -> bool:
        return self.sm.finished

    @property
    def accepts_poses(self) -> bool:
        """Mapping: the global tracker runs."""
        return self.sm.accepts_poses

    @property
    def ignored(self) -> dict[str, int]:
        """Triggers the machine had no transition for, by kind."""
        return dict(self.sm.ignored)

    def trigger(self, ev: Event | Command, scan: LaserScan | None = None) -> None:
        """Run ``ev`` (that came with ``scan``, if any) and the events its actions answer."""
        queue: deque[tuple[Event | Command, LaserScan | None]] = deque([(ev, scan)])
        while queue:
            e, at_scan = queue.popleft()
            if isinstance(e, Command):
                self.last_command = e
            for step in self.sm.update(e):
                answers = self._perform(step, at_scan)
                queue.extend((a, None) for a in answers)
                if self._menu_follows(step):
                    queue.append((self.actions.menu_after_check(step, self.last_command), None))

    def _perform(self, step: Step, scan: LaserScan | None) -> list[Event]:
        kind, payload = describe(step.trigger)
        payload = {**payload, "from_state": step.from_state.value, "to_state": step.to_state.value}
        answers: list[Event] = []
        with self.journal.tx(kind, step.log_time_ns, payload) as tx:
            for action in step.actions:
                answers += self.actions.do(action, step, tx, scan)
        return answers

    def _menu_follows(self, step: Step) -> bool:
        """Manual variant: after set_linkpoint's place check the user picks from the main menu."""
        return (self.sm.mode == "manual" and step.to_state is State.MAIN_MENU and not self.sm.finished
                and isinstance(step.trigger, (PlaceRecognised, PlaceNotRecognised)))


def describe(e: Event | Command) -> tuple[str, dict]:
    """An event's kind and payload as stored: a command's action and args, an event's fields."""
    if isinstance(e, Command):
        return "Command", {"action": e.action, "args": {k: v for k, v in e.args.items()}}
    d = event_to_dict(e)
    return d.pop("kind"), {k: v for k, v in d.items() if k not in ("log_time_ns", "log_time_s")}
