"""How the command line meets its process environment: SIGTERM, and an output pipe that closes early.

``kill PID`` (SIGTERM) stops a run as Ctrl-C does (:func:`terminate_as_interrupt`): the run is abandoned, its
workers are taken down with it and nothing is left behind. A reader that stops reading (``fel run ... | head``)
costs only the rest of the printed lines (:func:`quiet_closed_pipe`): the run goes on, its folder is written, and no
traceback is printed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any, TextIO


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt in the main thread (as SIGINT does)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class _ClosablePipe:
    """A text stream that, once its reader has gone (BrokenPipeError), drops what is written to it."""

    def __init__(self, stream: TextIO):
        self._stream = stream
        self.closed_by_reader = False

    def write(self, text: str) -> int:
        if not self.closed_by_reader:
            try:
                self._stream.write(text)
            except BrokenPipeError:
                self._reader_gone()
        return len(text)

    def flush(self) -> None:
        if not self.closed_by_reader:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._reader_gone()

    def _reader_gone(self) -> None:
        self.closed_by_reader = True
        with contextlib.suppress(OSError, ValueError, AttributeError):
            devnull = os.open(os.devnull, os.O_WRONLY)  # the interpreter's own flush at exit must not fail either
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def quiet_closed_pipe() -> Iterator[None]:
    """Within the block, stdout and stderr that lose their reader swallow further output silently."""
    saved = sys.stdout, sys.stderr
    sys.stdout = _ClosablePipe(sys.stdout)
    sys.stderr = _ClosablePipe(sys.stderr)
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved
