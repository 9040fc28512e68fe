"""The identification report: one offline page for the dict that `testbench.model.identify.identify` returns.

Shows a retrain's comparison of the old and the new model on the same held-out data (when there is one), the TS
model's accuracy on the test set against the ARX and persistence baselines (one-step errors per
state, open-loop RMSE), the spectral radius of the blended A matrix, the learned membership functions (as in
the paper's figure: one plot per scheduling variable with the MFs of every sub-system), the data coverage of
each rule, the training curves and times, the method comparison when there is one, and the settings.
Blocks whose keys are missing are left out, so reports of older versions still render.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from testbench.atomic import write_text
from testbench.report.aggregate import KeyMetric, best_mask
from testbench.report.html import (
    Cell,
    Html,
    Line,
    badge,
    escape,
    format_number,
    line_plot,
    render_page,
    slug,
    table,
)

STATES = ("vx", "vy", "omega")
COLOURS = {"vx": "#0969da", "vy": "#cf222e", "omega": "#1a7f37"}
"""One colour per sub-system (the MF and coverage plots)."""
MODELS = (("ts", "TS model"), ("arx", "ARX (global affine)"), ("persistence", "persistence (x+ = x)"))
_LOWER = KeyMetric("error", "error")


def write_identification_report(report: Mapping[str, Any], path: Path) -> Path:
    """Write the page for an identification report to `path` (atomically) and return the path."""
    path = Path(path)
    blocks = [_retrain(report), _accuracy(report), _recordings(report), _model(report), _membership(report), _coverage(report),
              _envelope(report),
              _training(report), _methods(report), _settings(report)]
    body = "\n".join(b for b in blocks if b)
    write_text(path, render_page("TS model identification", Html(body), subtitle=_subtitle(report)))
    return path


def _card(title: str, *parts: str, note: str = "") -> str:
    hint = f'<div class="meta">{escape(note)}</div>' if note else ""
    return (f'<section class="card" id="{escape(slug(title.lower()))}"><h2>{escape(title)}</h2>{hint}'
            + "\n".join(parts) + "</section>")


def _plots(plots: Sequence[Html]) -> str:
    return '<div class="plots">' + "".join(plots) + "</div>" if plots else ""


def _subtitle(report: Mapping[str, Any]) -> Html:
    data = report.get("dataset") or {}
    plant = data.get("plant") or {}
    samples = data.get("samples") or {}
    parts = [f"plant {plant.get('file') or plant.get('kind') or '?'}"]
    if "seed" in data:
        parts.append(f"seed {format_number(data['seed'])}")
    if "trajectories" in data:
        parts.append(f"{format_number(data['trajectories'])} runs × {format_number(data.get('steps'))} steps")
    if samples:
        parts.append("samples " + " / ".join(f"{k} {format_number(v)}" for k, v in samples.items()))
    total = (report.get("timing") or {}).get("total_s")
    if total is not None:
        parts.append(f"{format_number(total)} s in total")
    return Html("".join(f"<span>{escape(p)}</span>" for p in parts))


def _per_state_table(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> Html:
    """Rows of per-state numbers; the lowest value per state column highlighted."""
    values = np.array([[float(v.get(s, np.nan)) for s in STATES] for _, v in rows]).reshape(len(rows), 3)
    best = np.column_stack([best_mask(values[:, j], _LOWER) for j in range(3)])
    body = [[label, *(Cell(values[i, j], "best" if best[i, j] else "") for j in range(3))]
            for i, (label, _) in enumerate(rows)]
    return table(["model", *STATES], body, table_class="compact")


def _accuracy(report: Mapping[str, Any]) -> str:
    parts = []
    one, meas = report.get("one_step_pct") or {}, report.get("one_step_pct_measured") or {}
    if one:
        parts += ["<h3>One-step error (% of the std of the one-step change, true states)</h3>",
                  _per_state_table([(label, one[k]) for k, label in MODELS if k in one])]
    if meas:
        parts += ["<h3>One-step error against the noisy data</h3>",
                  _per_state_table([(label, meas[k]) for k, label in MODELS if k in meas])]
    ol = report.get("open_loop_rmse") or {}
    if ol:
        horizon = format_number(ol.get("horizon"))
        parts += [f"<h3>{escape(horizon)}-step open-loop RMSE (true initial state and inputs)</h3>",
                  _per_state_table([(label, ol[k]) for k, label in MODELS if k in ol])]
        if "arx_over_ts" in ol:
            ratio = ol["arx_over_ts"]
            parts.append(table(["", *STATES], [["ARX RMSE / TS RMSE (> 1: TS better)",
                                                *(float(ratio.get(s, np.nan)) for s in STATES)]],
                               table_class="compact"))
    if not parts:
        return ""
    return _card("Accuracy on the test set", *parts, note="best value per column highlighted")


def _retrain(report: Mapping[str, Any]) -> str:
    """A retrain: the old and the new model on the same held-out data (one-step error, open-loop gain over ARX,
    the baselines), the rule, its verdict and the model kept."""
    record = report.get("retrain") or {}
    figures = record.get("figures") or {}
    if not figures:
        return ""
    kept, verdict = record.get("kept"), record.get("verdict")
    against = (record.get("against") or {}).get("file", "?")
    status = (badge("passed", f"kept the new model: not worse than {against}") if kept == verdict == "new" else
              badge("failed", f"kept the old model {against}; the new one is written to {record.get('written')}")
              if kept == "old" else
              badge("error", f"kept the new model although {against} scores better: "
                              f"{record.get('keep_new_reason', '')}"))
    parts = [f"<p>{status}</p>", f"<p>{escape(str(record.get('why', '')))}</p>",
             f"<p class=\"meta\">rule: {escape(str(record.get('rule', '')))}</p>"]
    horizon = format_number(record.get("horizon"))
    for part, scores in figures.items():
        title = ("the new run's test split" if part == "test" else "independent data (another excitation: "
                 + ", ".join(f"{k} {v}" for k, v in (record.get("independent") or {}).items()) + ")")
        labels = (("old", f"old ({against})"), ("new", "new"), ("arx", "ARX (the new run's training data)"),
                  ("persistence", "persistence (x+ = x)"))
        parts += [f"<h3>{escape(title)}: {format_number(scores.get('runs'))} runs</h3>",
                  "<h4>One-step error (% of the std of the one-step change)</h4>",
                  _per_state_table([(label, scores[k]["one_step_pct"]) for k, label in labels if k in scores]),
                  f"<h4>{escape(horizon)}-step open-loop gain over ARX (ARX RMSE / model RMSE, > 1: better)</h4>",
                  table(["model", *STATES], [[label, *(float(scores[k]["arx_over_ts"].get(s, np.nan)) for s in STATES)]
                                             for k, label in labels[:2] if k in scores], table_class="compact")]
    return _card("Retrain: old and new model on the same held-out data", *parts)


def _recordings(report: Mapping[str, Any]) -> str:
    """Learned from logs: each recording's part, streams, alignment and segments, the inputs' latency, how vy
    was obtained, and the warnings of what the data cannot support."""
    data = report.get("dataset") or {}
    logs = data.get("logs")
    if data.get("source") != "logs" or not logs:
        return ""
    rows = []
    for rec in logs:
        streams = rec.get("streams") or {}
        offsets = (rec.get("alignment") or {}).get("start_offset_s") or {}
        rates = ", ".join(f"{s} {format_number(v.get('rate_hz'))} Hz ±{format_number(v.get('jitter_s'))} s"
                          for s, v in streams.items())
        starts = ", ".join(f"{s} +{format_number(v)} s" for s, v in offsets.items())
        rows.append([rec.get("name"), rec.get("part"), rates, starts,
                     f"{rec.get('segment_steps')} of {rec.get('grid_steps')}", len(rec.get("segments") or []),
                     rec.get("windows")])
    parts = ["<h3>Recordings (held out whole)</h3>",
             table(["recording", "part", "signals: rate ± jitter", "start after the first file", "steps used",
                    "segments", "windows"], rows, table_class="compact")]
    align = data.get("time_alignment") or {}
    found = align.get("found") or {}
    delays = align.get("input_delay_s") or {}
    if delays:
        parts += ["<h3>Input latency (time alignment of the commands)</h3>",
                  table(["input", "delay [s]", "how", "residual at 0", "residual"],
                        [[s, d, "found" if s in found else "given", (found.get(s) or {}).get("residual_at_0", ""),
                          (found.get(s) or {}).get("residual", "")] for s, d in delays.items()],
                        table_class="compact")]
    vy = data.get("vy") or {}
    if vy:
        spread = (f" Posterior std of vy: median {format_number(vy['posterior_std_median'])} m/s, 95th "
                  f"percentile {format_number(vy['posterior_std_p95'])} m/s. {vy.get('trust', '')}"
                  if "posterior_std_median" in vy else "")
        parts.append(f"<p>vy: {escape(str(vy.get('method')) + spread)}</p>")
    warnings = data.get("warnings") or []
    if warnings:
        parts.append("<h3>Warnings</h3><ul>" + "".join(f"<li>{escape(w)}</li>" for w in warnings) + "</ul>")
    return _card("Data: recorded logs", *parts, note="the accuracy above is on the test recordings, against "
                 "their smoothed states")


def _model(report: Mapping[str, Any]) -> str:
    sr = report.get("spectral_radius") or {}
    rows: list[list[Any]] = []
    verdict = ""
    if sr:
        rows.append(["spectral radius of the blended A (min / median / max over the test points)",
                     " / ".join(format_number(sr.get(k)) for k in ("min", "median", "max"))])
        worst = float(sr.get("max", np.nan))
        verdict = (badge("passed", "blended A stable at every test point") if worst < 1 else
                   badge("error", "blended A has an eigenvalue outside the unit circle at some test points")
                   if worst >= 1 else "")
    if "export_check" in report:
        rows.append(["TS export vs the ANFIS models, max |difference|", float(report["export_check"])])
    cov = report.get("coverage") or {}
    for s, v in (cov.get("min_fraction") or {}).items():
        rows.append([f"least covered rule of the {s} sub-system (fraction of the training samples)", float(v)])
    if not rows:
        return ""
    return _card("Model", f"<p>{verdict}</p>" if verdict else "", table(["quantity", "value"], rows,
                                                                        table_class="compact"))


def _membership(report: Mapping[str, Any]) -> str:
    """One plot per scheduling variable: the MFs of every sub-system (colour) over the variable's range."""
    mfs = report.get("membership") or {}
    variables = list(dict.fromkeys(v for per_var in mfs.values() for v in per_var))
    plots = []
    for var in variables:
        grids = [np.asarray(mfs[s][var]["z"], dtype=float) for s in mfs if var in mfs[s]]
        z = np.unique(np.concatenate(grids))
        series: dict[str, Line] = {}
        for state, per_var in mfs.items():
            if var not in per_var:
                continue
            grid = np.asarray(per_var[var]["z"], dtype=float)
            for i, curve in enumerate(per_var[var]["mf"]):
                values = np.interp(z, grid, np.asarray(curve, dtype=float), left=np.nan, right=np.nan)
                series[f"{state} MF {i + 1}"] = Line(values, color=COLOURS.get(state), dash=i % 2 == 1)
        plots.append(line_plot(f"MFs on {var}", z, series, xlabel=var, ylabel="membership", height=180))
    if not plots:
        return ""
    return _card("Learned membership functions", _plots(plots),
                 note="one plot per scheduling variable; colour: sub-system, solid / dashed: its first / second MF")


