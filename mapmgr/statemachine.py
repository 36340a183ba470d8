"""The Map Manager's mapping state machine (seed: "State Machine Mapping" and its automated form).

The states are the seed's. The behaviour is one declarative table per variant,
(state, trigger) → (next state, actions): the machine only decides; whoever drives it (the
replay) performs the actions in order, in log time, and feeds back the events they produce.

Triggers are events (``mapmgr.events``): the perception stages' (``CandidateTriggered``,
``DoorPassed``, ``ConfigChosen``, ``PlaceRecognised``), the replay's own (``Started``,
``PlaceNotRecognised``, ``MenuChoice``, ``EndOfLog``) and, in the manual variant, the user's
``Command`` records (the seed's service calls, read from a commands file by ``readers.commands``).
A trigger the current state has no entry for is ignored and counted, except a user command: the
seed accepts service calls only while Mapping, so any other moment is an error naming the command.

What the actions mean for the executor:
  OPEN_WORKSPACE      create or open the workspace (Initialize)
  CHOOSE_CONFIG       ask the configuration chooser; it answers with ConfigChosen
  START_NEW_MAP       add a map with the chosen configuration; the robot is at its origin
  COMPLETE_LINKPOINT  if a link point was begun, store it: its pose in the new map is the origin
  RESUME_MAP          continue an existing map (the recognised place's map, or --on-map)
  START_SLAM / KILL_SLAM  start / stop the per-map SLAM
  INIT_TRACKER        Dijkstra from the world to the current map; the global tracker restarts
  STORE_CANDIDATE     store a link-point candidate at the robot's pose (+ images, cloud)
  SAVE_REAR_IMAGE     keep the rear camera image for the next link point
  CHECK_PLACE         compare the camera images with the stored places inside the search radius;
                      answers with PlaceRecognised or PlaceNotRecognised
  PROMOTE_CANDIDATE   a recognised candidate becomes a link point (nothing to do for a known link point)
  OPTIMIZE_GRAPH      optimise the topological graph if the new link point closed a loop
  BEGIN_LINKPOINT     remember the robot's pose in the map being left (the new link point's first pose)
  DELETE_MAP / DELETE_LINKPOINT  the main menu's deletions
  FINISH              close everything; the machine accepts nothing after this
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Literal, Mapping

from mapmgr.events import Event, MenuChoice
from readers.commands import COMMAND_ACTIONS
from readers.core.errors import MapmgrError
from readers.records import Command


class StateMachineError(MapmgrError):
    """A trigger arrived that the state machine must not accept."""


class State(enum.Enum):
    INITIALIZE = "Initialize"
    START_MAPPING = "Start_Mapping"
    MAPPING = "Mapping"
    KILL_MAPPING = "Kill_mapping_mode"
    MAIN_MENU = "Main_Menu"


class Action(enum.Enum):
    OPEN_WORKSPACE = "open_workspace"
    CHOOSE_CONFIG = "choose_config"
    START_NEW_MAP = "start_new_map"
    COMPLETE_LINKPOINT = "complete_linkpoint"
    RESUME_MAP = "resume_map"
    START_SLAM = "start_slam"
    KILL_SLAM = "kill_slam"
    INIT_TRACKER = "init_tracker"
    STORE_CANDIDATE = "store_candidate"
    SAVE_REAR_IMAGE = "save_rear_image"
    CHECK_PLACE = "check_place"
    PROMOTE_CANDIDATE = "promote_candidate"
    OPTIMIZE_GRAPH = "optimize_graph"
    BEGIN_LINKPOINT = "begin_linkpoint"
    DELETE_MAP = "delete_map"
    DELETE_LINKPOINT = "delete_linkpoint"
    FINISH = "finish"


@dataclass(frozen=True)
class Transition:
    next_state: State
    actions: tuple[Action, ...] = ()


S, A = State, Action
_RESUME = (A.RESUME_MAP, A.START_SLAM, A.INIT_TRACKER)

COMMON_TABLE: dict[tuple[State, str], Transition] = {
    (S.INITIALIZE, "Started"): Transition(S.MAIN_MENU, (A.OPEN_WORKSPACE,)),
    (S.MAIN_MENU, "menu:record_new_map"): Transition(S.START_MAPPING, (A.CHOOSE_CONFIG,)),
    (S.MAIN_MENU, "menu:mapping_on_old_map"): Transition(S.MAPPING, _RESUME),
    (S.MAIN_MENU, "menu:delete_map"): Transition(S.MAIN_MENU, (A.DELETE_MAP,)),
    (S.MAIN_MENU, "menu:delete_linkpoint"): Transition(S.MAIN_MENU, (A.DELETE_LINKPOINT,)),
    (S.MAIN_MENU, "menu:abort"): Transition(S.MAIN_MENU, (A.FINISH,)),
    (S.START_MAPPING, "ConfigChosen"): Transition(
        S.MAPPING, (A.START_NEW_MAP, A.COMPLETE_LINKPOINT, A.START_SLAM, A.INIT_TRACKER)),
    (S.MAIN_MENU, "EndOfLog"): Transition(S.MAIN_MENU, (A.FINISH,)),
    (S.START_MAPPING, "EndOfLog"): Transition(S.MAIN_MENU, (A.FINISH,)),
    (S.MAPPING, "EndOfLog"): Transition(S.MAIN_MENU, (A.KILL_SLAM, A.FINISH)),
    (S.KILL_MAPPING, "EndOfLog"): Transition(S.MAIN_MENU, (A.FINISH,)),
}

AUTOMATED_TABLE: dict[tuple[State, str], Transition] = {
    **COMMON_TABLE,
    (S.MAPPING, "CandidateTriggered"): Transition(S.MAPPING, (A.STORE_CANDIDATE, A.SAVE_REAR_IMAGE)),
    (S.MAPPING, "DoorPassed"): Transition(S.KILL_MAPPING, (A.KILL_SLAM, A.CHECK_PLACE)),
    (S.KILL_MAPPING, "PlaceRecognised"): Transition(S.MAPPING, (A.PROMOTE_CANDIDATE, A.OPTIMIZE_GRAPH) + _RESUME),
    (S.KILL_MAPPING, "PlaceNotRecognised"): Transition(S.START_MAPPING, (A.BEGIN_LINKPOINT, A.CHOOSE_CONFIG)),
}

MANUAL_TABLE: dict[tuple[State, str], Transition] = {
    **COMMON_TABLE,
    (S.MAPPING, "cmd:set_linkpoint_candidate"): Transition(S.MAPPING, (A.STORE_CANDIDATE,)),
    (S.MAPPING, "cmd:save_linkpoint_rear_img"): Transition(S.MAPPING, (A.SAVE_REAR_IMAGE,)),
    (S.MAPPING, "cmd:set_linkpoint"): Transition(S.KILL_MAPPING, (A.CHECK_PLACE, A.KILL_SLAM)),
    (S.KILL_MAPPING, "PlaceRecognised"): Transition(S.MAIN_MENU, (A.PROMOTE_CANDIDATE, A.OPTIMIZE_GRAPH)),
    (S.KILL_MAPPING, "PlaceNotRecognised"): Transition(S.MAIN_MENU, (A.BEGIN_LINKPOINT,)),
}

TABLES = {"automated": AUTOMATED_TABLE, "manual": MANUAL_TABLE}


def trigger_key(ev: Event | Command) -> str:
    """The table key of a trigger: ``cmd:<action>``, ``menu:<choice>`` or the event's kind."""
    if isinstance(ev, Command):
        return f"cmd:{ev.action}"
    if isinstance(ev, MenuChoice):
        return f"menu:{ev.choice}"
    return type(ev).__name__


