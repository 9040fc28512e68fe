"""What a suite says while it runs: one live progress line on a terminal (rich), plain per-run lines otherwise.

On a terminal (and not in CI, `$CI` unset): a single line with runs done / total, failed and errored so far,
elapsed time and ETA; runs that fail or error are printed above it as they finish. Piped or in CI: one line
per run, `[k/N] name (swept values): status (wall s)`, as a log reader expects.
"""
from __future__ import annotations

import os
from typing import Any, TextIO

from testbench.results import RunRecord, Status


def is_live(log: TextIO) -> bool:
    """A live line only for a person at a terminal: not in CI, not piped, not a dumb terminal."""
    try:
        tty = log.isatty()
    except (AttributeError, ValueError):
        return False
    return tty and not os.environ.get("CI") and os.environ.get("TERM", "") != "dumb"


def run_label(record: RunRecord) -> str:
    """A run's name with its swept values: `sweep--004 (mu=0.05 noise.scale=100 seed=1)`."""
    sweep = record.meta.get("sweep")
    label = sweep.get("label") if isinstance(sweep, dict) else None
    return f"{record.scenario} ({label})" if label else record.scenario


def run_line(done: int, total: int, result: RunRecord) -> str:
    line = f"[{done}/{total}] {run_label(result)}: {result.status} ({result.wall_time_s:.2f} s)"
    return line + (f": {result.error}" if result.error else "")


class Progress:
    """Plain progress: one line per event (the base of the live version)."""

    def __init__(self, log: TextIO) -> None:
        self.log = log
        self.total = self.done = self.failed = self.errors = 0

    def say(self, text: str) -> None:
        print(text, file=self.log, flush=True)

    def kept(self, record: RunRecord) -> None:
        self.say(f"[{record.scenario}] kept ({record.status}, same inputs)")

    def start(self, total: int, kept: int, text: str) -> None:
        self.total, self.done = total, kept
        self.say(text)

    def finished(self, result: RunRecord) -> None:
        self.done += 1
        self.failed += result.status == Status.FAILED
        self.errors += result.status == Status.ERROR
        self.show(result)

    def show(self, result: RunRecord) -> None:
        self.say(run_line(self.done, self.total, result))

    def close(self) -> None:
        pass


class LiveProgress(Progress):
    """One live line (rich) on a terminal; failed and errored runs are printed above it."""

    def __init__(self, log: TextIO) -> None:
        from rich.console import Console

        super().__init__(log)
        self.console = Console(file=log, force_terminal=True, highlight=False, soft_wrap=True)
        self._kept = 0
        self._bar: Any = None

    def say(self, text: str) -> None:
        self.console.print(text, markup=False)

    def kept(self, record: RunRecord) -> None:
        self._kept += 1

    def start(self, total: int, kept: int, text: str) -> None:
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        if self._kept:
            text += f" ({self._kept} kept from the earlier run: same inputs)"
        super().start(total, kept, text)
        self._bar = Bar(TextColumn("runs"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("· {task.fields[failed]} failed · {task.fields[errors]} error ·"),
                        TimeElapsedColumn(), TextColumn("elapsed · ETA"), TimeRemainingColumn(),
                        console=self.console, refresh_per_second=4)
        self._task = self._bar.add_task("runs", total=total, completed=kept, failed=0, errors=0)
        self._bar.start()

    def show(self, result: RunRecord) -> None:
        if self._bar is None:
            return
        self._bar.update(self._task, completed=self.done, failed=self.failed, errors=self.errors)
        if result.status != Status.PASSED:
            self._bar.console.print(run_line(self.done, self.total, result), markup=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def progress_for(log: TextIO) -> Progress:
    return LiveProgress(log) if is_live(log) else Progress(log)
