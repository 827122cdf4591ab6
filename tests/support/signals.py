"""For tests that send Ctrl-C to a subprocess."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """``preexec_fn`` of a subprocess that a test interrupts: SIGINT at its default, so that Python raises
    KeyboardInterrupt in it. A shell's background job (a CI harness may run the tests as one) starts with SIGINT
    ignored, and a child inherits that: the interrupt would then do nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
