"""User-facing errors: bad input names its file, key path and line; the CLI prints them and exits 2."""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping


class InputError(Exception):
    """Bad user input (scenario file, path, FMU, option). Printed as one line, exit status 2, no traceback."""

    def __init__(self, message: str, file: str | None = None, key: str | None = None, line: int | None = None,
                 column: int | None = None):
        super().__init__(message)
        self.message, self.file, self.key, self.line, self.column = message, file, key, line, column

    def __str__(self) -> str:
        where = self.file or ""
        if self.line is not None:
            where += f":{self.line}" + (f":{self.column}" if self.column is not None else "")
        if self.key:
            where += f" [{self.key}]" if where else f"[{self.key}]"
        return f"{where}: {self.message}" if where else self.message


class SimulationError(RuntimeError):
    """A run failed while simulating (FMU error, block failure); the run ends as `error`, the suite goes on."""


SYNONYMS = {
    "speed": ("vx",), "velocity": ("vx",), "longitudinal": ("vx",), "forward": ("vx",),
    "lateral": ("vy", "ey"), "sideslip": ("vy",), "offset": ("ey",),
    "yaw": ("omega",), "yawrate": ("omega",), "turn": ("omega",), "heading": ("psi", "epsi"),
    "steer": ("delta",), "steering": ("delta",), "acceleration": ("a",), "accel": ("a",), "throttle": ("a",),
    "estimate": ("hat",), "estimated": ("hat",), "measured": ("meas",), "measurement": ("meas",),
}
"""Words people use for the bench's signals: a name written with them (`rmse_speed`, `yaw_error`) is matched
to the names and descriptions written with the signals (`rmse_vx`, `omega`)."""

_STOP_WORDS = frozenset({"a", "an", "the", "of", "at", "in", "on", "to", "from", "for", "by", "with", "per", "and",
                         "or", "is", "be", "its", "this", "that", "as"})


def _words(text: str) -> set[str]:
    """The words of a name or description, lower case: split at non-letters and camelCase ('vxRef' -> vx, ref)."""
    spaced = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", str(text))
    return {w for w in re.split(r"[^a-z0-9]+", spaced.lower()) if w and w not in _STOP_WORDS}


def _matches(word: str, words: set[str]) -> bool:
    """A word in `words`, or (3 letters or more) spelled nearly like one ('massx' ~ 'mass', 'rms' ~ 'rmse')."""
    if word in words:
        return True
    return len(word) >= 3 and any(len(w) >= 3 and difflib.SequenceMatcher(None, word, w).ratio() >= 0.8
                                  for w in words)


def closest(name: str, names: Iterable[str], meanings: Mapping[str, str] | None = None) -> str | None:
    """The name of `names` a misspelled or misworded `name` most likely means, or None.

    By meaning first: the candidate that shares the most words with `name` (its own words and, with
    `meanings`, those of its description; a word also matches through `SYNONYMS` and when nearly spelled the
    same), then the one whose name and description both have them, then the closest spelling (ignoring case);
    without a shared word, the closest spelling (difflib, ratio >= 0.6)."""
    names = sorted(map(str, names))
    wanted = [{w, *SYNONYMS.get(w, ())} for w in _words(name)]
    best: tuple[int, int, float] | None = None
    found = None
    for candidate in names:
        own, described = _words(candidate), _words((meanings or {}).get(candidate) or "")
        in_name = [any(_matches(w, own) for w in group) for group in wanted]
        in_text = [any(_matches(w, described) for w in group) for group in wanted]
        shared = sum(a or b for a, b in zip(in_name, in_text))
        spelling = difflib.SequenceMatcher(None, str(name).lower(), candidate.lower()).ratio()
        score = (shared, sum(in_name) + sum(in_text), spelling)
        if shared and (best is None or score > best):
            best, found = score, candidate
    if found is not None:
        return found
    close = difflib.get_close_matches(str(name), names, n=1, cutoff=0.6)  # YAML keys need not be strings: `?`
    return close[0] if close else None


def suggestion(name: str, names: Iterable[str], meanings: Mapping[str, str] | None = None,
               listed: str | None = None, more: str = "") -> str:
    """"; did you mean 'duration'?" for the name of `names` closest to a misspelled one (`closest`; with its
    description when `meanings` has one), else "; allowed: ..."; with `listed`, the names always follow under
    that word ("; did you mean 'm' (vehicle mass)? its parameters: m, I, ..."; `more`: where the rest are)."""
    names = sorted(map(str, names)) if listed is None else list(map(str, names))
    found = closest(name, names, meanings)
    out = ""
    if found is not None:
        meaning = (meanings or {}).get(found)
        out = f"; did you mean {found!r}" + (f" ({phrase(meaning)})" if meaning else "") + "?"
    if names and (found is None or listed is not None):
        out += f"{' ' if found else '; '}{listed or 'allowed'}: {listing(names, more)}"
    return out


LISTED = 20
"""A message lists at most this many valid names."""


def listing(names: Iterable[str], more: str = "") -> str:
    """'m, I, lf, ...' for a message: the names up to `LISTED`, then how many more (`more`: where they are)."""
    names = list(names)
    shown = ", ".join(names[:LISTED])
    return shown if len(names) <= LISTED else f"{shown}, ... ({len(names) - LISTED} more{more})"


def phrase(text: str) -> str:
    """A description as a phrase inside a sentence ('Vehicle mass' -> 'vehicle mass'; acronyms kept)."""
    text = " ".join(str(text).split())
    return text[0].lower() + text[1:] if len(text) > 1 and text[1].islower() else text
