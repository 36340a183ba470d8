"""A rosbags typestore per log, extended with the message definitions the log itself carries.

ROS1 bags carry a full ``.msg`` definition per connection, MCAP files carry schemas
(``ros1msg``, ``ros2msg``, ``ros2idl``), ROS2 sqlite3 bags usually carry none. A log's own
definitions win over the built-in store (a custom ``prtcl`` type, or an old revision of a
standard type); types the log only names are filled from the built-in store of its ROS version.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore, get_types_from_idl, get_types_from_msg
from rosbags.typesys.store import Typestore

from readers.core.errors import LogFormatError

IDL_SEPARATOR = "=" * 80 + "\n"


@dataclass(frozen=True)
class Definition:
    msgtype: str  # e.g. "sensor_msgs/msg/LaserScan"
    format: str  # "msg", "idl" or "" (no definition carried)
    text: str


_BASE_CACHE: dict[str, Typestore] = {}


def base_store(ros_version: int) -> Typestore:
    """The built-in store for ROS1 (noetic) or ROS2 (humble), built once per process."""
    key = "ros1" if ros_version == 1 else "ros2"
    if key not in _BASE_CACHE:
        _BASE_CACHE[key] = get_typestore(Stores.ROS1_NOETIC if ros_version == 1
                                         else Stores.ROS2_HUMBLE)
    return _BASE_CACHE[key]


def parse_definition(defn: Definition) -> dict:
    """Parse one carried definition into rosbags' typesdict (empty when nothing is carried)."""
    if not defn.text.strip():
        return {}
    if defn.format == "msg":
        return dict(get_types_from_msg(defn.text, defn.msgtype))
    if defn.format == "idl":
        if defn.text.startswith(IDL_SEPARATOR + "IDL: "):
            out: dict = {}
            for part in defn.text.split(IDL_SEPARATOR)[1:]:
                out.update(get_types_from_idl(part.split("\n", 1)[1]))
            return out
        return dict(get_types_from_idl(defn.text))
    return {}


def _referenced_names(desc) -> Iterable[str]:
    if isinstance(desc, str):
        yield desc
    elif isinstance(desc, (tuple, list)):
        for item in desc:
            yield from _referenced_names(item)


def _complete(typs: dict, base: Typestore, wanted: Iterable[str]) -> dict:
    """Add from ``base`` every type named (directly or transitively) but not yet defined."""
    out = dict(typs)
    todo = [name for name in wanted if name not in out]
    for _, fields in list(out.values()):
        todo.extend(n for n in _referenced_names(fields) if n in base.fielddefs)
    while todo:
        name = todo.pop()
        if name in out or name not in base.fielddefs:
            continue
        out[name] = base.fielddefs[name]
        todo.extend(n for n in _referenced_names(out[name][1]) if n in base.fielddefs)
    return out


_STORE_CACHE: dict[tuple, Typestore] = {}
_STORE_CACHE_MAX = 32


def build_typestore(definitions: Iterable[Definition], *, ros_version: int,
                    where: str) -> Typestore:
    """A store holding the log's own definitions, completed from the built-in store.

    Stores are cached by their definitions, so logs with the same types (the files of a split
    bag, repeated runs) share one store and rosbags generates its deserialisers once.
    ``where`` names the log in error messages.
    """
    defs = sorted(set(definitions), key=lambda d: (d.msgtype, d.format, d.text))
    key = (ros_version, tuple(defs))
    if key not in _STORE_CACHE:
        if len(_STORE_CACHE) >= _STORE_CACHE_MAX:
            _STORE_CACHE.pop(next(iter(_STORE_CACHE)))
        _STORE_CACHE[key] = _build(defs, ros_version, where)
    return _STORE_CACHE[key]


def _build(defs: list[Definition], ros_version: int, where: str) -> Typestore:
    typs: dict = {}
    for defn in defs:
        try:
            typs.update(parse_definition(defn))
        except Exception as exc:  # rosbags raises several parser error types
            raise LogFormatError(
                f"{where}: cannot parse the message definition of {defn.msgtype!r} carried by "
                f"the log ({type(exc).__name__}: {' '.join(str(exc).split())[:300]})") from None
    base = base_store(ros_version)
    typs = _complete(typs, base, [d.msgtype for d in defs])
    _check_closed(typs, where)
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(typs)
    except Exception as exc:
        raise LogFormatError(f"{where}: message definitions carried by the log are "
                             f"inconsistent ({' '.join(str(exc).split())[:300]})") from None
    return store


def _field_types(desc) -> Iterable[str]:
    """The message types a rosbags field description refers to (arrays and sequences too)."""
    kind, rest = desc
    if kind == Nodetype.NAME:
        yield rest
    elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        yield from _field_types(rest[0])


def _check_closed(typs: dict, where: str) -> None:
    """Every type a definition uses is defined, and none contains itself: rosbags would fail
    later, on the first message, with a KeyError or a RecursionError (found by fuzzing)."""
    uses = {name: {t for _, desc in fields for t in _field_types(desc)}
            for name, (_, fields) in typs.items()}
    for name, used in sorted(uses.items()):
        missing = sorted(used - uses.keys())
        if missing:
            raise LogFormatError(f"{where}: the message definition of {name!r} uses "
                                 f"{', '.join(map(repr, missing))}, which the log does not "
                                 f"define")
    done: set[str] = set()
    for name in sorted(uses):
        _visit(name, uses, (), done, where)


def _visit(name: str, uses: dict, path: tuple, done: set, where: str) -> None:
    if name in path:
        raise LogFormatError(f"{where}: the message definition of {path[0]!r} contains itself "
                             f"({' -> '.join(path + (name,))}); ROS messages cannot nest so")
    if name in done:
        return
    for used in sorted(uses[name]):
        _visit(used, uses, path + (name,), done, where)
    done.add(name)


def field_names(store: Typestore, msgtype: str) -> list[str]:
    """The field names of ``msgtype`` (empty when the store does not know it)."""
    entry = store.fielddefs.get(msgtype)
    return [name for name, _ in entry[1]] if entry else []


def field_type(store: Typestore, msgtype: str, field: str) -> tuple:
    """The raw rosbags field description of one field, or () when unknown."""
    entry = store.fielddefs.get(msgtype)
    if not entry:
        return ()
    for name, desc in entry[1]:
        if name == field:
            return desc
    return ()


def deserializer(store: Typestore, encoding: str, msgtype: str):
    """``payload -> message`` for one type: rosbags' generated deserialiser for it, looked up
    once (what ``Typestore.deserialize_ros1/_cdr`` do per call), with the same size checks."""
    msgdef = store.get_msgdef(msgtype)
    cls = msgdef.cls
    if encoding == "ros1":
        fn = msgdef.deserialize_ros1

        def des_ros1(data):
            msg, pos = fn(data, 0, cls, store)
            if pos != len(data):
                raise ValueError(f"ROS1 message size mismatch for {msgtype!r}")
            return msg
        return des_ros1
    le, be = msgdef.deserialize_cdr_le, msgdef.deserialize_cdr_be

    def des_cdr(data):
        if len(data) < 4 or data[0] != 0 or data[1] > 1:
            raise ValueError("invalid or unsupported CDR encapsulation")
        msg, pos = (le if data[1] else be)(memoryview(data)[4:], 0, cls, store)
        if pos + 4 + 3 < len(data):
            raise ValueError(f"CDR message size mismatch for {msgtype!r}")
        return msg
    return des_cdr
