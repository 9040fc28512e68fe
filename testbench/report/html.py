"""Generic building blocks of the self-contained HTML reports: plots, tables, badges and the page.

Every function returns an HTML fragment as an `Html` string. Plots are `<figure class="tb-plot">` placeholders
that carry their (downsampled) data as JSON; the page's bundled runtime (`static/report.js`, on top of uPlot)
draws them lazily in the browser. Text from outside (scenario names, descriptions, error messages) is always
escaped; only `Html` values are inserted as they are. The page works offline: CSS and JS are inlined.
"""
from __future__ import annotations

import html
import json
import math
import re
from dataclasses import dataclass
from importlib.resources import files
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

MAX_POINTS = 1000
"""Default plotting budget per line plot: at most this many x positions (two per min/max bucket)."""

MAX_XY_POINTS = 1500
"""Default plotting budget per XY path (uniform decimation keeps the path shape)."""


Values = Sequence[float] | np.ndarray
"""The numbers of a plotted series: a sequence of floats or a numpy array."""


class Html(str):
    """A trusted HTML fragment: `escape` and the builders insert it unchanged (like markupsafe.Markup)."""

    __slots__ = ()


def escape(value: Any) -> Html:
    """HTML-escape any value for text and attribute positions; `Html` passes through as is."""
    if isinstance(value, Html):
        return value
    return Html(html.escape(value if isinstance(value, str) else format_number(value), quote=True))


NAME_PIECE = 16
"""The longest piece of a name between separators that `breakable` shows whole (its CSS class `cut` fits it)."""


def breakable(text: Any) -> Html:
    """A name (a scenario's, in a narrow table column) that wraps after '_', '-', '.' and '/' and never inside a
    word: a piece longer than `NAME_PIECE` characters is cut with '…' (the page keeps the whole text, and the
    full name is the tooltip), so one long word cannot widen its table beyond the page."""
    name = "" if text is None else str(text)
    pieces = re.split(r"(?<=[_\-./])", name)
    cut = any(len(p) > NAME_PIECE for p in pieces)
    inner = "<wbr>".join(f'<span class="cut">{escape(p)}</span>' if len(p) > NAME_PIECE else escape(p)
                         for p in pieces if p)
    return Html(f'<span class="name" title="{escape(name)}">{inner}</span>' if cut else inner)


def slug(text: str, length: int = 60) -> str:
    """A fragment of an element id from free text: letters, digits, '-' and '_' kept, the rest as '-'."""
    return "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in text)[:length]


