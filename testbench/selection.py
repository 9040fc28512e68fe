"""Which runs of a suite to run: `-k EXPR` on their names and `--tag T` on their tags, as pytest selects tests.

`-k` takes a word (a case-insensitive substring of the run's name or of its sweep label, `mu=0.05 seed=1`) or an
expression of words with `and`, `or`, `not` and parentheses: `-k "racing and not ekf"`. `--tag` keeps the runs
that have any of the given tags.
"""
from __future__ import annotations

import re
from typing import Callable, Sequence

from testbench.errors import InputError
from testbench.scenario import Scenario

_TOKEN = re.compile(r"\s*(\(|\)|[^\s()]+)")
Match = Callable[[str], bool]


def keyword(expr: str) -> Match:
    """The -k expression as a predicate on a run's text (InputError naming the problem if it does not parse)."""
    tokens = [m.group(1) for m in _TOKEN.finditer(expr)]
    pos = 0

    def peek() -> str | None:
        return tokens[pos] if pos < len(tokens) else None

    def take() -> str:
        nonlocal pos
        if pos >= len(tokens):
            raise InputError(f"-k {expr!r}: the expression ends too early")
        pos += 1
        return tokens[pos - 1]

    def either() -> Match:  # either := both ("or" both)*
        parts = [both()]
        while peek() == "or":
            take()
            parts.append(both())
        return parts[0] if len(parts) == 1 else (lambda text: any(p(text) for p in parts))

    def both() -> Match:  # both := negated ("and" negated)*
        parts = [negated()]
        while peek() == "and":
            take()
            parts.append(negated())
        return parts[0] if len(parts) == 1 else (lambda text: all(p(text) for p in parts))

    def negated() -> Match:  # negated := "not" negated | "(" either ")" | word
        token = take()
        if token == "not":
            inner = negated()
            return lambda text: not inner(text)
        if token == "(":
            inner = either()
            if peek() != ")":
                raise InputError(f"-k {expr!r}: a '(' is not closed")
            take()
            return inner
        if token in (")", "and", "or"):
            raise InputError(f"-k {expr!r}: unexpected {token!r}")
        word = token.lower()
        return lambda text: word in text

    if not tokens:
        raise InputError("-k needs an expression (a name, or words with and / or / not)")
    match = either()
    if pos != len(tokens):
        raise InputError(f"-k {expr!r}: unexpected {tokens[pos]!r}")
    return lambda text: match(text.lower())


def run_text(sc: Scenario) -> str:
    """What -k matches: the run's name and its sweep label."""
    return " ".join([sc.name, str((sc.sweep_point or {}).get("label", ""))])


def select(scenarios: Sequence[Scenario], expr: str | None = None, tags: Sequence[str] = ()) -> list[Scenario]:
    """The runs that match `expr` (see `keyword`) and have any of `tags` (all runs when neither is given);
    InputError when nothing is left."""
    match = keyword(expr) if expr is not None else None
    chosen = [sc for sc in scenarios
              if (match is None or match(run_text(sc))) and (not tags or set(tags) & set(sc.tags))]
    if not chosen:
        what = " and ".join(filter(None, [f"-k {expr!r}" if expr is not None else "",
                                          f"--tag {' --tag '.join(tags)}" if tags else ""]))
        raise InputError(f"no runs match {what} (of {len(scenarios)} runs)")
    return chosen
