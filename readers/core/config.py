"""Typed configuration: frozen dataclasses with defaults in code and a YAML overlay.

Each component defines its own frozen dataclass (the seed's parameter names, its defaults).
``overlay(cls_instance, mapping, where)`` returns a new instance with the mapping's values,
rejecting unknown keys with a suggestion and values of the wrong type, naming the key.
"""
from __future__ import annotations

import dataclasses
import difflib
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from readers.core.errors import ConfigError

T = TypeVar("T")


def suggest(name: Any, known, label: str = "known keys") -> str:
    """The tail of an unknown-name message, the project's one "did you mean": the closest of
    ``known`` (kept in the caller's order), or the whole list when none is close."""
    known = [str(k) for k in known]
    close = difflib.get_close_matches(str(name), known, n=1)
    return f"; did you mean '{close[0]}'?" if close else f"; {label}: {', '.join(known)}"


def overlay(base: T, values: dict[str, Any] | None, where: str = "config") -> T:
    """``base`` with ``values`` applied; nested dataclasses take nested mappings."""
    if values is None:
        return base
    if not isinstance(values, dict):
        raise ConfigError(f"{where}: expected a mapping of keys to values, got {type(values).__name__}")
    fields = {f.name: f for f in dataclasses.fields(base)}
    hints = typing.get_type_hints(type(base))
    changes: dict[str, Any] = {}
    for key, value in values.items():
        if key not in fields:
            raise ConfigError(f"{where}: unknown key {key!r}{suggest(key, sorted(fields))}")
        current = getattr(base, key)
        if dataclasses.is_dataclass(current):
            changes[key] = overlay(current, value, f"{where}.{key}")
        else:
            changes[key] = _coerce(value, hints.get(key), f"{where}.{key}")
    return dataclasses.replace(base, **changes)


def _coerce(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{where}: expected a string, got {value!r}")
    if origin is typing.Literal:
        allowed = typing.get_args(hint)
        if value in allowed:
            return value
        raise ConfigError(f"{where}: expected one of {', '.join(map(str, allowed))}, got {value!r}")
    if origin in (tuple, list):
        if isinstance(value, (list, tuple)):
            return tuple(value) if origin is tuple else list(value)
        raise ConfigError(f"{where}: expected a list, got {value!r}")
    return value


def not_text(p: Path, e: UnicodeDecodeError, expected: str) -> str:
    """The message for a file that is not UTF-8 text: which byte, where, and what was wanted."""
    return (f"{p}: not a text file (byte {e.object[e.start]:#04x} at offset {e.start} is not "
            f"UTF-8); expected {expected}")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """The top-level mapping of a YAML config file; every way the file can be bad (unreadable,
    binary, not YAML, nested too deeply, not a mapping) is one ``ConfigError`` naming it."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"{p}: cannot read config file ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise ConfigError(not_text(p, e, "a YAML config file")) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: not valid YAML ({(str(e).splitlines() or ['?'])[0]})") from None
    except RecursionError:
        raise ConfigError(f"{p}: YAML nested too deeply to be a config file") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping at the top level")
    return data


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)
