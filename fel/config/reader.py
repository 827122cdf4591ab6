"""Reading typed values out of a YAML mapping, with the key path in every error (:class:`Reader`).

Numbers may be written as expressions of ``pi`` (``pi/2``, ``2*pi/3``): a small, safe evaluator reads them (numbers,
``pi``, ``+ - * / **``; no names, calls or attributes).
"""

from __future__ import annotations

import ast
import copy
import math
import operator
from pathlib import Path
from typing import Any

import yaml

from fel.errors import ConfigError, did_you_mean

MAX_INTEGER = 2 ** 62  # beyond this no count makes sense, and the seeds stop fitting numpy's int64

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}


def _eval_expression(text: str) -> float:
    """Evaluate a small arithmetic expression of numbers and ``pi`` (no names, calls or attributes)."""

    def walk(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = walk(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](walk(node.left), walk(node.right))
        raise ValueError(text)

    value = walk(ast.parse(text.strip(), mode="eval"))
    if isinstance(value, complex):  # e.g. (-1)**0.5
        raise ValueError(text)
    return value


class Reader:
    """Reads typed values out of nested mappings, tracking the key path for error messages."""

    def __init__(self, source: str):
        self.source = source

    def error(self, key: str | None, problem: str, fix: str | None = None) -> ConfigError:
        return ConfigError(self.source, key, problem, fix)

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...]) -> dict:
        if value is None:
            value = {}
        if not isinstance(value, dict):
            raise self.error(key or None, f"expected a mapping, got {type(value).__name__} {value!r}",
                             f"write it as 'key: value' lines; allowed keys: {', '.join(allowed)}")
        for name in value:
            if isinstance(name, str) and not name.isprintable():
                raise self.error(f"{key}.{name!r}" if key else repr(name), f"the key {name!r} holds a control "
                                 "character (a NUL byte, a newline, ...)", "write it without control characters")
            if name not in allowed:
                path = f"{key}.{name}" if key else str(name)
                raise self.error(path, f"unknown key '{name}'{did_you_mean(str(name), allowed)}",
                                 f"allowed keys here: {', '.join(allowed)}")
        return value

    def _lookup(self, mapping: dict, name: str, key: str, default: Any, fix: str) -> tuple[str, Any, bool]:
        """``(path, value, given)``: the dotted key path, and the mapping's value (given) or the default; a missing
        key without a default (``...``) is an error with ``fix``."""
        path = f"{key}.{name}" if key else name
        if name in mapping:
            return path, mapping[name], True
        if default is ...:
            raise self.error(path, "missing required key", fix)
        return path, default, False

    def number(self, mapping: dict, name: str, key: str, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False, allow_none: bool = False) -> float | None:
        path, raw, given = self._lookup(mapping, name, key, default, f"add '{name}: <number>'")
        if not given:
            return raw
        if raw is None and allow_none:
            return None
        value = self.to_float(raw, path)
        if not math.isfinite(value):
            raise self.error(path, f"must be finite, got {raw!r}")
        if positive and value <= 0:
            raise self.error(path, f"must be > 0, got {raw!r}", "give a positive value")
        if nonnegative and value < 0:
            raise self.error(path, f"must be >= 0, got {raw!r}", "give a non-negative value")
        return value

    def to_float(self, raw: Any, path: str) -> float:
        """``raw`` (a number, or a string of arithmetic such as ``'pi / 2'``) as a float; anything else, or a bool,
        is an error at ``path``."""
        if isinstance(raw, bool):
            raise self.error(path, f"expected a number, got {raw!r}")
        if isinstance(raw, (int, float)):
            try:
                return float(raw)
            except OverflowError:
                raise self.error(path, f"{raw} is too large for a number") from None
        if isinstance(raw, str):
            try:
                return _eval_expression(raw)
            except (ValueError, SyntaxError, ZeroDivisionError, OverflowError, TypeError, MemoryError,
                    RecursionError):
                pass
        raise self.error(path, f"expected a number (or an expression of pi such as 'pi/2'), got {raw!r}")

    def integer(self, mapping: dict, name: str, key: str, default: Any = ..., *, minimum: int | None = None,
                maximum: int = MAX_INTEGER) -> int:
        path, raw, given = self._lookup(mapping, name, key, default, f"add '{name}: <integer>'")
        if not given:
            return raw
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise self.error(path, f"expected an integer, got {raw!r}")
        if minimum is not None and raw < minimum:
            raise self.error(path, f"must be >= {minimum}, got {raw}", f"give an integer of at least {minimum}")
        if raw > maximum:
            raise self.error(path, f"must be at most {maximum}, got {raw}", f"give an integer up to {maximum}")
        return raw

    def choice(self, mapping: dict, name: str, key: str, options: tuple[str, ...], default: Any = ...) -> str:
        path, raw, given = self._lookup(mapping, name, key, default, f"add '{name}: ' one of {', '.join(options)}")
        if not given:
            return raw
        if raw not in options:
            raise self.error(path, f"unknown value {raw!r}{did_you_mean(str(raw), options)}",
                             f"choose one of: {', '.join(options)}")
        return raw

    def string(self, mapping: dict, name: str, key: str, default: Any = ..., allow_none: bool = False) -> str | None:
        path, raw, given = self._lookup(mapping, name, key, default, f"add '{name}: <text>'")
        if not given:
            return raw
        if raw is None and allow_none:
            return None
        if not isinstance(raw, str) or not raw:
            raise self.error(path, f"expected a non-empty string, got {raw!r}")
        if not raw.isprintable():
            raise self.error(path, f"{raw!r} holds a control character (a NUL byte, a newline, ...)",
                             "write it without control characters")
        return raw

    def boolean(self, mapping: dict, name: str, key: str, default: bool) -> bool:
        raw = mapping.get(name, default)
        if not isinstance(raw, bool):
            raise self.error(f"{key}.{name}", f"expected true or false, got {raw!r}")
        return raw

    def vector3(self, mapping: dict, name: str, key: str, default: tuple[float, float, float],
                nonzero: bool = True) -> tuple:
        """Three finite numbers; ``nonzero``: a direction, refused when (near) zero (a point may be the origin)."""
        path = f"{key}.{name}"
        raw = mapping.get(name, default)
        if not isinstance(raw, (list, tuple)) or len(raw) != 3:
            raise self.error(path, f"expected a list of 3 numbers, got {raw!r}", f"write e.g. '{name}: [0, 1, 0]'")
        values = tuple(self.to_float(v, path) for v in raw)
        if not all(math.isfinite(v) for v in values):
            raise self.error(path, f"must be three finite numbers, got {raw!r}", f"write e.g. '{name}: [0, 0, 0.1]'")
        if nonzero and math.hypot(*values) < 1e-9:
            raise self.error(path, f"must be a non-zero vector, got {raw!r}")
        return values


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key written twice in one mapping (the second would silently win)."""

    def construct_mapping(self, node, deep=False):
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                line = seen.get(key)
            except TypeError:  # an unhashable key: the parser's own error follows
                continue
            if line is not None:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first at line {line}): the second would silently win",
                    key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep)


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file; a missing file or a syntax error becomes a :class:`ConfigError` with the line."""
    path = Path(path)
    if not path.is_file():
        problem = "is not a regular file (a folder or a device)" if path.exists() else "config file not found"
        raise ConfigError(str(path), None, problem, "check the path (e.g. configs/arm.yaml)")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), None, f"the config is not UTF-8 text (byte {exc.start} is "
                                           f"{exc.object[exc.start]:#x})", "save the YAML file as UTF-8") from None
    except OSError as exc:
        raise ConfigError(str(path), None, f"cannot read the config: {exc.strerror or exc}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(str(path), None, f"YAML syntax error{where}: {problem}",
                          "fix the YAML syntax (indentation, colons, brackets)") from None


