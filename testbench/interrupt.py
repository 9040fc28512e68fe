"""Stopping a suite cleanly on Ctrl-C (SIGINT) or SIGTERM, whichever executor runs it.

The first signal stops dispatching at once: no new run starts, the runs in progress get `GRACE_S` seconds to
finish (those that do are kept like any other), then they are stopped. A second signal stops them at once.
`Stop` is the shared state: the suite installs the handlers (`handle_signals`), every executor reads
`requested` (dispatch no more) and `expired` (stop what is running) while it waits for results, and the
inline executor marks the run it executes in this process as `interruptible` (then the end of the grace or a
second signal raises `Stopped` inside that run).
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from typing import Callable, Iterator, TextIO

GRACE_S = 2.0
"""Seconds the runs in progress get to finish after the first interrupt."""


class Stopped(BaseException):
    """Raised inside a run executing in this process when it must stop now (not an `Exception`: the run's
    own error handling does not swallow it)."""


class Stop:
    """Whether the suite was asked to stop, since when, and whether the runs in progress must stop now."""

    def __init__(self, grace: float = GRACE_S) -> None:
        self.grace = grace
        self.requested_at: float | None = None
        self.hard = False
        self.signal_name = ""
        self._inline = False

    @property
    def requested(self) -> bool:
        """No new run may start."""
        return self.requested_at is not None

    @property
    def expired(self) -> bool:
        """The runs in progress must stop: the grace is over or a second signal came."""
        return self.hard or (self.requested_at is not None and time.monotonic() >= self.requested_at + self.grace)

    def request(self, name: str = "SIGINT") -> None:
        """First call: stop dispatching; later calls: stop the runs in progress now."""
        if self.requested_at is None:
            self.requested_at, self.signal_name = time.monotonic(), name
            if self._inline:  # the run in this process gets the grace, then stops
                signal.setitimer(signal.ITIMER_REAL, max(self.grace, 1e-3))
        else:
            self.hard = True
            if self._inline:
                raise Stopped

    @contextlib.contextmanager
    def interruptible(self) -> Iterator[None]:
        """Mark a run that executes in this process: the end of the grace or a second signal raises `Stopped`
        inside it (only in the main thread, where signals arrive)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.signal(signal.SIGALRM, self._alarm)
        self._inline = True
        try:
            yield
        finally:
            self._inline = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)

    def _alarm(self, signum: int, frame: object) -> None:
        if self._inline:
            raise Stopped


@contextlib.contextmanager
def handle_signals(stop: Stop, log: TextIO) -> Iterator[Stop]:
    """Turn SIGINT and SIGTERM into `stop.request` while the block runs (main thread only; elsewhere a no-op),
    saying at once on `log` what happens; the previous handlers come back afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: object) -> None:
        name = signal.Signals(signum).name
        first = not stop.requested
        say = _writer(log)
        if first:
            say(f"\n{name}: interrupting: no new runs start; runs in progress get up to {stop.grace:g} s to finish, "
                f"then stop (press Ctrl-C again to stop them now)\n")
        elif not stop.hard:
            say(f"\n{name} again: stopping the runs in progress now\n")
        stop.request(name)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


class Aborted(BaseException):
    """SIGINT or SIGTERM before the suite started (while its scenarios were validated): nothing ran and nothing
    was written. Not an `Exception`: no error handling on the way swallows it."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(f"interrupted ({signal_name}) while validating the scenarios: nothing ran and nothing was "
                         "written (no results folder, no history)")
        self.signal_name = signal_name


@contextlib.contextmanager
def abort_on_signals() -> Iterator[None]:
    """While the block runs (the suite is loaded and validated, no run has started and no result folder is
    made), SIGINT and SIGTERM raise `Aborted` at once (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Aborted(signal.Signals(signum).name)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _writer(log: TextIO) -> Callable[[str], None]:
    """Write from a signal handler: straight to the file descriptor when there is one (a buffered stream may
    be in the middle of a write in the interrupted code), else to the stream."""
    try:
        fd = log.fileno()
    except (AttributeError, OSError, ValueError):
        def write_stream(text: str) -> None:
            log.write(text)

        return write_stream

    def write(text: str) -> None:
        os.write(fd, text.encode())

    return write


def ignore_in_worker() -> None:
    """For worker processes: the suite's process decides what an interrupt does (a Ctrl-C in a terminal reaches
    the whole process group); SIGTERM keeps its default, so stopping a worker ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
