"""What a block's `info` columns mean: the declarations the generic layers (metrics, report) loop over.

A block declares `info_columns: Mapping[str, InfoColumn]` (column name -> what it is). A flag column (`failure`:
the step fell back, e.g. a solver failure; `handover`: another law or estimate took over) holds 1.0 on the steps
it is raised: its steps are counted into the named `metric` and, when any step raised it, it is drawn in its
plot `group`. A `diagnostic` column is recorded in the trace; it is drawn only when it names a `group`.
The run records the declarations of its blocks in metrics.json (`columns`), so the report needs no list of
block types; a block that declares nothing keeps its `info` columns in the trace, uncounted and undrawn.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Iterable, Mapping

COLUMN_KINDS = ("failure", "handover", "diagnostic")
"""The kinds of info column, in the order their counts and plots come (failures first)."""
FLAG_KINDS = ("failure", "handover")
"""The kinds whose steps are counted into a metric."""
GROUPS = {
    "failure": "solver fallbacks (1: the step fell back)",
    "handover": "low-speed hand-over (1: below the model's envelope)",
}
"""The plot a flag is drawn in when it names none: one plot per kind."""


@dataclass(frozen=True)
class InfoColumn:
    """One `info` column of a block: its kind, meaning, the metric its steps are counted into (flags), its label
    and colour in the report's plot `group` (default: the kind's), and its unit."""

    kind: str
    meaning: str
    metric: str | None = None
    label: str = ""
    unit: str = ""
    group: str | None = None
    color: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in COLUMN_KINDS:
            raise ValueError(f"unknown info column kind {self.kind!r}, expected one of {', '.join(COLUMN_KINDS)}")
        if self.kind in FLAG_KINDS and not self.metric:
            raise ValueError(f"a {self.kind} column names the metric its steps are counted into")

    @property
    def plot(self) -> str | None:
        """The plot the column is drawn in (None: not drawn)."""
        return self.group or GROUPS.get(self.kind)

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if v is not None and v != ""}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> InfoColumn:
        """A declaration read from metrics.json (ValueError when it is not one)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def declared(blocks: Iterable[Any]) -> dict[str, InfoColumn]:
    """The info columns `blocks` declare (the first declaration of a name wins), flags first (by kind), then
    in the blocks' order."""
    found: dict[str, InfoColumn] = {}
    for block in blocks:
        for name, column in dict(getattr(block, "info_columns", None) or {}).items():
            found.setdefault(str(name), column)
    return dict(sorted(found.items(), key=lambda item: COLUMN_KINDS.index(item[1].kind)))


def columns_json(columns: Mapping[str, InfoColumn]) -> dict[str, dict[str, Any]]:
    """The `columns` entry of metrics.json."""
    return {name: column.to_json() for name, column in columns.items()}


def columns_from_json(data: Any) -> dict[str, InfoColumn] | None:
    """The declarations a metrics.json records (None: it records none, or not readably)."""
    if not isinstance(data, Mapping):
        return None
    try:
        return {str(name): InfoColumn.from_json(spec) for name, spec in data.items() if isinstance(spec, Mapping)}
    except (TypeError, ValueError):
        return None


def counted(columns: Mapping[str, InfoColumn]) -> dict[str, str]:
    """Flag column -> the metric its steps are counted into."""
    return {name: str(c.metric) for name, c in columns.items() if c.kind in FLAG_KINDS and c.metric}
