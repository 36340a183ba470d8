"""The manual variant's commands file: the seed's service calls, at log times, as ``Command`` records.

The seed's user drives the manual state machine with ROS service calls (``set_linkpoint``,
``save_linkpoint_rear_img``, ``set_linkpoint_candidate``); offline they come from a YAML or CSV
file. This is a reader like the log readers: it decodes the file at the boundary into frozen
``Command`` records on the ``/mapmgr/commands`` topic, with ``stamp_ns == log_time_ns``, and the
replay merges them into the log's records by log time. A bad file is a ``CommandsFileError``
naming the file and line.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import yaml

from readers.core.config import suggest
from readers.core.errors import MapmgrError
from readers.records import Command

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
