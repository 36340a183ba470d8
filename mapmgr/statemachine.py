"""The Map Manager's mapping state machine (seed: "State Machine Mapping" and its automated form).

The states are the seed's. The behaviour is one declarative table per variant,
(state, trigger) → (next state, actions): the machine only decides; whoever drives it (the
replay) performs the actions in order, in log time, and feeds back the events they produce.

Triggers are events: the perception stages' (``CandidateTriggered``, ``DoorPassed``,
``ConfigChosen``, ``PlaceRecognised``), the ones defined here (``Started``,
``PlaceNotRecognised``, ``MenuChoice``, ``EndOfLog``) and, in the manual variant, the user's
``Command`` records (the seed's service calls, read from a commands file, see ``commands_file``).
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

import csv
import enum
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

import yaml

from mapmgr.events import Event
from readers.core.config import suggest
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


MenuChoiceName = Literal["record_new_map", "mapping_on_old_map", "delete_map", "delete_linkpoint", "abort"]
MENU_CHOICES = ("record_new_map", "mapping_on_old_map", "delete_map", "delete_linkpoint", "abort")


@dataclass(frozen=True)
class Started(Event):
    """The replay begins (Initialize)."""


@dataclass(frozen=True)
class PlaceNotRecognised(Event):
    """CHECK_PLACE found no stored place matching the current images."""

    places_compared: int = 0
    best_median_good_matches: float = 0.0


@dataclass(frozen=True)
class MenuChoice(Event):
    """A main-menu choice (from the CLI, the commands file or the replay's defaults)."""

    choice: MenuChoiceName = "record_new_map"
    map_id: int | None = None
    lp_id: int | None = None


@dataclass(frozen=True)
class EndOfLog(Event):
    """The record stream is exhausted."""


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


# --- the manual commands file ------------------------------------------------------------------
COMMANDS_TOPIC = "/mapmgr/commands"
COMMAND_ACTIONS = ("set_linkpoint", "save_linkpoint_rear_img", "set_linkpoint_candidate")
_ITEM_KEYS = ("log_time_s", "log_time_ns", "action", "args")


class CommandsFileError(MapmgrError):
    """The manual commands file is unreadable or has a bad line (the message names it)."""


def read_commands(path: str | Path) -> list[Command]:
    """The seed's service calls at log times, from a YAML or CSV file, sorted by log time.

    YAML: a list (or ``commands:`` holding a list) of mappings with ``log_time_s`` (float
    seconds) or ``log_time_ns`` (integer), ``action`` and optional ``args`` (a mapping, e.g.
    ``then: record_new_map``). CSV: a header ``log_time_s,action`` or ``log_time_ns,action``, one
    command per row, further columns become args; ``#`` starts a comment line. The format is
    told from the content (a CSV header line), never from the file name. Every command's
    ``args['source']`` is ``file:line`` for later messages.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise CommandsFileError(f"{p}: cannot read commands file ({e})") from None
    first = next((ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
    if first.startswith("log_time_") and "," in first:
        items = _csv_items(p, text)
    else:
        items = _yaml_items(p, text)
    cmds = [_command(p, line, item) for line, item in items]
    return sorted(cmds, key=lambda c: c.log_time_ns)


def _yaml_error(p: Path, e: yaml.YAMLError) -> CommandsFileError:
    mark = getattr(e, "problem_mark", None)
    at = f":{mark.line + 1}" if mark is not None else ""
    why = getattr(e, "problem", None) or getattr(e, "reason", None) or " ".join(str(e).split())
    return CommandsFileError(f"{p}{at}: not valid YAML ({why})")


def _yaml_items(p: Path, text: str) -> list[tuple[int, Any]]:
    try:
        loader = yaml.SafeLoader(text)  # rejects control characters already (found by fuzzing)
    except yaml.YAMLError as e:
        raise _yaml_error(p, e) from None
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as e:
        raise _yaml_error(p, e) from None
    except RecursionError:
        raise CommandsFileError(f"{p}: YAML nested too deeply to be a commands file") from None
    finally:
        loader.dispose()
    if isinstance(data, dict) and set(data) == {"commands"}:
        node = next(v for k, v in node.value if k.value == "commands")
        data = data["commands"]
    if data is None:
        return []
    if not isinstance(data, list):
        raise CommandsFileError(f"{p}:1: expected a list of commands (or 'commands:' holding one)")
    return [(n.start_mark.line + 1, item) for n, item in zip(node.value, data)]


def _csv_items(p: Path, text: str) -> list[tuple[int, Any]]:
    rows = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    header = [h.strip() for h in next(csv.reader([rows[0][1]]))]
    out = []
    for line, raw in rows[1:]:
        values = [v.strip() for v in next(csv.reader(io.StringIO(raw)))]
        if len(values) > len(header):
            raise CommandsFileError(f"{p}:{line}: {len(values)} values but the header has {len(header)} columns")
        item: dict[str, Any] = dict(zip(header, values))
        args = {k: v for k, v in item.items() if k not in ("log_time_s", "log_time_ns", "action") and v != ""}
        item = {k: v for k, v in item.items() if k in ("log_time_s", "log_time_ns", "action")}
        if args:
            item["args"] = args
        out.append((line, item))
    return out


def _command(p: Path, line: int, item: Any) -> Command:
    where = f"{p}:{line}"
    if not isinstance(item, dict):
        raise CommandsFileError(f"{where}: expected a mapping with log_time_s and action, got {item!r}")
    for key in item:
        if key not in _ITEM_KEYS:
            raise CommandsFileError(f"{where}: unknown key {key!r}{suggest(key, _ITEM_KEYS)}")
    t_ns = _time_ns(where, item)
    action = item.get("action")
    if action not in COMMAND_ACTIONS:
        raise CommandsFileError(f"{where}: unknown action {action!r}{suggest(action, COMMAND_ACTIONS, 'known')}")
    args = item.get("args") or {}
    if not isinstance(args, dict):
        raise CommandsFileError(f"{where}: args must be a mapping, got {args!r}")
    then = args.get("then")
    if then is not None and (action != "set_linkpoint" or then not in ("record_new_map", "mapping_on_old_map", "abort")):
        raise CommandsFileError(f"{where}: 'then' is an argument of set_linkpoint and must be record_new_map, "
                                f"mapping_on_old_map or abort, got {then!r} on {action}")
    return Command(COMMANDS_TOPIC, t_ns, t_ns, action, {**args, "source": where})


def _time_ns(where: str, item: dict) -> int:
    has_s, has_ns = "log_time_s" in item, "log_time_ns" in item
    if has_s == has_ns:
        raise CommandsFileError(f"{where}: give exactly one of log_time_s (seconds) or log_time_ns")
    raw = item["log_time_s"] if has_s else item["log_time_ns"]
    try:
        if isinstance(raw, bool):
            raise ValueError
        if has_s:
            value = float(raw)
            t_ns = int(round(value * 1e9))
        else:
            if isinstance(raw, float) or (isinstance(raw, str) and not raw.lstrip("-").isdigit()):
                raise ValueError
            t_ns = int(raw)
            value = t_ns
    except (TypeError, ValueError, OverflowError):
        unit = "seconds" if has_s else "integer nanoseconds"
        raise CommandsFileError(f"{where}: log time {raw!r} is not a number of {unit}") from None
    if not value >= 0:
        raise CommandsFileError(f"{where}: log time must be >= 0, got {raw!r}")
    return t_ns
