"""Reading typed values out of a YAML mapping, with the key path in every error (:class:`Reader`).

Numbers may be written as expressions of ``pi`` (``pi/2``, ``2*pi/3``): a small, safe evaluator reads them (numbers,
``pi``, ``+ - * / **``; no names, calls or attributes).
"""

from __future__ import annotations

import ast
import math
import operator
from typing import Any

from fel.errors import ConfigError, did_you_mean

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

    return walk(ast.parse(text.strip(), mode="eval"))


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
            if name not in allowed:
                path = f"{key}.{name}" if key else str(name)
                raise self.error(path, f"unknown key '{name}'{did_you_mean(str(name), allowed)}",
                                 f"allowed keys here: {', '.join(allowed)}")
        return value

    def number(self, mapping: dict, name: str, key: str, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False, allow_none: bool = False) -> float | None:
        path = f"{key}.{name}" if key else name
        if name not in mapping:
            if default is ...:
                raise self.error(path, "missing required key", f"add '{name}: <number>'")
            return default
        raw = mapping[name]
        if raw is None and allow_none:
            return None
        value = self._to_float(raw, path)
        if not math.isfinite(value):
            raise self.error(path, f"must be finite, got {raw!r}")
        if positive and value <= 0:
            raise self.error(path, f"must be > 0, got {raw!r}", "give a positive value")
        if nonnegative and value < 0:
            raise self.error(path, f"must be >= 0, got {raw!r}", "give a non-negative value")
        return value

    def _to_float(self, raw: Any, path: str) -> float:
        if isinstance(raw, bool):
            raise self.error(path, f"expected a number, got {raw!r}")
        if isinstance(raw, (int, float)):
            return float(raw)
        if isinstance(raw, str):
            try:
                return _eval_expression(raw)
            except (ValueError, SyntaxError, ZeroDivisionError, OverflowError):
                pass
        raise self.error(path, f"expected a number (or an expression of pi such as 'pi/2'), got {raw!r}")

    def integer(self, mapping: dict, name: str, key: str, default: Any = ..., *, minimum: int | None = None) -> int:
        path = f"{key}.{name}" if key else name
        if name not in mapping:
            if default is ...:
                raise self.error(path, "missing required key", f"add '{name}: <integer>'")
            return default
        raw = mapping[name]
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise self.error(path, f"expected an integer, got {raw!r}")
        if minimum is not None and raw < minimum:
            raise self.error(path, f"must be >= {minimum}, got {raw}", f"give an integer of at least {minimum}")
        return raw

    def choice(self, mapping: dict, name: str, key: str, options: tuple[str, ...], default: Any = ...) -> str:
        path = f"{key}.{name}" if key else name
        if name not in mapping:
            if default is ...:
                raise self.error(path, "missing required key", f"add '{name}: ' one of {', '.join(options)}")
            return default
        raw = mapping[name]
        if raw not in options:
            raise self.error(path, f"unknown value {raw!r}{did_you_mean(str(raw), options)}",
                             f"choose one of: {', '.join(options)}")
        return raw

    def string(self, mapping: dict, name: str, key: str, default: Any = ..., allow_none: bool = False) -> str | None:
        path = f"{key}.{name}" if key else name
        if name not in mapping:
            if default is ...:
                raise self.error(path, "missing required key", f"add '{name}: <text>'")
            return default
        raw = mapping[name]
        if raw is None and allow_none:
            return None
        if not isinstance(raw, str) or not raw:
            raise self.error(path, f"expected a non-empty string, got {raw!r}")
        return raw

    def boolean(self, mapping: dict, name: str, key: str, default: bool) -> bool:
        raw = mapping.get(name, default)
        if not isinstance(raw, bool):
            raise self.error(f"{key}.{name}", f"expected true or false, got {raw!r}")
        return raw

    def vector3(self, mapping: dict, name: str, key: str, default: tuple[float, float, float]) -> tuple:
        path = f"{key}.{name}"
        raw = mapping.get(name, default)
        if not isinstance(raw, (list, tuple)) or len(raw) != 3:
            raise self.error(path, f"expected a list of 3 numbers, got {raw!r}", f"write e.g. '{name}: [0, 1, 0]'")
        values = tuple(self._to_float(v, path) for v in raw)
        if math.hypot(*values) < 1e-9:
            raise self.error(path, f"must be a non-zero vector, got {raw!r}")
        return values