def _coverage(report: Mapping[str, Any]) -> str:
    """Per sub-system the share of the training samples each rule carries (sum of its normalized weights)."""
    cov = report.get("coverage") or {}
    per_rule, samples = cov.get("per_rule") or {}, float(cov.get("samples") or 0)
    if not per_rule or samples <= 0:
        return ""
    plots = []
    for state, weights in per_rule.items():
        share = 100.0 * np.asarray(weights, dtype=float) / samples
        rules = np.arange(1, len(share) + 1)
        plots.append(line_plot(f"{state} sub-system: share of the training data per rule [%]", rules,
                               {"share": Line(share, color=COLOURS.get(state), style="bars")}, xlabel="rule",
                               ylabel="%", bounds={"uniform": 100.0 / len(share)}, height=180))
    return _card("Data coverage of the rules", _plots(plots),
                 note=f"{format_number(int(samples))} training samples; a rule far below the uniform share is "
                      "learned from little data")


def _envelope(report: Mapping[str, Any]) -> str:
    """The data's range per state and input against the vehicle envelope the model is learned for."""
    coverage = report.get("envelope_coverage") or {}
    if not coverage:
        return ""
    rows = [[name, c["min"], c["max"], c["low"], c["high"], c["covered_pct"]] for name, c in coverage.items()]
    vehicle = (report.get("dataset") or {}).get("vehicle")
    return _card("Envelope coverage", table(["signal", "data min", "data max", "envelope low", "envelope high",
                                             "envelope covered [%]"], rows, table_class="compact"),
                 note="the vehicle envelope of the settings" if vehicle else "BARC's envelope (the settings give "
                      "no vehicle)")


