"""SIGINT and SIGTERM during long work on the robot: both lead to the work's safe stop (the
harvest catches KeyboardInterrupt), and the exit code says which came (130, 143), as shells,
`timeout`, systemd and container runtimes expect."""

from __future__ import annotations

import signal
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)
WHY = {signal.SIGINT: "operator interrupt (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)"}


class Stopped(KeyboardInterrupt):
    def __init__(self, signum: int):
        super().__init__(WHY[signum])
        self.exit_code = 128 + signum


@contextmanager
def stop_on_signals(came: dict | None = None):
    """Yields a dict (`came`, or a new one) that holds `signum` once a signal came. The first
    signal raises Stopped in the main thread; later ones are ignored, so that the safe stop
    runs to its end."""
    came = {} if came is None else came

    def handler(signum, frame):
        if "signum" in came:
            return
        came["signum"] = signum
        if not came.get("held"):
            raise Stopped(signum)

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield came
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextmanager
def held(came: dict):
    """Inside stop_on_signals(came): a signal that comes during this block is acted on at its
    end, so that files written together are not left half of them new."""
    came["held"] = True
    try:
        yield
    finally:
        came.pop("held")
    if "signum" in came:
        raise Stopped(came["signum"])
