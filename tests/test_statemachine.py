"""The mapping state machine: declarative tables, the seed's Fig. 1 walk-through, manual commands
(the commands file itself: test_readers_commands.py)."""
from __future__ import annotations

import pytest

from mapmgr.events import (CandidateTriggered, ConfigChosen, DoorPassed, DoorSeen, EndOfLog, MenuChoice,
                           PlaceNotRecognised, PlaceRecognised, Started)
from mapmgr.statemachine import (AUTOMATED_TABLE, MANUAL_TABLE, Action, State, StateMachine, StateMachineError,
                                 menu_choice_after)
from readers.commands import read_commands
from readers.records import Command
from tests.support.events import make_event

SEC = 10**9




# --- a tiny executor for the tests: performs the actions on a toy world ----------------------
class ToyRun:
    """Counts what the actions do; the environment answers CHECK_PLACE from a script."""

    def __init__(self, sm: StateMachine, recognised_at: dict[int, tuple[str, int]]):
        self.sm, self.recognised_at = sm, recognised_at
        self.maps: list[str] = []  # profile per map id
        self.current: int | None = None
        self.link_points: list[tuple[int, int]] = []
        self.candidates: dict[str, int] = {}  # candidate name -> map id
        self.pending_from: int | None = None
        self.optimisations = 0
        self.profile_next = "indoor"
        self.kills = 0

    def feed(self, ev) -> None:
        for step in self.sm.update(ev):
            for action in step.actions:
                self.do(action, step)

    def do(self, action: Action, step) -> None:
        t = step.log_time_ns
        if action is Action.CHOOSE_CONFIG:
            self.feed(make_event(ConfigChosen, t, profile=self.profile_next))
        elif action is Action.START_NEW_MAP:
            self.maps.append(step.trigger.profile)
            self.current = len(self.maps) - 1
        elif action is Action.COMPLETE_LINKPOINT and self.pending_from is not None:
            self.link_points.append((self.pending_from, self.current))
            self.pending_from = None
        elif action is Action.STORE_CANDIDATE:
            self.candidates[f"C{len(self.candidates)}"] = self.current
        elif action is Action.CHECK_PLACE:
            hit = self.recognised_at.get(t)
            if hit is None:
                self.feed(PlaceNotRecognised(t, len(self.candidates), 3.0))
            else:
                self.feed(make_event(PlaceRecognised, t, stored_id=hit[0]))
        elif action is Action.PROMOTE_CANDIDATE:
            self.link_points.append((self.current, self.candidates.pop(step.trigger.stored_id)))
        elif action is Action.OPTIMIZE_GRAPH:
            self.optimisations += 1
        elif action is Action.RESUME_MAP:
            self.current = step.trigger.map_id if isinstance(step.trigger, MenuChoice) else \
                self.recognised_at[t][1]
        elif action is Action.BEGIN_LINKPOINT:
            self.pending_from = self.current
        elif action is Action.KILL_SLAM:
            self.kills += 1


def test_automated_walk_through_of_the_seeds_fig1():
    """Map 0 indoor; candidate; door → Map 1 outdoor; door → Map 2 indoor; candidate; door → Map 3;
    door back into Map 0 recognises the first candidate (no new map, Map 0 again); the door towards
    Map 2 recognises the second candidate: 4 maps, 5 link points, no candidate left."""
    sm = StateMachine("automated")
    run = ToyRun(sm, recognised_at={50 * SEC: ("C0", 0), 60 * SEC: ("C1", 2)})
    run.feed(Started(0))
    assert sm.state is State.MAIN_MENU
    run.feed(MenuChoice(0, "record_new_map"))
    assert sm.state is State.MAPPING and run.maps == ["indoor"]
    run.feed(make_event(DoorSeen, 5 * SEC))  # ignored: only the detector's summary counts
    run.feed(make_event(CandidateTriggered, 6 * SEC))
    for t, profile in ((10, "outdoor"), (20, "indoor")):
        run.profile_next = profile
        run.feed(make_event(DoorPassed, t * SEC))
    run.feed(make_event(CandidateTriggered, 25 * SEC))
    run.profile_next = "indoor"
    run.feed(make_event(DoorPassed, 30 * SEC))
    assert len(run.maps) == 4 and run.current == 3
    run.feed(make_event(DoorPassed, 50 * SEC))  # into Map 0: a known place
    assert sm.state is State.MAPPING and run.current == 0 and len(run.maps) == 4
    run.feed(make_event(DoorPassed, 60 * SEC))  # towards Map 2: the second candidate
    run.feed(EndOfLog(70 * SEC))
    assert run.maps == ["indoor", "outdoor", "indoor", "indoor"]
    assert sorted(tuple(sorted(lp)) for lp in run.link_points) == [(0, 1), (0, 2), (0, 3), (1, 2), (2, 3)]
    assert run.candidates == {} and run.optimisations == 2
    assert run.kills == 6  # five door passages and the end of the log
    assert sm.finished and sm.state is State.MAIN_MENU
    assert sm.ignored == {"DoorSeen": 1}


