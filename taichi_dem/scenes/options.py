"""Scene options: frozen dataclasses whose fields carry their help text and allowed values.

A scene declares its options once, as a dataclass built with :func:`option`; the
command line (``taichi-dem <scene> --help``) is generated from the same fields, so
the Python API, the CLI and their validation cannot drift apart.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import typing


def option(default, help: str, choices: tuple | None = None):
    """A dataclass field with its help text (units in brackets) and, for enumerations, its choices."""
    return dataclasses.field(default=default, metadata={"help": help, "choices": choices})


class OptionError(ValueError):
    """A scene option with a value it cannot have; ``name`` is the option's field name."""

    def __init__(self, name: str, message: str):
        super().__init__(f"{name} {message}")
        self.name = name
        self.message = message


def check_choices(options) -> None:
    """Refuse a value outside a field's choices, naming the option and the allowed values."""
    for f in dataclasses.fields(options):
        choices = f.metadata.get("choices")
        value = getattr(options, f.name)
        if choices and value not in choices:
            raise OptionError(f.name, f"must be one of {choices}, got {value!r}")


def require(condition: bool, name: str, allowed: str, value) -> None:
    """Raise :class:`OptionError` naming option ``name`` and what is allowed unless ``condition``."""
    if not condition:
        raise OptionError(name, f"must be {allowed}, got {value!r}")


def finite_positive(options, *names: str) -> None:
    """Each named option is a finite number > 0."""
    for name in names:
        v = getattr(options, name)
        require(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, "a finite number > 0", v)


def add_options(parser: argparse.ArgumentParser, cls) -> None:
    """One ``--flag`` per field of the options dataclass ``cls``: ``--name-with-dashes``;
    booleans as ``--x/--no-x``; enumerations with ``choices``."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        text = f.metadata.get("help", "")
        kind = hints[f.name]
        if kind is bool:
            parser.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=f.default,
                                help=text)
            continue
        if kind not in (int, float, str):                      # Optional[X]: the X
            kind = next(a for a in typing.get_args(kind) if a is not type(None))
        choices = [c for c in (f.metadata.get("choices") or ()) if c is not None] or None
        parser.add_argument(flag, dest=f.name, type=kind, default=f.default, choices=choices,
                            help=f"{text} (default: %(default)s)")


def options_from(parser: argparse.ArgumentParser, cls, args: argparse.Namespace):
    """The options dataclass from parsed arguments; a refused value exits 2 with the usage."""
    try:
        return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})
    except OptionError as e:
        parser.error(f"argument --{e.name.replace('_', '-')}: {e.message}")
