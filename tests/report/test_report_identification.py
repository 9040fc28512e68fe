"""The identification page (testbench.report.identification) for the dict of a real, tiny identification."""
from __future__ import annotations

import os

import numpy as np
import pytest
from pages import Page, positions, values

from testbench.report.html import format_number, slug
from testbench.report.identification import write_identification_report

STATES = ("vx", "vy", "omega")
VARIABLES = ("vx", "vy", "omega", "delta", "a")


@pytest.fixture(scope="module")
def page(identification) -> tuple[Page, dict, str]:
    path, report = identification
    html = path.read_text(encoding="utf-8")
    return Page(html), report, html


def _card(page: Page, title: str):
    section = page.sections[slug(title.lower())]
    assert "".join(section.text).startswith(title)
    return section


def _rows(table) -> dict[str, list]:
    return {r[0].text: r[1:] for r in table[1:]}


def test_membership_functions_one_plot_per_input_with_every_subsystem(page):
    parsed, report, _ = page
    figs = [f for s in parsed.sections.values() for f in s.figures if f["_title"].startswith("MFs on ")]
    assert [f["_title"] for f in figs] == [f"MFs on {v}" for v in VARIABLES]
    for spec, var in zip(figs, VARIABLES, strict=True):
        names = [s["name"] for s in spec["series"]]
        assert names == [f"{s} MF {i}" for s in STATES for i in (1, 2)]
        assert [s["dash"] for s in spec["series"]] == [False, True] * 3  # second MF dashed
        z = np.asarray(report["membership"]["vx"][var]["z"])  # the grid is the variable's range: shared
        assert positions(spec["x"]) == pytest.approx(z, rel=1e-6, abs=1e-9 * np.ptp(z))
        for s in spec["series"]:
            state, _, i = s["name"].split()
            want = np.asarray(report["membership"][state][var]["mf"][int(i) - 1])
            assert np.allclose(values(s), want, atol=1e-4 * np.ptp(want) + 1e-12)


def test_error_tables_with_the_best_model_highlighted(page):
    parsed, report, _ = page
    card = _card(parsed, "Accuracy on the test set")
    one_step, measured, open_loop, ratio = card.tables
    for table, key, models in ((one_step, "one_step_pct", ("ts", "arx", "persistence")),
                               (measured, "one_step_pct_measured", ("ts", "arx", "persistence")),
                               (open_loop, "open_loop_rmse", ("ts", "arx"))):
        rows = list(_rows(table).values())
        assert len(rows) == len(models)
        grid = np.array([[report[key][m][s] for s in STATES] for m in models])
        assert [[c.text for c in r] for r in rows] == [[format_number(v) for v in row] for row in grid]
        for j in range(3):
            assert [i for i, r in enumerate(rows) if "best" in r[j].classes] == [int(np.argmin(grid[:, j]))]
    assert [c.text for c in ratio[1][1:]] == [format_number(report["open_loop_rmse"]["arx_over_ts"][s])
                                             for s in STATES]


def test_model_card_spectral_radius_and_coverage_summary(page):
    parsed, report, _ = page
    card = _card(parsed, "Model")
    rows = _rows(card.tables[0])
    sr = report["spectral_radius"]
    (radius,) = [v for k, v in rows.items() if k.startswith("spectral radius")]
    assert radius[0].text == " / ".join(format_number(sr[k]) for k in ("min", "median", "max"))
    verdict = "stable at every test point" if sr["max"] < 1 else "outside the unit circle"
    assert verdict in "".join(card.text)
    for s in STATES:
        (least,) = [v for k, v in rows.items() if k.startswith(f"least covered rule of the {s} ")]
        assert least[0].text == format_number(report["coverage"]["min_fraction"][s])


def test_coverage_bars_per_rule(page):
    parsed, report, _ = page
    card = _card(parsed, "Data coverage of the rules")
    samples = report["coverage"]["samples"]
    assert len(card.figures) == 3
    for spec, state in zip(card.figures, STATES, strict=True):
        (bars,) = spec["series"]
        share = 100.0 * np.asarray(report["coverage"]["per_rule"][state]) / samples
        assert bars["style"] == "bars" and spec["bars"] is True
        assert np.allclose(values(bars), share, atol=1e-4 * np.ptp(share))
        assert positions(spec["x"]) == pytest.approx(np.arange(1, len(share) + 1))
        assert spec["bounds"] == {"uniform": pytest.approx(100.0 / len(share))}
        assert values(bars).sum() == pytest.approx(100.0, abs=0.05)  # normalized weights: every sample once


def test_training_curves_times_and_methods(page):
    parsed, report, _ = page
    card = _card(parsed, "Training")
    rows = _rows(card.table_with("sub-system"))
    for s in STATES:
        hist = report["training"][s]
        assert [c.text for c in rows[s]] == [hist["method"], str(hist["epochs"]), str(hist["best_epoch"]),
                                            format_number(report["timing"]["per_subsystem_s"][s])]
    for spec, s in zip(card.figures, STATES, strict=True):
        hist = report["training"][s]
        assert [x["name"] for x in spec["series"]] == ["train RMSE", "check RMSE"]
        assert np.allclose(values(spec["series"][1]), hist["check_rmse"], rtol=1e-3)
        assert spec["markers"] == {"best": hist["best_epoch"]}
    methods = _rows(_card(parsed, "Training methods").table_with("method"))
    assert set(methods) == {"lm", "hybrid"}
    assert [c.text for c in methods["hybrid"][:3]] == [format_number(report["methods"]["hybrid"]["one_step_pct"][s])
                                                       for s in STATES]


def test_text_is_escaped_and_missing_blocks_are_left_out(page, tmp_path):
    parsed, report, html = page
    assert report["dataset"]["plant"]["file"] == "barc.py <reference>"
    assert "barc.py <reference>" not in html and "barc.py &lt;reference&gt;" in html
    assert "barc.py <reference>" in "".join(parsed.text)
    partial = {k: report[k] for k in ("one_step_pct", "spectral_radius")}
    out = write_identification_report(partial, tmp_path / "id.html")
    titles = [" ".join(s.text).split()[0] for s in Page(out.read_text()).sections.values()]
    assert titles == ["Accuracy", "Model"]
    assert os.listdir(tmp_path) == ["id.html"]  # written atomically, no temp file left
    empty = Page(write_identification_report({}, tmp_path / "empty.html").read_text())
    assert empty.sections == {}