def test_manual_variant_driven_by_commands(tmp_path):
    f = tmp_path / "cmds.yaml"
    f.write_text("commands:\n"
                 "  - {log_time_s: 4.0, action: set_linkpoint_candidate}\n"
                 "  - {log_time_s: 9.0, action: save_linkpoint_rear_img}\n"
                 "  - {log_time_s: 11.0, action: set_linkpoint}\n"
                 "  - {log_time_s: 30.0, action: set_linkpoint}\n")
    cmds = read_commands(f)
    sm = StateMachine("manual")
    run = ToyRun(sm, recognised_at={30 * SEC: ("C0", 0)})
    run.feed(Started(0))
    run.feed(MenuChoice(0, "record_new_map"))
    run.feed(make_event(DoorPassed, 3 * SEC))  # the detector's opinion is not asked in manual mode
    assert sm.state is State.MAPPING and sm.ignored == {"DoorPassed": 1}
    for c in cmds:
        run.feed(c)
        if sm.state is State.MAIN_MENU:
            recognised = run.recognised_at.get(c.log_time_ns)
            run.feed(menu_choice_after(recognised[1] if recognised else None, c.log_time_ns, c))
    run.feed(EndOfLog(40 * SEC))
    assert run.maps == ["indoor", "indoor"]
    assert run.link_points == [(0, 1), (1, 0)]  # the second set_linkpoint closed the loop on C0
    assert run.current == 0 and run.optimisations == 1


def test_user_command_outside_mapping_names_its_line(tmp_path):
    f = tmp_path / "cmds.csv"
    f.write_text("log_time_s,action\n# comment\n1.0,set_linkpoint\n2.0,set_linkpoint_candidate\n")
    cmds = read_commands(f)
    sm = StateMachine("manual")
    sm.update(Started(0))
    sm.update(MenuChoice(0, "record_new_map"))
    sm.update(make_event(ConfigChosen, 0, profile="indoor"))
    sm.update(cmds[0])  # set_linkpoint → Kill_mapping_mode, waiting for the place check
    with pytest.raises(StateMachineError, match=r"set_linkpoint_candidate at 2.000 s \(.*cmds.csv:4\) "
                                                r"arrived in state Kill_mapping_mode"):
        sm.update(cmds[1])


def test_unknown_command_is_named():
    sm = StateMachine("manual")
    sm.update(Started(0))
    sm.update(MenuChoice(0, "record_new_map"))
    sm.update(make_event(ConfigChosen, 0, profile="indoor"))
    with pytest.raises(StateMachineError, match="unknown command 'jump'"):
        sm.update(Command("/mapmgr/commands", 1, 1, "jump"))


def test_commands_are_refused_by_the_automated_machine():
    sm = StateMachine("automated")
    with pytest.raises(StateMachineError, match="run with --manual"):
        sm.update(Command("/mapmgr/commands", 1, 1, "set_linkpoint"))


def test_triggers_must_come_in_log_time_and_nothing_after_finish():
    sm = StateMachine()
    sm.update(Started(5 * SEC))
    with pytest.raises(StateMachineError, match="earlier than the previous trigger"):
        sm.update(MenuChoice(4 * SEC, "record_new_map"))
    sm.update(EndOfLog(6 * SEC))
    assert sm.finished
    with pytest.raises(StateMachineError, match="after the state machine finished"):
        sm.update(make_event(DoorPassed, 7 * SEC))


