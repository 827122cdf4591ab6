"""Errors that tell the user what is wrong, where, and how to fix it.

Every error raised for bad input is a :class:`FelError` subclass. The CLI prints its message (no traceback) and exits
with code 2. Library code raises; it never prints.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class FelError(Exception):
    """Base class of the errors `fel` raises for bad input or a failed run."""


class ConfigError(FelError):
    """A configuration file is missing, malformed, or holds a wrong value.

    Attributes:
        source: The file the problem is in (config YAML or URDF), as given.
        key: Dotted key path inside the config (e.g. ``joints.elbow.kp``), or ``None``.
        problem: What is wrong, with the offending value.
        fix: What to do about it.
    """

    def __init__(self, source: str | None, key: str | None, problem: str, fix: str | None = None):
        self.source = source
        self.key = key
        self.problem = problem
        self.fix = fix
        where = str(source) if source else "config"
        if key:
            where += f": {key}"
        message = f"{where}: {problem}"
        if fix:
            message += f"\n  fix: {fix}"
        super().__init__(message)


class RobotModelError(FelError):
    """A URDF cannot be loaded or does not fit what the experiment needs."""


class WalkerModelError(RobotModelError, ValueError):
    """A walker's model does not fit the pinned-stance walker: not planar, a missing foot frame, ``nq != nv``."""


def did_you_mean(name: str, options: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest option, or an empty string."""
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""
