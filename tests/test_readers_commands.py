"""The manual variant's commands file (``readers.commands``): YAML and CSV, errors naming the line."""
from __future__ import annotations

import pytest

from readers.commands import CommandsFileError, read_commands

SEC = 10**9


def test_yaml_and_csv_give_the_same_sorted_commands(tmp_path):
    y = tmp_path / "a.yaml"
    y.write_text("- log_time_s: 12.5\n  action: set_linkpoint\n  args: {then: record_new_map}\n"
                 "- log_time_ns: 3000000000\n  action: set_linkpoint_candidate\n")
    c = tmp_path / "b.txt"  # the format is told from the content, not the name
    c.write_text("log_time_s,action,then\n12.5,set_linkpoint,record_new_map\n3,set_linkpoint_candidate,\n")
    for f in (y, c):
        cmds = read_commands(f)
        assert [(x.log_time_ns, x.action) for x in cmds] == [(3 * SEC, "set_linkpoint_candidate"),
                                                            (12_500_000_000, "set_linkpoint")]
        assert cmds[1].args["then"] == "record_new_map" and cmds[1].stamp_ns == cmds[1].log_time_ns
        assert cmds[1].topic == "/mapmgr/commands"
    assert read_commands(y)[1].args["source"] == f"{y}:1"
    assert read_commands(c)[1].args["source"] == f"{c}:2"


@pytest.mark.parametrize("text, message", [
    ("- {log_time_s: 1.0, action: set_linkpoint}\n- {log_time_s: 2.0, action: set_link_point}\n",
     r":2: unknown action 'set_link_point'; did you mean 'set_linkpoint'"),
    ("- {log_time_s: 1.0, action: set_linkpoint}\n\n- {action: set_linkpoint}\n",
     r":3: give exactly one of log_time_s"),
    ("- {log_time_s: 1.0, log_time_ns: 5, action: set_linkpoint}\n", r":1: give exactly one"),
    ("- {log_time_s: soon, action: set_linkpoint}\n", r":1: log time 'soon' is not a number of seconds"),
    ("- {log_time_ns: 1.5, action: set_linkpoint}\n", r":1: log time 1.5 is not a number of integer nanoseconds"),
    ("- {log_time_s: -1, action: set_linkpoint}\n", r":1: log time must be >= 0"),
    ("- {log_time_s: 1, action: set_linkpoint, arg: 1}\n", r":1: unknown key 'arg'; did you mean 'args'"),
    ("- {log_time_s: 1, action: set_linkpoint_candidate, args: {then: abort}}\n", r":1: 'then' is an argument"),
    ("- {log_time_s: 1, action: set_linkpoint\n", r"not valid YAML"),
    ("log_time_s: 1\n", r":1: expected a list of commands"),
    ("- just text\n", r":1: expected a mapping"),
    ("log_time_s,action\n1.0,set_linkpoint\n2.0,set_linkpoint,extra\n", r":3: 3 values but the header has 2"),
    ("log_time_s,action\nx,set_linkpoint\n", r":2: log time 'x' is not a number"),
])
def test_bad_commands_file_names_the_line(tmp_path, text, message):
    f = tmp_path / "cmds"
    f.write_text(text)
    with pytest.raises(CommandsFileError, match=message):
        read_commands(f)


def test_missing_commands_file(tmp_path):
    with pytest.raises(CommandsFileError, match="cannot read commands file"):
        read_commands(tmp_path / "none.yaml")


def test_empty_commands_file_is_an_empty_list(tmp_path):
    f = tmp_path / "empty.yaml"
    f.write_text("# nothing yet\n")
    assert read_commands(f) == []