def format_number(value: Any) -> str:
    """A compact human-readable form of a metric: 4 significant digits, '—' for missing/NaN, lists joined."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "—"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if v == 0.0:
            return "0"
        a = abs(v)
        if a < 1e-3 or a >= 1e6:
            return f"{v:.3g}"
        if a >= 1e4:
            return f"{v:.0f}"
        return f"{v:.4g}"
    if isinstance(value, (list, tuple, np.ndarray)):
        return ", ".join(format_number(v) for v in value) if len(value) else "—"
    return str(value)


# ---------------------------------------------------------------- JSON inside <script>

class _RawJSON(str):
    """Already-encoded JSON (a number array) that `script_json` inserts verbatim."""


def encode_array(values: Any, rel_resolution: float = 1e-4) -> _RawJSON:
    """A numeric array as a compact JSON list: NaN/inf become null (gaps), decimals fit the data's span.

    Values are rounded to `rel_resolution` times the span of the finite data (well below one pixel), which
    keeps the page several times smaller than full float precision.
    """
    a = np.asarray(values, dtype=float).ravel()
    ok = np.isfinite(a)
    if not ok.any():
        return _RawJSON("[" + ",".join(["null"] * a.size) + "]")
    fin = a[ok]
    span = float(fin.max() - fin.min()) or float(np.abs(fin).max()) or 1.0
    decimals = int(min(12, max(0, math.ceil(-math.log10(span * rel_resolution)))))
    rounded = np.where(ok, np.round(a, decimals), 0.0) + 0.0  # + 0.0: no "-0"
    if decimals == 0:  # Python ints: a value may not fit int64 (a run that diverged)
        out = list(map(str, map(int, rounded.tolist())))
    else:
        fmt = f"%.{decimals}f".__mod__
        out = [fmt(v).rstrip("0").rstrip(".") for v in rounded.tolist()]
    for i in np.flatnonzero(~ok).tolist():
        out[i] = "null"
    return _RawJSON("[" + ",".join(out) + "]")


def script_json(obj: Any) -> str:
    """JSON text that is safe inside `<script type="application/json">`: `<`, `>`, `&` become \\u escapes.

    Floats that are NaN or infinite become null; numpy arrays go through `encode_array`.
    """
    return _json(obj).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _json(obj: Any) -> str:
    if isinstance(obj, _RawJSON):
        return str(obj)
    if isinstance(obj, np.ndarray):
        return encode_array(obj)
    if isinstance(obj, Mapping):
        return "{" + ",".join(json.dumps(str(k)) + ":" + _json(v) for k, v in obj.items()) + "}"
    if isinstance(obj, (list, tuple)):
        return "[" + ",".join(_json(v) for v in obj) + "]"
    if isinstance(obj, (float, np.floating)):
        return json.dumps(float(obj)) if math.isfinite(obj) else "null"
    if isinstance(obj, np.integer):
        return str(int(obj))
    return json.dumps(obj)


# ---------------------------------------------------------------- downsampling

def downsample_minmax(
    x: Values, ys: np.ndarray, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """Reduce (x, ys) with ys of shape (n, S) to at most `max_points` rows keeping each bucket's min and max.

    The rows are cut into equal buckets; every bucket gives two rows at its first and last x, holding for each
    series its min and max in the order they occur. Spikes and extremes survive (unlike decimation); a bucket
    where a series is all NaN stays NaN (a gap), a shorter gap inside a bucket (below one pixel) closes.
    """
    x = np.asarray(x, dtype=float)
    ys = np.asarray(ys, dtype=float).reshape(len(x), -1)
    n, width = ys.shape
    k = _bucket(n, max_points)
    if k == 1:
        return x, ys
    buckets = -(-n // k)
    padded = np.concatenate([ys, np.full((buckets * k - n, width), np.nan)]).reshape(buckets, k, width)
    nan = np.isnan(padded)
    i_min = np.where(nan, np.inf, padded).argmin(axis=1)
    i_max = np.where(nan, -np.inf, padded).argmax(axis=1)
    b, s = np.arange(buckets)[:, None], np.arange(width)[None, :]
    first = padded[b, np.minimum(i_min, i_max), s]
    second = padded[b, np.maximum(i_min, i_max), s]
    starts = np.arange(buckets) * k
    ends = np.minimum(starts + k, n) - 1
    x_out = np.column_stack([x[starts], x[ends]]).ravel()
    y_out = np.stack([first, second], axis=1).reshape(2 * buckets, width)
    return x_out, y_out


def _bucket(n: int, max_points: int) -> int:
    """Rows per bucket of `downsample_minmax` (1: no downsampling)."""
    return 1 if n <= max_points else -(-n // max(1, max_points // 2))


def _axis(x: np.ndarray, max_points: int) -> Any:
    """The x positions `downsample_minmax` keeps, as a grid {start, step, n, bucket} when x is uniform.

    A uniform time axis (every trace) is then a few numbers instead of a long array, the same in every plot;
    the page's runtime rebuilds the positions. Otherwise the encoded array.
    """
    n = len(x)
    if n >= 3 and np.isfinite(x).all():
        step = (x[-1] - x[0]) / (n - 1)
        if step > 0 and np.abs(x - (x[0] + step * np.arange(n))).max() <= 1e-3 * step:  # CSV rounding passes
            return {"start": float(x[0]), "step": float(step), "n": n, "bucket": _bucket(n, max_points)}
    return encode_array(downsample_minmax(x, np.empty((n, 0)), max_points)[0], 1e-5)


def _decimate(n: int, max_points: int) -> np.ndarray:
    """Indices of a uniform decimation of n points to at most max_points, keeping the last point."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


# ---------------------------------------------------------------- plots

LINE_STYLES = ("line", "steps", "points", "bars")


@dataclass(frozen=True)
class Line:
    """One series of a `line_plot` with its style; a plain sequence gets the default style."""

    values: Values
    color: str | None = None
    """CSS colour (#rrggbb for bars, which are filled translucent); default: the next colour of the palette."""
    dash: bool | str = False
    """True: dashed (references, baselines); "dot": dotted (estimates, apart from the solid truth)."""
    style: str = "line"
    """"line"; "steps": a staircase held from each x to the next (sampled inputs); "points": markers only
    (one value per run of a sweep); "bars": bars from zero (counts per bin)."""
    idle: float | None = None
    """The value the legend shows while the cursor is off the plot (default: the series' last finite value;
    the plot's `idle_label` says which it is)."""

    def __post_init__(self) -> None:
        if self.style not in LINE_STYLES:
            raise ValueError(f"Line.style must be one of {LINE_STYLES}, got {self.style!r}")


