"""Errors that tell the user what is wrong, where, and how to fix it.

Every error raised for bad input is a :class:`FelError` subclass. The CLI prints its message (no traceback) and exits
with code 2. Library code raises; it never prints.
"""

from __future__ import annotations

import difflib
import operator
from collections.abc import Callable, Iterable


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

    def __reduce__(self):
        """Rebuilt from its four fields, so that an error raised in a worker process reaches the parent whole (the
        default pickling would call ``ConfigError(message)`` and fail)."""
        return (type(self), (self.source, self.key, self.problem, self.fix))


class RobotModelError(FelError):
    """A URDF cannot be loaded or does not fit what the experiment needs."""


class MeasurementError(FelError, ValueError):
    """A measured state handed to :meth:`fel.Controller.command` is refused: not finite, not of shape ``(nv,)``, not
    numbers, or a time stamp that does not advance. The controller's state is left exactly as it was."""


class ControllerError(FelError):
    """:class:`fel.Controller` used against its lifecycle: after ``close()``, from a second thread, a ``with`` block
    entered twice, or after a fault (a torque that came out non-finite)."""


class WalkerModelError(RobotModelError, ValueError):
    """A walker's model does not fit the pinned-stance walker: not planar, a missing foot frame, ``nq != nv``."""


def did_you_mean(name: str, options: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest option, or an empty string."""
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


MAX_SEED = 2 ** 32 - 1  # numpy's seeds: as run.seed


def count_argument(value: object, name: str) -> int | None:
    """``value`` of a count argument (``seeds``, ``cycles``, ``jobs``, ``batch``): None, or an integer >= 1 (not a
    bool); anything else is a :class:`FelError` worded as the command line's."""
    if value is None:
        return None
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise FelError(f"{name} must be a whole number of at least 1, got {value!r}")
    number = operator.index(value)  # an int or a numpy integer
    if number < 1:
        raise FelError(f"{name} must be at least 1, got {number}")
    return number


def seed_list(seeds: object, first: int, default: int, check: Callable[[int], None] | None = None) -> list[int]:
    """The seeds of a run: ``seeds`` as a count (from ``first`` on; None: ``default`` of them) or a list of seed
    integers in [0, 2^32); anything else is a :class:`FelError`. ``check(n)`` (e.g. the memory estimate) is called
    with the number of seeds before a list of them is made."""
    if seeds is None or isinstance(seeds, (bool, int)) or hasattr(seeds, "__index__"):
        n = count_argument(default if seeds is None else seeds, "seeds") or 1
        if first + n - 1 > MAX_SEED:
            raise FelError(f"seeds: {n} seeds from run.seed = {first} go past the largest seed {MAX_SEED}; "
                           "ask for fewer seeds or lower run.seed")
        if check is not None:
            check(n)
        return list(range(first, first + n))
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Iterable):
        raise FelError(f"seeds must be a number of seeds or a list of seed integers, got {seeds!r}")
    values = list(seeds)
    if not values:
        raise FelError("seeds is an empty list; give at least one seed, e.g. seeds=[0]")
    if check is not None:
        check(len(values))
    for seed in values:
        if isinstance(seed, bool) or not hasattr(seed, "__index__") or not 0 <= operator.index(seed) <= MAX_SEED:
            raise FelError(f"seeds: {seed!r} is not a seed: seeds are integers from 0 to {MAX_SEED}")
    return [int(s) for s in values]