def _training(report: Mapping[str, Any]) -> str:
    training = report.get("training") or {}
    timing = report.get("timing") or {}
    per_sub = timing.get("per_subsystem_s") or {}
    rows, plots = [], []
    for state, hist in training.items():
        rows.append([state, str(hist.get("method", "")), hist.get("epochs"), hist.get("best_epoch"),
                     float(per_sub.get(state, hist.get("train_s", np.nan)))])
        curves = {label: np.asarray(hist.get(key) or [], dtype=float)
                  for key, label in (("train_rmse", "train RMSE"), ("check_rmse", "check RMSE"))}
        n = max(len(c) for c in curves.values())
        if n:
            best = hist.get("best_epoch")
            plots.append(line_plot(f"{state} sub-system: training ({hist.get('method', '')})", np.arange(n),
                                   {k: np.r_[c, np.full(n - len(c), np.nan)] for k, c in curves.items()},
                                   xlabel="epoch", ylabel="RMSE",
                                   markers={"best": float(best)} if best is not None else None, height=180))
    times = [[label, float(timing[k])] for k, label in (("data_s", "data generation"), ("train_s", "training"),
                                                          ("total_s", "total")) if k in timing]
    parts: list[str] = []
    if rows:
        parts.append(table(["sub-system", "method", "epochs", "best epoch", "train [s]"], rows, table_class="compact"))
    if times:
        parts.append(table(["wall time", "s"], times, table_class="compact"))
    parts.append(_plots(plots))
    return _card("Training", *parts) if rows or times else ""


