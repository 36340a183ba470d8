"""Perception events for the tests with only the fields a test cares about."""
from __future__ import annotations

import dataclasses
import typing


def make_event(cls, log_time_ns: int, **given):
    """A perception event (``mapmgr.events``, owned by the perception stages) with the fields a
    test relies on; the other required fields get neutral values from their type, so that the
    test does not break when perception adds a field the state machine does not read."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name == "log_time_ns" or f.name in given:
            continue
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            values[f.name] = _neutral(hints[f.name])
    return cls(log_time_ns=log_time_ns, **values, **given)


def _neutral(hint):
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        return args[0]
    if type(None) in args:
        return None
    if origin is tuple or hint is tuple:
        return ()
    return {bool: False, int: 0, float: 0.0, str: ""}.get(hint, None)
