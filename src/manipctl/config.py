"""Validated frozen dataclasses from TOML tables.

``parse(cls, table, where)`` builds a frozen dataclass from a mapping: unknown keys are
rejected (with a suggestion), values are type-checked and converted, and the class's own
``__post_init__`` checks its rules by raising ``Invalid(field, rule)``. Every failure becomes
one ``ConfigError`` line that names the full key, e.g. ``ppf.rho0: must be > 0 (got -1)``.

Layer: foundation (with ``errors``, ``extras``, ``style``, ``metrics``, ``io``, ``records``);
imports only ``errors``. Used by the gains of every law (``controllers``), the plant models
(``plants``), the scenario's sections and components, the studies and the paper.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, get_args, get_origin, get_type_hints

from .errors import ConfigError


class Invalid(Exception):
    """Raised inside ``__post_init__``: ``Invalid("gamma", "must be > 0 (got -1)")``."""

    def __init__(self, field: str, rule: str):
        super().__init__(f"{field}: {rule}")
        self.field = field
        self.rule = rule


def require(condition: bool, field: str, rule: str, value: Any = None) -> None:
    if not condition:
        got = "" if value is None else f" (got {value!r})"
        raise Invalid(field, f"{rule}{got}")


def unknown_key(key: str, known: typing.Iterable[str], where: str) -> ConfigError:
    full = f"{where}.{key}" if where else key
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    choices = ", ".join(sorted(known))
    return ConfigError(f"{full}: unknown key{hint}; expected one of: {choices}")


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if origin is tuple:
        return f"a list of {_type_name(get_args(tp)[0])}"
    if tp is type(None):
        return "none"
    return getattr(tp, "__name__", str(tp))


def _fits(value: Any, tp: Any) -> bool:
    """Whether ``value`` has the shape of the number or list type ``tp`` (whatever its items
    or rules), so that a union reports that option's own error, e.g. a non-finite number."""
    if get_origin(tp) is tuple:
        return isinstance(value, list | tuple)
    if tp in (float, int):
        return not isinstance(value, bool) and isinstance(value, int if tp is int else int | float)
    return False


def coerce(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert it (list -> tuple)."""
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        present = [a for a in get_args(tp) if a is not type(None)]
        if value is not None and len(present) == 1:
            return coerce(value, present[0], where)      # Optional[X]: X's own message
        fitting = [a for a in present if _fits(value, a)]
        if len(fitting) == 1:
            return coerce(value, fitting[0], where)      # the one it can be: its own message
        for option in get_args(tp):
            try:
                return coerce(value, option, where)
            except ConfigError:
                continue
        raise ConfigError(f"{where}: expected {_type_name(tp)} (got {value!r})")
    if origin is Literal:
        if value not in get_args(tp):
            raise ConfigError(f"{where}: must be one of {_type_name(tp)} (got {value!r})")
        return value
    if origin is tuple:
        item = get_args(tp)[0]
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected {_type_name(tp)} (got {value!r})")
        return tuple(coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value))
    if tp is type(None):
        if value is not None:
            raise ConfigError(f"{where}: expected none (got {value!r})")
        return None
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number (got {value!r})")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{where}: must be a finite number (got {value!r})")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer (got {value!r})")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false (got {value!r})")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string (got {value!r})")
        return value
    if dataclasses.is_dataclass(tp):
        return parse(tp, value, where)
    if isinstance(tp, type) and isinstance(value, tp):
        return value            # prepared already, checked by its own class (a table's samples)
    raise TypeError(f"unsupported annotation {tp!r} at {where}")


@functools.cache
def _type_hints(cls: type) -> dict:
    return get_type_hints(cls)


def parse(cls: type, table: Any, where: str):
    """Build the frozen dataclass ``cls`` from ``table``; see the module docstring."""
    if isinstance(table, cls):
        return table
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table (got {table!r})")
    hints = _type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    for key in table:
        if key not in names:
            raise unknown_key(key, names, where)
    prefix = f"{where}." if where else ""
    for f in dataclasses.fields(cls):          # else the dataclass's TypeError names no key
        if (f.init and f.name not in table and f.default is dataclasses.MISSING
                and f.default_factory is dataclasses.MISSING):
            raise ConfigError(f"{prefix}{f.name}: missing (required)")
    kwargs = {}
    for name in names:
        if name in table:
            kwargs[name] = coerce(table[name], hints[name], f"{prefix}{name}")
    try:
        return cls(**kwargs)
    except Invalid as err:
        raise ConfigError(f"{prefix}{err.field}: {err.rule}") from None


def as_table(obj: Any) -> Any:
    """The TOML-ready form of a (nested) dataclass: dicts, lists, scalars; None dropped."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {}
        for f in dataclasses.fields(obj):
            value = as_table(getattr(obj, f.name))
            if value is not None:
                out[f.name] = value
        return out
    if isinstance(obj, Mapping):
        return {k: as_table(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list | tuple):
        return [as_table(v) for v in obj]
    return obj