@dataclass(frozen=True)
class Step:
    """One transition taken: what triggered it, from where to where, what to do."""

    log_time_ns: int
    trigger: Event | Command
    from_state: State
    to_state: State
    actions: tuple[Action, ...]


@dataclass
class StateMachine:
    """Stage: ``update(trigger) -> [Step]`` (empty when the trigger is ignored)."""

    mode: Literal["automated", "manual"] = "automated"
    state: State = State.INITIALIZE
    finished: bool = False
    ignored: dict[str, int] = field(default_factory=dict)
    last_time_ns: int | None = None

    @property
    def table(self) -> Mapping[tuple[State, str], Transition]:
        return TABLES[self.mode]

    @property
    def accepts_poses(self) -> bool:
        """Mapping is the state in which the global tracker runs."""
        return self.state is State.MAPPING and not self.finished

    def update(self, trigger: Event | Command) -> list[Step]:
        key = trigger_key(trigger)
        t_ns = int(trigger.log_time_ns)
        if self.finished:
            raise StateMachineError(f"{key} at {t_ns * 1e-9:.3f} s arrived after the state machine finished")
        if self.last_time_ns is not None and t_ns < self.last_time_ns:
            raise StateMachineError(f"{key} at {t_ns * 1e-9:.3f} s is earlier than the previous trigger "
                                    f"({self.last_time_ns * 1e-9:.3f} s); triggers must come in log time")
        self.last_time_ns = t_ns
        tr = self.table.get((self.state, key))
        if tr is None:
            self._reject_or_ignore(trigger, key, t_ns)
            return []
        step = Step(t_ns, trigger, self.state, tr.next_state, tr.actions)
        self.state = tr.next_state
        self.finished = Action.FINISH in tr.actions
        return [step]

    def _reject_or_ignore(self, trigger, key: str, t_ns: int) -> None:
        if isinstance(trigger, Command):
            if self.mode != "manual":
                raise StateMachineError(f"command {trigger.action} at {t_ns * 1e-9:.3f} s: commands drive the "
                                        "manual state machine only; run with --manual FILE")
            where = trigger.args.get("source")
            at = f" ({where})" if where is not None else ""
            if trigger.action not in COMMAND_ACTIONS:
                raise StateMachineError(f"unknown command {trigger.action!r} at {t_ns * 1e-9:.3f} s{at}; "
                                        f"known: {', '.join(COMMAND_ACTIONS)}")
            raise StateMachineError(f"command {trigger.action} at {t_ns * 1e-9:.3f} s{at} arrived in state "
                                    f"{self.state.value}; the seed accepts these calls only while Mapping")
        if isinstance(trigger, MenuChoice):
            raise StateMachineError(f"menu choice {trigger.choice} at {t_ns * 1e-9:.3f} s arrived in state "
                                    f"{self.state.value}; the main menu is only offered in Main_Menu")
        self.ignored[key] = self.ignored.get(key, 0) + 1


def menu_choice_after(recognised_map_id: int | None, log_time_ns: int,
                      command: Command | None = None) -> MenuChoice:
    """The manual variant's main-menu answer after set_linkpoint.

    The command's ``then`` argument decides when given; otherwise a recognised place continues
    its map (``mapping_on_old_map``) and an unknown place records a new map.
    """
    then = (command.args.get("then") if command is not None else None)
    if then is None:
        then = "mapping_on_old_map" if recognised_map_id is not None else "record_new_map"
    if then not in ("record_new_map", "mapping_on_old_map", "abort"):
        raise StateMachineError(f"set_linkpoint: 'then' must be record_new_map, mapping_on_old_map or abort, "
                                f"got {then!r}")
    if then == "mapping_on_old_map":
        map_id = command.args.get("map_id", recognised_map_id) if command is not None else recognised_map_id
        if map_id is None:
            raise StateMachineError("set_linkpoint: mapping_on_old_map needs a recognised place or a map_id")
        return MenuChoice(log_time_ns, "mapping_on_old_map", int(map_id))
    return MenuChoice(log_time_ns, then)
