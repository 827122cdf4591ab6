"""Waiting in tests without sleeping to synchronize (issue 31): every wait here is on a condition or a line, bounded
by a timeout that fails the test loudly; none is a sleep that must be long enough. tests/test_test_waits.py keeps the
tests' sleeps and clock reads in this module.

- :func:`wait_until` polls a condition (a file's appearance, a process's children, a scheduler's state) until it
  holds; the poll interval is how often to look, the timeout how long before the test fails.
- :func:`read_until` reads a subprocess's output until a line holds a text (a ready line the program prints).
- :func:`promised_within` bounds a block's wall time where that bound is the product's promise (a refusal within its
  timeout), generously: never a speed measurement, which belongs in benchmarks/.
"""

from __future__ import annotations

import contextlib
import os
import select
import time
from collections.abc import Callable, Iterator
from typing import IO, TypeVar

T = TypeVar("T")


def wait_until(condition: Callable[[], T], timeout_s: float, what: str, interval_s: float = 0.02) -> T:
    """``condition()``'s first truthy value, polled every ``interval_s`` [s]; AssertionError naming ``what`` (the
    condition awaited) when it has not held within ``timeout_s`` [s]."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(interval_s)


def read_until(stream: IO, text: str, timeout_s: float, what: str | None = None) -> str:
    """Read ``stream`` (a subprocess's pipe, text or bytes, or a pty's master as an int fd) line by line until a line
    holds ``text``; returns everything read. AssertionError (with what was read) at end of stream or after
    ``timeout_s`` [s]."""
    fd = stream if isinstance(stream, int) else stream.fileno()
    deadline = time.monotonic() + timeout_s
    seen = b""
    while text.encode() not in seen:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what or repr(text)}; read: "
                                 f"{seen.decode(errors='replace')[-2000:]}")
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # a pty's master reads EIO once the child closed its side
            chunk = b""
        if not chunk:
            raise AssertionError(f"the stream ended before {what or repr(text)}; read: "
                                 f"{seen.decode(errors='replace')[-2000:]}")
        seen += chunk
    return seen.decode(errors="replace")


@contextlib.contextmanager
def promised_within(seconds: float, promise: str) -> Iterator[None]:
    """Fail when the block takes longer than ``seconds`` [s] of wall time: for a promise of the product that names
    a time (e.g. a refusal within its connection timeout), with the bound generous (several times the promise)."""
    start = time.monotonic()
    yield
    elapsed = time.monotonic() - start
    assert elapsed < seconds, f"{promise}: took {elapsed:.1f} s, more than {seconds:g} s"
