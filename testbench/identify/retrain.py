"""A retrain against the model it would replace (`testbench identify` onto an existing file, or `--against OLD`):
both models scored on the same held-out data, the better one kept.

Held-out data: the new run's test split, and an independent data set of the same plant from another excitation
(`held_out_settings`: another random stream of the same seed, slower steering with longer holds, longer speed
holds; the envelope, step, noise and run length unchanged, so the data scale to any car as the training's do).
Identification from logs has no plant to excite: its held-out recordings are the independent data.

Figures per data set and model: the one-step error per state (% of the std of the one-step change) and the
`horizon`-step open-loop RMSE with its gain over ARX (the ARX fit on the new run's training data, the same
baseline for both models); ARX and persistence alongside. The rule (`decide`): the model with the larger worst
state's open-loop gain over ARX on the independent data wins; gains within `TIE` of each other are a tie,
decided by the lower worst state's one-step error; errors within `TIE` too are a full tie, which keeps the new
model (it is not worse, and its provenance is the current one).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from testbench.envelope import STATE_NAMES
from testbench.errors import InputError
from testbench.identify.dataset import (
    Dataset,
    PlantFactory,
    generate_dataset,
    split_runs,
)
from testbench.identify.scoring import (
    Predictor,
    fit_arx,
    one_step_errors,
    open_loop_rmse,
    persistence,
)
from testbench.identify.settings import IdentifySettings
from testbench.model.tsmodel import TSModel
from testbench.provenance import file_digest
from testbench.vehicle import Vehicle, learned_for

HELD_OUT_STREAM = (7,)
"""The independent data's run k draws from the random stream (seed, k, 7): never a training run's (seed, k)."""
HELD_OUT_SLOWER = 0.5
"""The independent excitation's steering gain and steering rate ranges, as a fraction of the settings' ones."""
HELD_OUT_LONGER = 2.0
"""The independent excitation's steering (and dither) hold and speed hold ranges, as a multiple of the settings'."""
TIE = 0.02
"""Worst-state figures within this fraction of the larger one are a tie: gains (then the one-step error decides),
one-step errors (then the new model is kept)."""
RULE = ("the larger worst state's {horizon}-step open-loop gain over ARX (ARX fitted on the new run's training "
        "data) on the {data} wins; gains within {tie:g} % of each other tie, then the lower worst state's one-step "
        "error wins (within {tie:g} %: a tie, the new model is kept)")


def held_out_settings(settings: IdentifySettings) -> IdentifySettings:
    """The independent excitation of these settings (module docstring): as many runs as their test split (at
    least 3), steering gain and rate ranges times `HELD_OUT_SLOWER`, steering and speed hold ranges times
    `HELD_OUT_LONGER`. Drawn with `generate_dataset(..., stream=HELD_OUT_STREAM)`."""
    scaled = lambda span, f: (span[0] * f, span[1] * f)
    return replace(settings, trajectories=max(3, len(split_runs(settings)["test"])), steer_gain=scaled(settings.steer_gain, HELD_OUT_SLOWER),
                   steer_rate=scaled(settings.steer_rate, HELD_OUT_SLOWER),
                   steer_hold=scaled(settings.steer_hold, HELD_OUT_LONGER),
                   speed_hold=scaled(settings.speed_hold, HELD_OUT_LONGER))


def independent_dataset(settings: IdentifySettings, plant: PlantFactory | None = None,
                        plant_info: dict | None = None) -> Dataset:
    """The independent data set of the settings' plant: every run of `held_out_settings` in its test part."""
    held = held_out_settings(settings)
    data = generate_dataset(held, plant, plant_info, stream=HELD_OUT_STREAM)
    runs = np.arange(held.trajectories)
    data.parts = {"train": runs[:0], "check": runs[:0], "test": runs}
    data.meta["samples"] = {"train": 0, "check": 0, "test": int(held.trajectories * held.steps)}
    data.meta["excitation"] = {k: list(getattr(held, k)) for k in ("steer_gain", "steer_rate", "steer_hold",
                                                                    "speed_hold")}
    return data


def comparable(old: TSModel, where: str, step: float, vehicle: Vehicle) -> None:
    """Refuse (InputError, exit 2) a comparison that cannot be fair: the old model at another step, or learned
    for an envelope that neither covers nor is covered by the new one."""
    if not np.isclose(old.step, step, rtol=1e-9, atol=0.0):
        raise InputError(f"cannot compare: the old model is discrete at {old.step:g} s, the new one is learned at "
                         f"{step:g} s (one-step figures at different steps are not comparable); write the new "
                         "model to another --out, or give --against a model of the same step", file=where)
    before = learned_for(old)
    beyond, inside = before.uncovered(vehicle), vehicle.uncovered(before)
    if beyond and inside:
        text = lambda v, keys: ", ".join(f"{k} {getattr(v, k)}" for k in keys)
        raise InputError(f"cannot compare: the old model's envelope ({text(before, sorted({*beyond, *inside}))}) "
                         f"and the new one's ({text(vehicle, sorted({*beyond, *inside}))}) do not cover each other, so "
                         "no held-out data is inside both; write the new model to another --out, or give --against a "
                         "model learned for an envelope that covers or is covered by this one", file=where)