def _figure(title: str, spec: Mapping[str, Any], min_height: int) -> Html:
    return Html(
        f'<figure class="tb-plot" data-title="{escape(title)}"><figcaption>{escape(title)}</figcaption>'
        f'<div class="tb-chart" style="min-height:{int(min_height)}px"></div>'
        f'<script type="application/json">{script_json(spec)}</script></figure>'
    )


def line_plot(
    title: str,
    x: Values,
    series: Mapping[str, Values | Line],
    *,
    xlabel: str = "",
    ylabel: str = "",
    bounds: Mapping[str, float] | None = None,
    height: int = 220,
    bands: Sequence[tuple[str, str]] = (),
    markers: Mapping[str, float] | None = None,
    spans: Sequence[tuple[float, float]] = (),
    group: str | None = None,
    max_points: int = MAX_POINTS,
    idle_label: str = "end",
) -> Html:
    """An interactive plot of named series over x: drag to zoom, double click to reset, click legend to toggle.

    bounds: horizontal dashed limit lines by label, e.g. {"max": 0.249, "min": -0.249}; the y range includes them.
    bands: pairs of series names whose gap is shaded (e.g. an estimate and the true value).
    markers: vertical lines by label at x positions (e.g. where a trace leaves its baseline's tolerance).
    spans: x intervals (start, end) shaded behind the data (e.g. the racing mode of a run).
    group: plots with the same group share the cursor and the x zoom (one scenario's time plots).
    NaN values make gaps; more than `max_points` rows are reduced by `downsample_minmax`; a uniform x (a time
    axis) is sent as a grid of four numbers. A plot with bars includes zero in its y range and half a bar
    beyond the first and last x.
    The legend shows each series' value at the cursor, and off the plot its `Line.idle` value (by default the
    last finite one) under the x label `idle_label`. An axis of integers (counts, run indices, flags; on y at
    least two distinct values) gets integer ticks only.
    """
    lines = {name: s if isinstance(s, Line) else Line(s) for name, s in series.items()}
    names = list(lines)
    ys = np.column_stack([np.asarray(lines[n].values, dtype=float) for n in names]) if names else np.empty((len(x), 0))
    idle = [lines[n].idle if lines[n].idle is not None else _last_finite(ys[:, i]) for i, n in enumerate(names)]
    integer = {"x": _integral(x, 1), "y": _integral(ys, 2)}
    _, ys = downsample_minmax(x, ys, max_points)
    spec = {
        "kind": "line",
        "height": int(height),
        "xlabel": xlabel,
        "ylabel": ylabel,
        "group": group,
        "x": _axis(np.asarray(x, dtype=float), max_points),
        "series": [
            {"name": n, "values": encode_array(ys[:, i]), "color": lines[n].color, "dash": lines[n].dash,
             "style": lines[n].style, "idle": idle[i]}
            for i, n in enumerate(names)
        ],
        "idle_label": idle_label,
        "integer": integer,
        "bounds": {k: float(v) for k, v in (bounds or {}).items()},
        "bands": [[names.index(a), names.index(b)] for a, b in bands],
        "markers": {k: float(v) for k, v in (markers or {}).items() if math.isfinite(v)},
        "spans": [[float(a), float(b)] for a, b in spans],
        "bars": any(line.style == "bars" for line in lines.values()),
    }
    return _figure(title, spec, height + 40)


def _last_finite(values: np.ndarray) -> float | None:
    """The last finite value of a series (None when it has none)."""
    fin = np.flatnonzero(np.isfinite(values))
    return float(values[fin[-1]]) if fin.size else None


def _integral(values: Any, distinct: int) -> bool:
    """Whether the finite values are integers, at least `distinct` different ones (an axis of counts or run
    numbers; a y axis of zeros alone keeps its fractional ticks, e.g. for its limit lines)."""
    a = np.asarray(values, dtype=float)
    fin = a[np.isfinite(a)]
    return bool(fin.size) and bool(np.all(fin == np.round(fin))) and np.unique(fin).size >= distinct


