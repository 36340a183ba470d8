"""Option types for numbers with a valid range, and the shared output options.

A number option names its range once: ``field_type(IcpConfig, "voxel_size_m")`` takes the range
the config field declares (``readers.core.config.ranged``), so ``--voxel`` and the YAML key
``icp.voxel_size_m`` accept the same values; ``number(gt=0)`` is for options with no config field.
NaN and infinity never pass. A bad value is a click usage error, which ``cli.main`` prints as
``mapmgr: error: Invalid value for '--voxel': must be a number > 0, got nan`` with exit 2,
before the command starts any work.
"""
from __future__ import annotations

import typing
from pathlib import Path

import click

from readers.core.config import Range, check_number, field_range
from readers.core.errors import ConfigError


class Number(click.ParamType):
    """A finite float (or integer) inside ``rng``; the error says the range."""

    def __init__(self, rng: Range | None = None, integer: bool = False):
        self.rng = rng
        self.integer = integer
        self.name = "integer" if integer else "number"

    def convert(self, value, param, ctx):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            v = value
        else:
            try:
                v = int(value) if self.integer else float(value)
            except (TypeError, ValueError):
                self.fail(f"expected {'an integer' if self.integer else 'a number'}, got {value!r}", param, ctx)
        try:
            return check_number(v, self.rng, "value", integer=self.integer)
        except ConfigError as e:
            self.fail(str(e).removeprefix("value: "), param, ctx)


def number(*, gt=None, ge=None, lt=None, le=None, integer: bool = False) -> Number:
    """An option type for a number in the given range (no config field behind it)."""
    return Number(Range(gt=gt, ge=ge, lt=lt, le=le), integer)


def field_type(cls, name: str) -> Number:
    """The option type of config field ``name`` of dataclass ``cls``: its type and declared range."""
    hint = typing.get_type_hints(cls)[name]
    return Number(field_range(cls, name), integer=hint is int)


def refuse_existing(paths, force: bool, *, parent_must_exist: bool = True) -> None:
    """A usage error (exit 2, before any work) when an output in ``paths`` exists and ``--force``
    was not given, and (``parent_must_exist``) when its folder does not exist: a long run must not
    end in a traceback with nothing, or half of its files, written."""
    paths = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths or []) if p is not None]
    there = [str(p) for p in paths if p.exists()]
    if there and not force:
        raise click.UsageError(f"{', '.join(there)} exist{'s' if len(there) == 1 else ''}; not "
                               f"overwriting (pass --force to replace)")
    for path in paths if parent_must_exist else ():
        if not path.parent.is_dir():
            raise click.UsageError(f"{path}: folder {path.parent} does not exist (create it first)")


def force_option(f):
    """``--force``: replace outputs that exist (without it they are never overwritten)."""
    return click.option("--force", is_flag=True, help="Replace existing outputs (never done without it).")(f)