def _figures(predict: Predictor, data: Dataset, arx_rmse: dict[str, float], horizon: int) -> dict[str, Any]:
    rmse = open_loop_rmse(predict, data, horizon)
    return {"one_step_pct": one_step_errors(predict, data), "open_loop_rmse": rmse,
            "arx_over_ts": {s: arx_rmse[s] / max(rmse[s], 1e-300) for s in STATE_NAMES}}


def held_out_scores(old: TSModel, new: TSModel, arx: Predictor, data: Dataset, horizon: int) -> dict[str, Any]:
    """Both models' figures on the test part of `data` against the same ARX predictor, with ARX and persistence."""
    arx_rmse = open_loop_rmse(arx, data, horizon)
    return {"runs": len(data.parts["test"]), "samples": int(len(data.parts["test"]) * data.inputs.shape[1]),
            "old": _figures(old.predict, data, arx_rmse, horizon), "new": _figures(new.predict, data, arx_rmse, horizon),
            "arx": {"one_step_pct": one_step_errors(arx, data), "open_loop_rmse": arx_rmse},
            "persistence": {"one_step_pct": one_step_errors(persistence, data)}}


def decide(scores: dict[str, Any]) -> tuple[str, str]:
    """The model the rule keeps on these figures (`old` or `new`) and why, in words with the figures."""
    gain = {m: min(scores[m]["arx_over_ts"].values()) for m in ("old", "new")}
    error = {m: max(scores[m]["one_step_pct"].values()) for m in ("old", "new")}
    worst = {m: min(scores[m]["arx_over_ts"], key=scores[m]["arx_over_ts"].get) for m in ("old", "new")}
    gains = f"worst open-loop gain over ARX old {gain['old']:.3g} ({worst['old']}), new {gain['new']:.3g} ({worst['new']})"
    if abs(gain["old"] - gain["new"]) > TIE * max(gain.values()):
        return ("old" if gain["old"] > gain["new"] else "new"), gains
    errors = f"{gains}: a tie; worst one-step error old {error['old']:.3g} %, new {error['new']:.3g} %"
    if abs(error["old"] - error["new"]) > TIE * max(error.values()):
        return ("old" if error["old"] < error["new"] else "new"), errors
    return "new", f"{errors}: a tie too"


def compare_models(old: TSModel, against: Path, new: TSModel, data: Dataset, independent: Dataset | None,
                   horizon: int, keep_new: str | None = None) -> dict[str, Any]:
    """The retrain record (the report's and the new model's provenance `retrain`): what was compared, the figures
    on the new run's test split and on the independent data (None: the test split is the independent data, as for
    held-out recordings), the rule's verdict, the model kept and the reason given for keeping the new one."""
    arx = fit_arx(data)
    figures = {"test": held_out_scores(old, new, arx, data, horizon)}
    deciding = "test"
    if independent is not None:
        figures["independent"] = held_out_scores(old, new, arx, independent, horizon)
        deciding = "independent"
    verdict, why = decide(figures[deciding])
    described = "held-out recordings" if independent is None else "independent data"
    record: dict[str, Any] = {
        "against": {"file": against.name, "sha256": file_digest(against)},
        "rule": RULE.format(horizon=horizon, data=described, tie=100 * TIE), "decided_on": deciding,
        "horizon": horizon, "figures": figures, "verdict": verdict, "why": why,
        "kept": "new" if keep_new else verdict}
    if independent is not None:
        record["independent"] = {"stream": list(HELD_OUT_STREAM), "seed": independent.meta.get("seed"),
                                 "runs": figures["independent"]["runs"], **independent.meta["excitation"]}
    if keep_new:
        record["keep_new_reason"] = keep_new
    return record


def retrain_text(record: dict[str, Any], against: str) -> str:
    """The console table of a retrain record: one-step error % and 30-step gain over ARX per state, old and new,
    per data set, then the decision."""
    head = f"{'data':<12} {'model':<12}" + "".join(f"{s:>9}" for s in STATE_NAMES) + \
        "".join(f"{s + ' gain':>12}" for s in STATE_NAMES)
    lines = [f"retrain against {against}: one-step error % and {record['horizon']}-step open-loop gain over ARX",
             head]
    for part, scores in record["figures"].items():
        label = "test split" if part == "test" else "independent"
        for model in ("old", "new", "arx", "persistence"):
            row = scores[model]
            one = "".join(f"{row['one_step_pct'][s]:>9.3g}" for s in STATE_NAMES)
            gain = "".join(f"{row['arx_over_ts'][s]:>12.3g}" for s in STATE_NAMES) if "arx_over_ts" in row else ""
            lines.append(f"{label:<12} {model:<12}{one}{gain}")
            label = ""
    lines.append(f"rule: {record['rule']}")
    lines.append(f"verdict: the rule keeps the {record['verdict']} model ({record['why']})")
    return "\n".join(lines)


def decision_text(record: dict[str, Any], against: str) -> str:
    """The command's last word on a retrain: which model is where, and how to keep the other."""
    data = "held-out recordings" if record["decided_on"] == "test" else "independent data"
    if record["kept"] == "old":
        return (f"KEPT THE OLD MODEL {against}: it is better on the {data} ({record['why']}); the new model is "
                f"written to {record['written']} (keep it instead with --keep-new REASON)")
    if record["verdict"] == "old":
        return (f"kept the new model {record['written']} although the old one {against} is better on the {data} "
                f"({record['why']}): {record['keep_new_reason']}")
    return f"kept the new model {record['written']}: not worse than {against} on the {data} ({record['why']})"