def test_menu_choice_outside_main_menu_is_an_error():
    sm = StateMachine()
    with pytest.raises(StateMachineError, match="only offered in Main_Menu"):
        sm.update(MenuChoice(0, "delete_map", map_id=1))


def test_mapping_on_an_old_map_resumes_without_choosing_a_configuration():
    sm = StateMachine()
    sm.update(Started(0))
    (step,) = sm.update(MenuChoice(0, "mapping_on_old_map", map_id=2))
    assert step.to_state is State.MAPPING
    assert step.actions == (Action.RESUME_MAP, Action.START_SLAM, Action.INIT_TRACKER)
    assert sm.accepts_poses


@pytest.mark.parametrize("table", [AUTOMATED_TABLE, MANUAL_TABLE], ids=["automated", "manual"])
def test_tables_are_well_formed(table):
    states = {s for s, _ in table} | {t.next_state for t in table.values()}
    assert states == set(State)  # every seed state takes part, no other state exists
    for (state, key), tr in table.items():
        if Action.FINISH in tr.actions:
            assert tr.next_state is State.MAIN_MENU and tr.actions[-1] is Action.FINISH
        if Action.START_SLAM in tr.actions:
            assert tr.next_state is State.MAPPING and Action.INIT_TRACKER in tr.actions
        if tr.next_state is State.KILL_MAPPING:
            assert Action.CHECK_PLACE in tr.actions and Action.KILL_SLAM in tr.actions
    for state in State:  # the log can end in any state
        assert (state, "EndOfLog") in table or state is State.INITIALIZE


def test_menu_choice_after_set_linkpoint_defaults_and_override():
    assert menu_choice_after(3, 7).choice == "mapping_on_old_map" and menu_choice_after(3, 7).map_id == 3
    assert menu_choice_after(None, 7).choice == "record_new_map"
    cmd = Command("/c", 7, 7, "set_linkpoint", {"then": "abort"})
    assert menu_choice_after(3, 7, cmd).choice == "abort"
    with pytest.raises(StateMachineError, match="needs a recognised place or a map_id"):
        menu_choice_after(None, 7, Command("/c", 7, 7, "set_linkpoint", {"then": "mapping_on_old_map"}))


# --- the Map Manager's configuration (mmconfig) ------------------------------------------------
def test_config_overlay_with_the_seeds_names_and_dump_round_trip():
    import dataclasses

    import yaml

    from mapmgr.config import MapManagerConfig, compose_config, dump

    @dataclasses.dataclass(frozen=True)
    class Detector:  # stands for a perception section (its own package defines the real one)
        deriv_door_thr: float = 0.5
        num_last_imgs: int = 5

    values = {"initial_variance_x": 0.04, "use_global_tracker": False, "mode": "manual",
              "tracker": {"search_sigma_k": 2}, "environment_detector": {"num_last_imgs": 3}}
    cfg = compose_config(values, "params.yaml", sections={"environment_detector": Detector()})
    mm = cfg.map_manager
    assert mm.initial_variance_x == 0.04 and mm.initial_variance_y == MapManagerConfig().initial_variance_y
    assert mm.use_global_tracker is False and mm.tracker.search_sigma_k == 2.0
    assert cfg.sections["environment_detector"].num_last_imgs == 3
    text = dump(cfg)
    again = compose_config(yaml.safe_load(text), sections={"environment_detector": Detector()})
    assert again == cfg
    assert text.splitlines()[0] == "mode: manual"


def test_config_errors_name_the_key():
    from mapmgr.config import compose_config
    from readers.core.errors import ConfigError

    with pytest.raises(ConfigError, match="params.yaml: unknown key 'initial_varaince_x'; did you mean 'initial_variance_x'"):
        compose_config({"initial_varaince_x": 1.0}, "params.yaml")
    with pytest.raises(ConfigError, match=r"params.yaml.initial_variance_theta: must be > 0"):
        compose_config({"initial_variance_theta": 0.0}, "params.yaml")
    with pytest.raises(ConfigError, match=r"config_criterion: expected one of range, psnr, ssim, cnn"):
        compose_config({"config_criterion": "lidar"})
    with pytest.raises(ConfigError, match=r"tracker.search_sigma_k: value out of range"):
        compose_config({"tracker": {"search_sigma_k": -1}})
