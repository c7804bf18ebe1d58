"""Ctrl-C between two steps, never inside one (ROS-free).

Python raises ``KeyboardInterrupt`` wherever the main thread is when SIGINT arrives, and the
CLI maps SIGTERM and SIGHUP to it (``bento launch``). Inside an in-process step that can be
the middle of a bag record: the bag closed after it was unreadable (1 of 12 sessions given
Ctrl-C at a random moment here). :class:`BetweenSteps` holds those signals while a run steps
and hands each to its own handler where the run asks (:meth:`BetweenSteps.deliver`: between
steps), or once the block has ended (its bag closed).
"""
from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any, Callable

#: the signals a run holds (each only where Python handles it: SIG_DFL and SIG_IGN are kept)
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

Handler = Callable[[int, FrameType | None], Any]


class BetweenSteps:
    """A context manager: while it is open, SIGINT, SIGTERM and SIGHUP are noted, not acted
    on; :meth:`deliver` (or the end of the block) calls the handler each had before."""

    def __init__(self) -> None:
        self._previous: dict[int, Handler] = {}
        self.pending: list[int] = []

    def __enter__(self) -> BetweenSteps:
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                handler = signal.getsignal(sig)
                if callable(handler):  # default_int_handler, the CLI's mapping
                    self._previous[sig] = handler
                    signal.signal(sig, self._note)
        return self

    def _note(self, signum: int, frame: FrameType | None) -> None:
        if signum not in self.pending:
            self.pending.append(signum)

    def deliver(self) -> None:
        """Act on the signals noted so far, as their own handlers would have (usually:
        ``KeyboardInterrupt`` raised here)."""
        while self.pending:
            sig = self.pending.pop(0)
            self._previous[sig](sig, None)

    def __exit__(self, exc_type, exc, tb) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        if exc_type is None:
            self.deliver()
        self.pending.clear()
