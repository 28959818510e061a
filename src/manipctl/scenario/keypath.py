"""Scenario key paths: ``section.key.0.field`` addresses a value in a scenario table.

Dots separate keys; a decimal part indexes a list (0-based). One walker serves the
``--set`` overrides, the Monte Carlo draws and the sweep grids, so a path means the same
everywhere and fails the same way: a ``ConfigError`` naming the path and the part that
does not exist.

Layer: ``manipctl.scenario``, its bottom; imports only ``errors``. Used by
``scenario.scenario``, ``scenario.montecarlo`` and the studies.
"""

from __future__ import annotations

import tomllib
from typing import Any

from ..errors import ConfigError

_MISSING = object()


def split(path: str) -> list[str]:
    """The parts of ``path``; an empty part (``a..b``, a leading dot) is an error."""
    if not path.strip():
        raise ConfigError("no key (expected section.key)")
    parts = path.strip().split(".")
    if not all(parts):
        raise ConfigError(f"{path}: empty key")
    return parts


def _child(node: Any, part: str, here: str, create: bool) -> Any:
    if isinstance(node, list):
        if not part.isdigit() or int(part) >= len(node):
            raise ConfigError(f"{here}: no such list item (the list has {len(node)})")
        return node[int(part)]
    if isinstance(node, dict):
        if part not in node:
            if not create:
                return _MISSING
            node[part] = {}
        return node[part]
    raise ConfigError(f"{here}: {here.rsplit('.', 1)[0]} is not a table or a list")


def get(table: dict, path: str, default: Any = None) -> Any:
    """The value at ``path``, or ``default`` when a table along it lacks the key. A list
    index out of range, or a path through a number or a string, is a ConfigError."""
    node: Any = table
    parts = split(path)
    for depth, part in enumerate(parts):
        node = _child(node, part, ".".join(parts[:depth + 1]), create=False)
        if node is _MISSING:
            return default
    return node


def set(table: dict, path: str, value: Any) -> None:  # noqa: A001 - the verb of a key path
    """Set the value at ``path``, creating missing tables (never list items)."""
    parts = split(path)
    node: Any = table
    for depth, part in enumerate(parts[:-1]):
        node = _child(node, part, ".".join(parts[:depth + 1]), create=True)
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ConfigError(f"{path}: no such list item (the list has {len(node)})")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError(f"{path}: {'.'.join(parts[:-1])} is not a table or a list")


def parse_value(text: str) -> Any:
    """A command-line value as TOML (numbers, booleans, lists, quoted strings) or a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def distinct(given) -> None:
    """``given``: (what, path) pairs, e.g. ("--set sim.dt=1e-3", "sim.dt"). A path given
    twice, or inside another one (``initial.q`` and ``initial.q.0``), is a ConfigError
    naming both: which value would win is not for the order of the arguments to decide."""
    seen: dict[tuple[str, ...], str] = {}
    for what, path in given:
        parts = tuple(p.strip() for p in path.strip().split("."))
        for other, earlier in seen.items():
            if parts[:len(other)] == other or other[:len(parts)] == parts:
                how = "given twice (also by" if other == parts else "overlaps (with"
                raise ConfigError(f"{what}: {'.'.join(parts)} {how} {earlier}); give each "
                                  "key once")
        seen[parts] = what


def apply(table: dict, overrides) -> dict:
    """Apply ``key.path=value`` overrides (strings) in place; a new key is added and left to
    the validation of the table to accept or reject; a key given twice is an error
    (``distinct``)."""
    for item in overrides or ():
        if not isinstance(item, str) or "=" not in item:
            raise ConfigError(f"--set {item!r}: expected section.key=value")
    distinct((f"--set {item}", item.split("=", 1)[0]) for item in overrides or ())
    for item in overrides or ():
        path, text = item.split("=", 1)
        try:
            set(table, path, parse_value(text.strip()))
        except ConfigError as err:
            raise ConfigError(f"--set {item}: {err}") from None
    return table