def xy_plot(
    title: str,
    x: Values,
    y: Values,
    color: Values | None = None,
    *,
    color_label: str = "",
    extra_paths: Mapping[str, tuple[Values, Values]] | None = None,
    points: Mapping[str, tuple[Values, Values, str]] | None = None,
    name: str = "path",
    xlabel: str = "X [m]",
    ylabel: str = "Y [m]",
    height: int = 360,
    equal_aspect: bool = True,
    max_points: int = MAX_XY_POINTS,
) -> Html:
    """An equal-aspect XY path, optionally coloured by a per-point value (colour bar), over extra grey paths.

    extra_paths (e.g. a track's centre line and borders) are drawn first, dashed when their name contains
    "centre" or "center" (or "path"); points (label -> (x, y, colour), e.g. cones) are drawn as dots on top.
    equal_aspect: one metre is as long along X as along Y (a true map); False stretches each axis to the plot
    (a long narrow course, its lateral detail visible). Drag a box to zoom, double click to reset, click the
    legend to toggle a path.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    idx = _decimate(len(x), max_points)
    main: dict[str, Any] = {"name": name, "x": encode_array(x[idx]), "y": encode_array(y[idx])}
    spec: dict[str, Any] = {"kind": "xy", "height": int(height), "xlabel": xlabel, "ylabel": ylabel, "color_label": "",
                            "equal": equal_aspect}
    if color is not None:
        c = np.asarray(color, dtype=float)
        fin = c[np.isfinite(c)]
        main["c"] = encode_array(c[idx])
        spec.update(color_label=color_label, cmin=float(fin.min()) if fin.size else 0.0,
                    cmax=float(fin.max()) if fin.size else 1.0)
    paths = []
    for label, (px, py) in (extra_paths or {}).items():
        px, py = np.asarray(px, dtype=float), np.asarray(py, dtype=float)
        j = _decimate(len(px), max_points)
        dashed = any(word in label.lower() for word in ("centre", "center", "path"))
        paths.append({"name": label, "x": encode_array(px[j]), "y": encode_array(py[j]), "color": "#8c959f",
                      "dash": dashed})
    dots = [{"name": label, "x": encode_array(np.asarray(px, dtype=float)),
             "y": encode_array(np.asarray(py, dtype=float)), "color": colour, "points": True}
            for label, (px, py, colour) in (points or {}).items()]
    spec["paths"] = paths + [main] + dots
    return _figure(title, spec, height + 24)


# ---------------------------------------------------------------- tables, badges, page

@dataclass(frozen=True)
class Cell:
    """A table cell with its own CSS class (e.g. "best": the best value of a column, highlighted)."""

    value: Any
    css: str = ""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def table(
    headers: Sequence[Any],
    rows: Iterable[Sequence[Any]],
    *,
    classes: Sequence[str | None] | None = None,
    table_class: str = "",
) -> Html:
    """An HTML table; every cell is escaped unless it is `Html`; numbers are formatted and right-aligned.

    classes: optional CSS class per column (applied to its header and cells); a `Cell` adds its own class.
    """
    def cls(i: int, value: Any = None) -> str:
        given = classes[i] if classes and i < len(classes) else None
        names = [given] if given else []
        if isinstance(value, Cell):
            if value.css:
                names.append(value.css)
            value = value.value
        if _is_number(value):
            names.append("num")
        return f' class="{escape(" ".join(names))}"' if names else ""

    def text(value: Any) -> Html:
        return escape(value.value if isinstance(value, Cell) else value)

    head = "".join(f"<th{cls(i)}>{escape(h)}</th>" for i, h in enumerate(headers))
    body = "".join(
        "<tr>" + "".join(f"<td{cls(i, v)}>{text(v)}</td>" for i, v in enumerate(row)) + "</tr>" for row in rows
    )
    return Html(f'<table class="tb {escape(table_class)}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>')


def badge(status: str, text: str | None = None) -> Html:
    """A coloured status pill: passed (green), failed (red), error (amber), anything else grey."""
    kind = status if status in ("passed", "failed", "error") else "unknown"
    return Html(f'<span class="badge {kind}">{escape(status if text is None else text)}</span>')


_ERROR_CAPTURE = (
    "window.__tbErrors=[];"
    "window.addEventListener('error',function(e){window.__tbErrors.push(String(e.message||e));});"
    "window.addEventListener('unhandledrejection',function(e){window.__tbErrors.push('unhandled: '+e.reason);});"
    "(function(c){console.error=function(){window.__tbErrors.push(Array.prototype.join.call(arguments,' '));"
    "c.apply(console,arguments);};})(console.error);"
)


def _static(name: str) -> str:
    return (files("testbench.report") / "static" / name).read_text(encoding="utf-8")


def render_page(title: str, body_html: str, *, subtitle: str = "") -> str:
    """A complete offline HTML document: sticky header (title, subtitle), body, inlined CSS and JS.

    body_html is inserted as is (build it from these helpers); title and subtitle are escaped unless `Html`.
    The uPlot licence text is kept in a comment next to the bundled library.
    """
    licence = _static("LICENSE").replace("--", "- -")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        f"<title>{escape(title)}</title>"
        f"<script>{_ERROR_CAPTURE}</script>"
        f"<style>{_static('uPlot.min.css')}\n{_static('report.css')}</style></head>\n<body>"
        f'<header class="tb-header"><div class="inner"><h1>{escape(title)}</h1>'
        f'<div class="subtitle">{escape(subtitle)}</div></div></header>\n'
        f"<main>\n{body_html}\n</main>\n"
        '<div id="selfcheck"></div>\n'
        f"<!-- uPlot (bundled) licence:\n{licence}\n-->\n"
        f"<script>{_static('uPlot.iife.min.js')}</script>\n<script>{_static('report.js')}</script>\n"
        "</body></html>\n"
    )


VIRIDIS = ((68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37))
"""The colour map of the report (the same stops as report.js): low values dark blue, high values yellow."""


def colormap(t: float) -> tuple[int, int, int]:
    """The VIRIDIS colour at t in [0, 1] (clipped), linearly between the stops."""
    t = min(1.0, max(0.0, t)) * (len(VIRIDIS) - 1)
    i = min(len(VIRIDIS) - 2, int(t))
    f = t - i
    a, b = VIRIDIS[i], VIRIDIS[i + 1]
    return tuple(round(a[k] + f * (b[k] - a[k])) for k in range(3))  # type: ignore[return-value]


HEAT_NARROW = 6
"""A heat map with more columns than this spans its card's width (not one cell of the plot grid)."""