def _methods(report: Mapping[str, Any]) -> str:
    methods = report.get("methods") or {}
    names = [k for k, v in methods.items() if isinstance(v, Mapping) and "one_step_pct" in v]
    if not names:
        return ""
    rows = []
    for k in names:
        m = methods[k]
        rows.append([k, *(float(m["one_step_pct"].get(s, np.nan)) for s in STATES),
                     *(float((m.get("open_loop_rmse") or {}).get(s, np.nan)) for s in STATES),
                     float(m.get("train_s", np.nan))])
    values = np.array([r[1:] for r in rows], dtype=float)
    best = np.column_stack([best_mask(values[:, j], _LOWER) for j in range(values.shape[1])])
    body = [[r[0], *(Cell(v, "best" if b else "") for v, b in zip(r[1:], best[i]))] for i, r in enumerate(rows)]
    headers = ["method", *(f"one-step {s} [%]" for s in STATES), *(f"open-loop {s}" for s in STATES), "train [s]"]
    parts = [table(headers, body, table_class="compact")]
    ratio = methods.get("hybrid_over_lm")
    if isinstance(ratio, Mapping):
        parts.append(table(["", *STATES], [["one-step error hybrid / lm", *(float(ratio.get(s, np.nan))
                                                                            for s in STATES)]], table_class="compact"))
    return _card("Training methods", *parts, note="best value per column highlighted")


def _flatten(value: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(value, Mapping):
        return [item for k, v in value.items() for item in _flatten(v, f"{prefix}{k}.")]
    return [(prefix[:-1], value)]


def _settings(report: Mapping[str, Any]) -> str:
    items = _flatten({k: report[k] for k in ("settings", "dataset") if isinstance(report.get(k), Mapping)})
    if not items:
        return ""
    cells = "".join(f"<div><span>{escape(k)}</span><span>{escape(v if isinstance(v, str) else format_number(v))}"
                    f"</span></div>" for k, v in items)
    return _card("Settings and data", f'<details><summary>{len(items)} values</summary><div class="kv">{cells}'
                                      "</div></details>")
