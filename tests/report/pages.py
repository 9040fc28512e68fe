"""Test helper: a parsed report page (sections with their figures' JSON, tables as cells, text, start tags)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from html.parser import HTMLParser

import numpy as np


@dataclass
class Cell:
    text: str
    classes: set[str]


@dataclass
class Section:
    attrs: dict
    figures: list[dict] = field(default_factory=list)
    tables: list[list[list[Cell]]] = field(default_factory=list)
    """Per table its rows (header row first) of cells."""
    text: list[str] = field(default_factory=list)

    def plot(self, first_series: str, kind: str = "line") -> dict:
        """The one figure of this section whose first series is `first_series`."""
        (spec,) = [f for f in self.figures if f["kind"] == kind and f["series"][0]["name"] == first_series]
        return spec

    def titled(self, prefix: str) -> list[dict]:
        return [f for f in self.figures if f["_title"].startswith(prefix)]

    def table_with(self, header: str) -> list[list[Cell]]:
        """The one table whose first header cell is `header`."""
        (rows,) = [t for t in self.tables if t[0][0].text == header]
        return rows


class Page(HTMLParser):
    """Parses a report: `sections` by id (in page order), `text`, `tags` (every start tag with its attributes)."""

    def __init__(self, html: str) -> None:
        super().__init__(convert_charrefs=True)
        self.sections: dict[str, Section] = {}
        self.text: list[str] = []
        self.tags: list[tuple[str, dict]] = []
        self._section: Section | None = None
        self._json = False
        self._title = ""
        self._cell: Cell | None = None
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        a = {k: v or "" for k, v in attrs}
        self.tags.append((tag, a))
        if tag == "section":
            self._section = self.sections[a["id"]] = Section(a)
        elif tag == "figure":
            self._title = a.get("data-title", "")
        elif tag == "table" and self._section is not None:
            self._section.tables.append([])
        elif tag == "tr" and self._section is not None and self._section.tables:
            self._section.tables[-1].append([])
        elif tag in ("td", "th") and self._section is not None and self._section.tables:
            self._cell = Cell("", set(a.get("class", "").split()))
            self._section.tables[-1][-1].append(self._cell)
        self._json = tag == "script" and a.get("type") == "application/json"

    def handle_endtag(self, tag):
        self._json = False
        if tag in ("td", "th"):
            self._cell = None
        elif tag == "section":
            self._section = None

    def handle_data(self, data):
        if self._json:
            spec = json.loads(data)
            spec["_title"] = self._title
            self._section.figures.append(spec)
            return
        self.text.append(data)
        if self._section is not None:
            self._section.text.append(data)
        if self._cell is not None:
            self._cell.text += data

    def with_attr(self, name: str) -> dict[str, Section]:
        """Sections that have attribute `name`, by its value (data-scenario, data-sweep, data-group)."""
        return {s.attrs[name]: s for s in self.sections.values() if name in s.attrs}


def values(series: dict) -> np.ndarray:
    """A plotted series' values as floats (null: NaN)."""
    return np.array([np.nan if v is None else v for v in series["values"]], dtype=float)


def positions(x) -> np.ndarray:
    """The x positions of a line plot's spec, as the page's runtime rebuilds them (axis() in report.js)."""
    if isinstance(x, list):
        return np.array(x, dtype=float)
    i = np.arange(0, x["n"], max(1, x["bucket"]))
    if x["bucket"] > 1:
        i = np.column_stack([i, np.minimum(i + x["bucket"], x["n"]) - 1]).ravel()
    return x["start"] + x["step"] * i
