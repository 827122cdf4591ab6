"""The grid of a sweep: ``--grid KEY=V1,V2,...`` options (or a Python mapping) as value texts, and the points'
folder names. Values stay text here; they are read as YAML when applied, like ``--set`` values (fel.config.core)."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from typing import Any

from fel.errors import FelError

__all__ = ["check_grid", "grid_texts", "parse_grid", "point_names", "split_values"]

MAX_GRID_POINTS = 10_000  # each point is validated (its URDF loaded, its gains checked) before anything runs


def split_values(text: str) -> list[str]:
    """``V1,V2,...`` split at the commas outside brackets, braces and quotes (a value may be a YAML list)."""
    values, depth, quote, current = [], 0, "", ""
    for char in text:
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append(current.strip())
            current = ""
            continue
        current += char
    values.append(current.strip())
    return values


def parse_grid(items: Sequence[str]) -> dict[str, list[str]]:
    """``--grid KEY=V1,V2,...`` options as {key: [value text, ...]}, in the order given."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise FelError(f"--grid {item!r} is not KEY=V1,V2,...; write e.g. --grid joints.elbow.kd=5,10")
        values = split_values(text)
        if any(v == "" for v in values):
            raise FelError(f"--grid {item!r} has an empty value; write e.g. --grid joints.elbow.kd=5,10")
        if key in grid:
            raise FelError(f"--grid {key} is given twice; put all its values in one --grid")
        grid[key] = values
    if not grid:
        raise FelError("a sweep needs at least one --grid KEY=V1,V2,...")
    return grid


def grid_texts(grid: Mapping[str, Any]) -> dict[str, list[str]]:
    """A grid of the Python API ({key: [values]}, values as text or Python values) as texts."""
    if not grid:
        raise FelError("a sweep needs a grid: {key: [value, ...]} with at least one key")
    texts: dict[str, list[str]] = {}
    for key, values in grid.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise FelError(f"grid key {key}: give a non-empty list of values, got {values!r}")
        texts[str(key)] = [v if isinstance(v, str) else json.dumps(v) for v in values]
    return texts


def _parts(key: str) -> tuple[str, ...]:
    """A dotted key as --set reads it (empty parts dropped)."""
    return tuple(p for p in key.strip().split(".") if p)


def check_grid(grid: Mapping[str, Sequence[str]], overrides: Sequence[str] = ()) -> None:
    """Refuse (FelError) a grid whose points would not run the values sweep.csv reports: two grid keys of which one
    holds the other (``joints.elbow`` and ``joints.elbow.kd``: the later one overrides the earlier), a ``--set`` key
    inside a grid key (the grid value replaces it); and a grid of more than MAX_GRID_POINTS points, counted before
    any point is made."""
    keys = {key: _parts(key) for key in grid}
    for key, parts in keys.items():
        if not parts:
            raise FelError(f"--grid {key!r} has an empty key; write e.g. --grid joints.elbow.kd=5,10")
        for other, other_parts in keys.items():
            if other != key and other_parts[:len(parts)] == parts:
                raise FelError(f"--grid {key} and --grid {other} overlap: {key} holds {other}, so one would override "
                               f"the other and the points would not run the values sweep.csv reports; grid one of "
                               f"them, or grid {key} alone with the values of both")
    for item in overrides:
        set_parts = _parts(item.partition("=")[0])
        for key, parts in keys.items():
            if set_parts[:len(parts)] == parts:
                raise FelError(f"--set {item.partition('=')[0]} is inside --grid {key}, whose values replace it at "
                               f"every point, so it would do nothing; drop the --set or put it into the grid's values")
    size = 1
    for values in grid.values():
        size *= len(values)
    if size > MAX_GRID_POINTS:
        raise FelError(f"the grid has {size:,} points ({' x '.join(str(len(v)) for v in grid.values())}), more than "
                       f"the {MAX_GRID_POINTS:,} a sweep runs (each point is validated before anything runs); split it "
                       f"into smaller sweeps")


def _short_keys(keys: list[str]) -> dict[str, str]:
    """Each key's shortest dotted suffix that no other key ends with (joints.elbow.kd -> kd, or elbow.kd)."""
    short = {}
    for key in keys:
        parts = key.split(".")
        for n in range(1, len(parts) + 1):
            suffix = ".".join(parts[-n:])
            if not any(other != key and (other == suffix or other.endswith("." + suffix)) for other in keys):
                break
        short[key] = suffix
    return short


def point_names(points: list[dict[str, str]]) -> list[str]:
    """Folder names like ``kd=5,rule=normalized``; characters other than letters, digits and ``.+-_=,`` become
    ``_``; an index is prefixed if two points would still share a name."""
    short = _short_keys(list(points[0])) if points else {}
    names = [",".join(f"{short[k]}={re.sub(r'[^A-Za-z0-9.+_-]', '_', v)}" for k, v in p.items()) for p in points]
    if len(set(names)) < len(names):
        width = len(str(len(names) - 1))
        names = [f"{i:0{width}d}-{name}" for i, name in enumerate(names)]
    return names
