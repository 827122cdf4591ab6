"""The viewer's errors. They are :class:`fel.errors.FelError` subclasses: bad input, reported without a traceback."""

from __future__ import annotations

from fel.errors import FelError


class ViewerError(FelError):
    """A run folder, a selection or a server that cannot be shown. The message says what is wrong and the fix."""


class PortBusyError(ViewerError):
    """The web port asked for is taken by another process."""

    def __init__(self, port: int, host: str, detail: str = ""):
        self.port = port
        self.host = host
        said = f": {detail}" if detail else ""
        super().__init__(
            f"port {port} on {host} is busy (another meshcat server or program uses it){said}; "
            f"pick another with --port, or leave --port out to take the next free port from 7000"
        )