def override_list(overrides: Any, source: str | None = None) -> list[str]:
    """``overrides`` as a list of ``KEY=VALUE`` strings; a single string or anything but a list of strings is a
    :class:`ConfigError` (a string would otherwise be read character by character)."""
    if overrides is None:
        return []
    if isinstance(overrides, (str, bytes)) or not isinstance(overrides, (list, tuple)):
        raise ConfigError(source, None, f"overrides must be a list of KEY=VALUE strings, got {overrides!r}",
                          f"write [{overrides!r}]" if isinstance(overrides, str) else "write e.g. ['run.cycles=50']")
    for item in overrides:
        if not isinstance(item, str):
            raise ConfigError(source, None, f"override {item!r} is not a KEY=VALUE string",
                              "write e.g. ['run.cycles=50']")
    return list(overrides)


def apply_overrides(data: Any, overrides: list[str], source: str) -> Any:
    """Apply ``KEY=VALUE`` overrides (dotted key path, YAML value) to a config mapping, returning a copy."""
    overrides = override_list(overrides, source)
    data = copy.deepcopy(data) if data is not None else {}
    if overrides and not isinstance(data, dict):
        raise ConfigError(source, None, f"the config's top level is a {type(data).__name__}, not a mapping, so "
                                        "--set has nothing to set", "write the config as 'key: value' lines")
    for item in overrides:
        if "=" not in item:
            raise ConfigError(source, None, f"override {item!r} is not KEY=VALUE", "write e.g. --set run.cycles=50")
        key, text = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(source, None, f"override {item!r} has an empty key", "write e.g. --set run.cycles=50")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            value = text
        node = data
        for depth, part in enumerate(parts[:-1]):
            child = node.get(part) if isinstance(node, dict) else None
            if child is None:
                child = {}
                node[part] = child
            if not isinstance(child, dict):
                raise ConfigError(source, ".".join(parts[: depth + 1]), f"cannot set {key}: this key holds "
                                                                       f"{child!r}, not a mapping")
            node = child
        node[parts[-1]] = value
    return data
