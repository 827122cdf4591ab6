"""The grid of a sweep: ``--grid KEY=V1,V2,...`` options (or a Python mapping) as value texts, and the points'
folder names. Values stay text here; they are read as YAML when applied, like ``--set`` values (fel.config)."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from typing import Any

from fel.errors import FelError

__all__ = ["grid_texts", "parse_grid", "point_names", "split_values"]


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
