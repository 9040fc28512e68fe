"""User-facing errors: bad input names its file, key path and line; the CLI prints them and exits 2."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


class InputError(Exception):
    """Bad user input (scenario file, path, FMU, option). Printed as one line, exit status 2, no traceback."""

    def __init__(self, message: str, file: str | None = None, key: str | None = None, line: int | None = None):
        super().__init__(message)
        self.message, self.file, self.key, self.line = message, file, key, line

    def __str__(self) -> str:
        where = self.file or ""
        if self.line is not None:
            where += f":{self.line}"
        if self.key:
            where += f" [{self.key}]" if where else f"[{self.key}]"
        return f"{where}: {self.message}" if where else self.message


class SimulationError(RuntimeError):
    """A run failed while simulating (FMU error, block failure); the run ends as `error`, the suite goes on."""


def suggestion(name: str, names: Iterable[str]) -> str:
    """"; did you mean 'duration'?" for the closest of `names` to a misspelled one, else "; allowed: ..."."""
    names = sorted(names)
    close = difflib.get_close_matches(str(name), names, n=1, cutoff=0.6)  # YAML keys need not be strings: `?`
    if close:
        return f"; did you mean {close[0]!r}?"
    return f"; allowed: {', '.join(names)}" if names else ""