def heat_map(title: str, row_label: str, col_label: str, rows: Sequence[Any], cols: Sequence[Any],
             values: np.ndarray, *, outside: np.ndarray | None = None, limit: str = "", unit: str = "") -> Html:
    """A table of values[i, j] for rows[i] x cols[j], each cell coloured by its value (VIRIDIS over the finite
    values); cells where `outside` is True (the pass limit is not met) are marked ✗ and their columns named
    under the map. NaN cells stay blank. A map of more than `HEAT_NARROW` columns takes the width of its card;
    one still wider scrolls sideways, and the page's runtime says how many failing columns are out of view."""
    values = np.asarray(values, dtype=float)
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    outside = np.zeros(values.shape, dtype=bool) if outside is None else np.asarray(outside, dtype=bool)

    def cell(v: float, bad: bool) -> str:
        if not math.isfinite(v):
            return '<td class="num"><span class="none">—</span></td>'
        r, g, b = colormap((v - lo) / (hi - lo) if hi > lo else 0.5)
        ink = "#000" if 0.299 * r + 0.587 * g + 0.114 * b > 140 else "#fff"
        mark = "✗ " if bad else ""
        return (f'<td class="num{" outside" if bad else ""}" style="background:rgb({r},{g},{b});color:{ink}">'
                f"{mark}{escape(format_number(v))}</td>")

    head = f"<tr><th>{escape(row_label)} \\ {escape(col_label)}</th>" + "".join(
        f'<th class="num">{escape(c)}</th>' for c in cols) + "</tr>"
    body = "".join(f"<tr><th>{escape(r)}</th>" + "".join(cell(values[i, j], outside[i, j]) for j in range(len(cols)))
                   + "</tr>" for i, r in enumerate(rows))
    lo_rgb, hi_rgb = colormap(0.0), colormap(1.0)
    failing = [escape(c) for j, c in enumerate(cols) if (outside[:, j] & np.isfinite(values[:, j])).any()]
    legend = (f'<span style="color:rgb{lo_rgb}">■</span> {escape(format_number(lo))} … '
              f'<span style="color:rgb{hi_rgb}">■</span> {escape(format_number(hi))} {escape(unit)}'
              + (f" · pass limit {escape(limit)} (✗: outside)" if limit else "")
              + (f" · ✗ in {escape(col_label)} = {', '.join(failing)}" if failing else ""))
    wide = " wide" if len(cols) > HEAT_NARROW else ""
    return Html(f'<figure class="tb-heat{wide}" data-title="{escape(title)}"><figcaption>{escape(title)}</figcaption>'
                f'<div class="scroll"><table class="tb compact heat"><thead>{head}</thead><tbody>{body}</tbody>'
                f'</table></div><div class="hint">{legend}</div></figure>')
