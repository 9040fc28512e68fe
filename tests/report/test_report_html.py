"""The generic building blocks of testbench.report.html: escaping, JSON in scripts, downsampling, gaps."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pages import positions

from testbench.report.html import (
    Cell,
    Html,
    Line,
    downsample_minmax,
    encode_array,
    escape,
    format_number,
    line_plot,
    render_page,
    script_json,
    table,
    xy_plot,
)

EVIL = "<script>alert(1)</script>"


def _strict_json(text: str):
    """json.loads that rejects NaN/Infinity tokens (browsers' JSON.parse does too)."""
    def reject(token: str):
        raise ValueError(f"non-standard JSON token {token}")
    return json.loads(text, parse_constant=reject)


def _payloads(fragment: str) -> list[dict]:
    return [_strict_json(p) for p in re.findall(r'<script type="application/json">(.*?)</script>', fragment, re.S)]


def test_escape_text_and_attributes_but_not_html():
    assert escape(EVIL) == "&lt;script&gt;alert(1)&lt;/script&gt;"
    assert escape('a"b\'c&') == "a&quot;b&#x27;c&amp;"
    assert escape(Html("<b>x</b>")) == "<b>x</b>"
    assert escape(float("nan")) == "—"


def test_table_escapes_every_cell_and_formats_numbers():
    out = table([EVIL, "value"], [[EVIL, 0.000012345], [Html("<i>ok</i>"), 3]], classes=[None, "v"])
    assert "<script>" not in out and out.count("&lt;script&gt;") == 2
    assert "<i>ok</i>" in out
    assert '<td class="v num">1.23e-05</td>' in out and '<td class="v num">3</td>' in out


@pytest.mark.parametrize("value, text", [
    (None, "—"), (float("nan"), "—"), (0.0, "0"), (12, "12"), (np.int64(7), "7"), (0.0416157, "0.04162"),
    (123456.0, "123456"), (2.5e-5, "2.5e-05"), (float("inf"), "∞"), ([7.5333, 7.4], "7.533, 7.4"), (True, "yes"),
])
def test_format_number(value, text):
    assert format_number(value) == text


def test_script_json_cannot_close_the_script_and_round_trips():
    obj = {"name": "</script><!-- & -->", "v": [1.5, float("nan"), float("inf")], "</script>": None}
    text = script_json(obj)
    assert "<" not in text and ">" not in text and "&" not in text
    assert _strict_json(text) == {"name": obj["name"], "v": [1.5, None, None], "</script>": None}


def test_encode_array_makes_gaps_and_keeps_resolution():
    assert encode_array([1.0, math.nan, math.inf, -math.inf, 2.0]) == "[1,null,null,null,2]"
    assert encode_array([math.nan, math.nan]) == "[null,null]"
    values = np.linspace(-0.12, 0.12, 101) + 1e-9
    decoded = np.array(_strict_json(encode_array(values)))
    assert np.max(np.abs(decoded - values)) <= 0.24 * 1e-4  # within 1e-4 of the span
    assert _strict_json(encode_array([-1e-9, 0.0, 5.0])) == [0, 0, 5]  # no "-0" artefacts
    # the last samples of a run that diverged: integers beyond int64, exactly
    assert encode_array([1e19, -2e19, math.nan]) == "[10000000000000000000,-20000000000000000000,null]"
    assert _strict_json(encode_array([1e300, 3.0])) == [int(1e300), 3]


def test_downsample_keeps_each_buckets_min_and_max():
    rng = np.random.default_rng(1)
    n = 3600
    x = np.arange(n) / 30
    y = np.column_stack([rng.standard_normal(n), np.sin(x)])
    y[1234, 0], y[2345, 0] = 50.0, -50.0  # single-sample spikes
    xs, ys = downsample_minmax(x, y, 1000)
    assert len(xs) <= 1000 and ys.shape == (len(xs), 2)
    assert np.all(np.diff(xs) >= 0)
    assert ys[:, 0].max() == 50.0 and ys[:, 0].min() == -50.0
    k = -(-n // 500)
    for b in range(n // k):  # every bucket's extremes are kept, in time order
        chunk = y[b * k:(b + 1) * k, 0]
        pair = ys[2 * b:2 * b + 2, 0]
        assert sorted(pair) == [chunk.min(), chunk.max()]
        assert list(pair) == list(chunk[sorted([chunk.argmin(), chunk.argmax()])])


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.integers(1, 3000), elements=st.floats(-1e3, 1e3) | st.just(math.nan)),
       st.integers(4, 800))
def test_downsample_preserves_extremes_and_gaps(y, budget):
    x = np.arange(len(y), dtype=float)
    xs, ys = downsample_minmax(x, y[:, None], budget)
    assert len(xs) <= max(budget, len(y)) and (len(y) <= budget or len(xs) <= budget)
    finite = y[np.isfinite(y)]
    if finite.size:
        assert np.nanmax(ys) == finite.max() and np.nanmin(ys) == finite.min()
    assert set(ys[np.isfinite(ys)].tolist()) <= set(finite.tolist())
    assert xs[0] == 0 and xs[-1] == len(y) - 1


def test_line_plot_gaps_bounds_and_downsampling():
    t = np.arange(3600) / 30
    v = np.sin(t)
    v[600:900] = np.nan  # 10 s without data
    out = line_plot("vx </script>", t, {"vx": v, "vx_ref": Line(np.cos(t), dash=True)},
                    bounds={"max": 2.7, "min": 0.1}, bands=[("vx", "vx_ref")], group="g")
    assert "vx &lt;/script&gt;" in out and out.count("</script>") == 1  # only the data script's own end tag
    (spec,) = _payloads(out)
    assert spec["bounds"] == {"max": 2.7, "min": 0.1} and spec["bands"] == [[0, 1]]
    x, vx = positions(spec["x"]), spec["series"][0]["values"]
    assert len(x) == len(vx) <= 1000
    np.testing.assert_allclose(x, downsample_minmax(t, v, 1000)[0], atol=1e-9)
    in_gap = (x > 20.5) & (x < 29.5)
    assert in_gap.any() and all(vx[i] is None for i in np.flatnonzero(in_gap))
    assert spec["series"][1]["dash"] is True and spec["series"][0]["name"] == "vx"


def test_non_uniform_x_is_sent_as_an_array():
    x = np.cumsum(np.r_[0.0, np.full(1999, 0.1)])
    x[1000:] += 5.0  # a jump: not a grid
    (spec,) = _payloads(line_plot("p", x, {"y": np.sin(x)}, max_points=500))
    assert isinstance(spec["x"], list) and len(spec["x"]) == len(spec["series"][0]["values"]) <= 500
    np.testing.assert_allclose(spec["x"], downsample_minmax(x, np.sin(x), 500)[0], atol=1e-3)


def test_xy_plot_colour_and_extra_paths():
    phi = np.linspace(0, 2 * np.pi, 5000)
    out = xy_plot("path", np.cos(phi), np.sin(phi), np.full(5000, 1.5), color_label="m/s",
                  extra_paths={"track centre": (np.cos(phi), np.sin(phi))}, max_points=500)
    (spec,) = _payloads(out)
    assert spec["kind"] == "xy" and spec["cmin"] == spec["cmax"] == 1.5
    centre, car = spec["paths"]
    assert centre["dash"] and len(car["x"]) == len(car["c"]) <= 500
    assert car["x"][-1] == 1 and abs(car["y"][-1]) < 1e-3  # the last point is kept


def test_render_page_is_self_contained():
    page = render_page(EVIL, Html("<p>body</p>"), subtitle=EVIL)
    assert EVIL not in page and page.count("&lt;script&gt;alert(1)&lt;/script&gt;") == 3  # title, h1, subtitle
    assert "uPlot" in page and "Leon Sorokin" in page  # library and its licence are inlined
    assert not re.search(r"""(src|href)=["']?(https?:|//|file:)""", page)
    scripts = re.findall(r"<script([^>]*)>(.*?)</script>", page, re.S)
    assert len(scripts) == 3 and all(attrs == "" for attrs, _ in scripts)  # capture, uPlot, runtime: no others


def test_line_styles_markers_spans_and_bars():
    x = np.arange(32.0)
    out = line_plot("coverage", x, {"share": Line(np.linspace(0, 5, 32), color="#0969da", style="bars"),
                                    "runs": Line(np.ones(32), style="points")},
                    markers={"best": 3.0, "never": math.nan}, spans=[(2.0, 4.5)])
    (spec,) = _payloads(out)
    assert [s["style"] for s in spec["series"]] == ["bars", "points"]
    assert spec["markers"] == {"best": 3.0} and spec["spans"] == [[2.0, 4.5]]  # a NaN marker is dropped
    assert spec["bars"] is True  # the runtime includes zero and pads half a bar
    (plain,) = _payloads(line_plot("p", x, {"y": x}))
    assert plain["bars"] is False and plain["markers"] == {} and plain["spans"] == []
    with pytest.raises(ValueError, match="style"):
        Line([1.0], style="stepped")


def test_table_cells_carry_their_class():
    out = table(["a", "b"], [[Cell(1.5, "best"), Cell(EVIL, 'x" onclick="y')], [Cell(None), 2]])
    assert '<td class="best num">1.5</td>' in out and "<td>—</td>" in out
    assert "onclick=&quot;y" in out and 'onclick="y' not in out and "&lt;script&gt;" in out
