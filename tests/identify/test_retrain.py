"""A retrain (`testbench identify` onto an existing model, or `--against OLD`): both models scored on the same
held-out data (the new run's test split and an independent excitation), the better one kept, unfair comparisons
refused. Small settings, so the whole file runs in seconds."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from testbench.cli import main
from testbench.envelope import STATE_NAMES
from testbench.identify import IdentifySettings, generate_dataset, identify
from testbench.identify.retrain import (
    HELD_OUT_STREAM,
    TIE,
    compare_models,
    decide,
    held_out_settings,
    independent_dataset,
)
from testbench.vehicle import Vehicle

TINY = "seed: 3\ntrajectories: 30\nsteps: 200\nvertex_contraction: null\nanfis: {{epochs: 8, ridge: {ridge}}}\n"
"""Settings of a model good enough to beat ARX (ridge 1e-7) and of a poor one (a ridge that pulls every rule's
consequents onto the global ARX fit: the TS model then is hardly better than ARX)."""
GOOD, POOR = TINY.format(ridge=1e-7), TINY.format(ridge=1e4)


def _scores(gains: dict[str, dict[str, float]], errors: dict[str, dict[str, float]]) -> dict:
    return {m: {"arx_over_ts": dict(zip(STATE_NAMES, gains[m])), "one_step_pct": dict(zip(STATE_NAMES, errors[m]))}
            for m in ("old", "new")}


def test_the_rule_keeps_the_larger_worst_gain_and_breaks_ties_by_the_one_step_error():
    # the worst state decides, not the sum: new is far better on vy and omega, worse on vx
    assert decide(_scores({"old": (20, 100, 300), "new": (15, 900, 900)},
                          {"old": (1, 1, 1), "new": (1, 1, 1)}))[0] == "old"
    assert decide(_scores({"old": (20, 100, 300), "new": (25, 18, 900)},
                          {"old": (1, 1, 1), "new": (1, 1, 1)}))[0] == "old"  # new's worst is vy's 18
    assert decide(_scores({"old": (20, 100, 300), "new": (21, 100, 300)},
                          {"old": (1, 1, 1), "new": (9, 9, 9)}))[0] == "new"  # 5 % more gain: not a tie
    tie = 20 * (1 - TIE / 2)  # within the tie margin: the worst one-step error decides
    verdict, why = decide(_scores({"old": (20, 100, 300), "new": (tie, 100, 300)},
                                  {"old": (1, 2, 3), "new": (1, 2, 2.5)}))
    assert verdict == "new" and "tie" in why
    assert decide(_scores({"old": (tie, 100, 300), "new": (20, 100, 300)},
                          {"old": (1, 2, 2.5), "new": (1, 2, 3)}))[0] == "old"
    verdict, why = decide(_scores({"old": (20, 100, 300), "new": (tie, 100, 300)},
                                  {"old": (1, 2, 3), "new": (1, 2, 3 * (1 + TIE / 2))}))
    assert verdict == "new" and "a tie too" in why  # a full tie keeps the new model


def test_the_independent_data_are_another_excitation_of_the_same_plant():
    s = IdentifySettings(seed=3, trajectories=20, steps=150)
    held = held_out_settings(s)
    assert held.trajectories == 4  # the settings' test split: 20 - 12 - 4 runs
    assert held.steer_rate == (0.25, 0.5) and held.steer_gain == (0.025, 0.5)
    assert held.steer_hold == (0.2, 2.0) and held.speed_hold == (2.0, 8.0)
    assert (held.seed, held.steps, held.noise_std, held.vehicle, held.step) == \
        (s.seed, s.steps, s.noise_std, s.vehicle, s.step)
    train, other = generate_dataset(s), independent_dataset(s)
    assert other.parts["test"].tolist() == [0, 1, 2, 3] and len(other.parts["train"]) == 0
    assert other.meta["stream"] == list(HELD_OUT_STREAM)
    assert not np.allclose(other.inputs, train.inputs[:4])  # other random runs of the same seed
    np.testing.assert_array_equal(independent_dataset(s).inputs, other.inputs)  # reproducible
    rate = Vehicle().du_max(s.loop_step)[0]
    steer = lambda d: np.abs(np.diff(d.inputs[..., 0], axis=1))
    assert steer(train).max() > 0.6 * rate and steer(other).max() <= 0.5 * rate + 1e-12  # slower steering
    assert steer(other).mean() < 0.7 * steer(train).mean()
    # inside another envelope the independent data stay inside its limits and rates, as the training data do
    narrow = replace(s, vehicle={"speed": [0.5, 2.0], "steer": 0.2, "yaw_rate": 1.5})
    data = independent_dataset(narrow)
    assert np.abs(data.inputs[..., 0]).max() <= 0.2 + 1e-12 and data.inputs[..., 0].max() > 0.1
    assert steer(data).max() <= 0.5 * rate + 1e-12


@pytest.fixture(scope="module")
def models():
    """A good and a poor small model with their data and independent data (the poor one's settings)."""
    good = IdentifySettings.from_mapping({"seed": 3, "trajectories": 30, "steps": 200, "vertex_contraction": None,
                                          "anfis": {"epochs": 8}})
    poor = replace(good, anfis=replace(good.anfis, ridge=1e4))
    data = generate_dataset(poor)
    return identify(good)[0], identify(poor, dataset=data)[0], data, independent_dataset(poor)


def _open_loop(predict, x: np.ndarray, u: np.ndarray, horizon: int) -> np.ndarray:
    """RMSE per state of horizon-step simulations from every 5th step of every run, one window at a time."""
    sq, n = np.zeros(3), 0
    for run in range(len(x)):
        for start in range(0, x.shape[1] - horizon, 5):
            state = x[run, start]
            for i in range(horizon):
                state = predict(state, u[run, start + i])
                sq += (state - x[run, start + i + 1]) ** 2
                n += 1
    return np.sqrt(sq / n)


def test_the_figures_are_each_models_errors_on_the_same_data_against_one_arx(models, tmp_path):
    good, poor, data, independent = models
    against = tmp_path / "old.json"
    good.save(against)
    record = compare_models(good, against, poor, data, independent, 10)
    z, nxt = data.pairs("train")  # ARX on the new run's (noisy) training data, by hand
    theta = np.linalg.lstsq(np.hstack([z, np.ones((len(z), 1))]), nxt, rcond=None)[0]
    arx = lambda x, u: np.r_[x, u, 1.0] @ theta
    x, u = independent.states, independent.inputs
    arx_rmse = _open_loop(arx, x, u, 10)
    figures = record["figures"]["independent"]
    np.testing.assert_allclose([figures["arx"]["open_loop_rmse"][s] for s in STATE_NAMES], arx_rmse, rtol=1e-9)
    for name, model in (("old", good), ("new", poor)):
        ts = _open_loop(model.predict, x, u, 10)
        np.testing.assert_allclose([figures[name]["arx_over_ts"][s] for s in STATE_NAMES], arx_rmse / ts, rtol=1e-9)
        step = model.predict(x[:, :-1].reshape(-1, 3), u.reshape(-1, 2)) - x[:, 1:].reshape(-1, 3)
        change = np.std(np.diff(x, axis=1).reshape(-1, 3), axis=0)
        np.testing.assert_allclose([figures[name]["one_step_pct"][s] for s in STATE_NAMES],
                                   100 * np.sqrt(np.mean(step ** 2, axis=0)) / change, rtol=1e-9)
    assert figures["persistence"]["one_step_pct"]["vx"] == pytest.approx(100.0, abs=5.0)
    assert record["figures"]["test"]["runs"] == len(data.parts["test"]) and figures["runs"] == 6
    assert min(figures["old"]["arx_over_ts"].values()) > 2 * min(figures["new"]["arx_over_ts"].values())
    assert (record["verdict"], record["kept"], record["decided_on"]) == ("old", "old", "independent")
    kept = compare_models(good, against, poor, data, independent, 10, keep_new="the plant changed")
    assert (kept["verdict"], kept["kept"], kept["keep_new_reason"]) == ("old", "new", "the plant changed")
    # without independent data (recordings held out) the test split decides
    alone = compare_models(poor, against, good, data, None, 10)
    assert alone["decided_on"] == "test" and set(alone["figures"]) == {"test"} and alone["verdict"] == "new"


def _identify(tmp_path, settings: str, *extra: str, report: str = "report") -> int:
    (tmp_path / "s.yaml").write_text(settings)
    return main(["identify", "--settings", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "m.json"),
                 "--report", str(tmp_path / report), *extra])


@pytest.fixture(scope="module")
def good_file(tmp_path_factory) -> bytes:
    """The bytes of the model file a plain `testbench identify` of the good settings writes (nothing to compare
    with: no retrain record)."""
    tmp = tmp_path_factory.mktemp("good")
    assert _identify(tmp, GOOD) == 0
    assert "retrain" not in json.loads((tmp / "report/identification.json").read_text())
    first = (tmp / "m.json").read_bytes()
    assert "retrain" not in json.loads(first)["provenance"]
    return first


def test_identify_onto_a_better_model_keeps_it_and_writes_the_new_one_beside(tmp_path, capsys, good_file):
    (tmp_path / "m.json").write_bytes(good_file)
    assert _identify(tmp_path, POOR) == 0  # exit 0: nothing failed; the command says which model is where
    err = capsys.readouterr().err
    assert (tmp_path / "m.json").read_bytes() == good_file
    assert f"KEPT THE OLD MODEL {tmp_path / 'm.json'}" in err and "m.rejected.json" in err
    assert "independent" in err and "test split" in err  # the console table of both data sets
    rejected = json.loads((tmp_path / "m.rejected.json").read_text())["provenance"]["retrain"]
    assert (rejected["verdict"], rejected["kept"]) == ("old", "old")
    assert rejected["against"]["file"] == "m.json" and rejected["written"] == str(tmp_path / "m.rejected.json")
    report = json.loads((tmp_path / "report/identification.json").read_text())["retrain"]
    assert report["figures"] == rejected["figures"]
    html = (tmp_path / "report/identification.html").read_text()
    assert "Retrain: old and new model on the same held-out data" in html and "kept the old model" in html
    # told why: the new one replaces the old, the reason in its provenance
    assert _identify(tmp_path, POOR, "--keep-new", "a changed plant: the old model is of the old one") == 0
    assert "although the old one" in capsys.readouterr().err
    kept = json.loads((tmp_path / "m.json").read_text())["provenance"]["retrain"]
    assert (kept["verdict"], kept["kept"]) == ("old", "new")
    assert kept["keep_new_reason"] == "a changed plant: the old model is of the old one"
    # a better model replaces the poor one without being told
    assert _identify(tmp_path, GOOD) == 0
    doc = json.loads((tmp_path / "m.json").read_text())
    better = doc["provenance"].pop("retrain")
    assert (better["verdict"], better["kept"]) == ("new", "new")
    assert "kept the new model" in capsys.readouterr().err
    plain = json.loads(good_file)
    for made in (doc, plain):  # what this process has loaded by now (another BLAS, with cvxpy's solvers) aside
        made["provenance"].pop("libraries")
    assert doc == plain  # the retrain's model is the plain identification's, plus its record


def test_against_another_file_leaves_the_out_file_alone_when_the_old_is_better(tmp_path, capsys, good_file):
    (tmp_path / "old.json").write_bytes(good_file)
    assert _identify(tmp_path, POOR, "--against", str(tmp_path / "old.json")) == 0
    assert not (tmp_path / "m.json").exists() and (tmp_path / "m.rejected.json").is_file()
    assert "KEPT THE OLD MODEL" in capsys.readouterr().err


def _old_model(tmp_path, good_file: bytes, **changes) -> str:
    doc = json.loads(good_file)
    for key, value in changes.items():
        if key == "vehicle":
            doc["provenance"]["vehicle"] = value
        else:
            doc[key] = value
    (tmp_path / "old.json").write_text(json.dumps(doc))
    return str(tmp_path / "old.json")


@pytest.mark.parametrize("changes, message", [
    ({"step": 0.05}, "the old model is discrete at 0.05 s, the new one is learned at 0.0333333 s"),
    ({"vehicle": Vehicle(speed=(0.1, 5.0), yaw_rate=1.0).to_dict()}, "do not cover each other"),
])
def test_a_comparison_that_cannot_be_fair_is_refused_before_training(tmp_path, capsys, good_file, changes, message):
    old = _old_model(tmp_path, good_file, **changes)
    assert _identify(tmp_path, GOOD, "--against", old) == 2
    err = capsys.readouterr().err
    assert message in err and old in err and "Traceback" not in err
    assert not (tmp_path / "report").exists() and not (tmp_path / "m.json").exists()  # refused before training


def test_an_envelope_that_covers_the_other_one_is_compared(tmp_path, good_file):
    old = _old_model(tmp_path, good_file, vehicle=Vehicle(speed=(0.05, 3.0)).to_dict())  # wider on speed only
    assert _identify(tmp_path, POOR, "--against", old) == 0
    assert json.loads((tmp_path / "m.rejected.json").read_text())["provenance"]["retrain"]["kept"] == "old"


def test_keep_new_needs_a_model_to_compare_with_and_a_reason(tmp_path, capsys):
    assert _identify(tmp_path, GOOD, "--keep-new", "because") == 2
    assert "--keep-new needs a model to compare with" in capsys.readouterr().err
    assert _identify(tmp_path, GOOD, "--keep-new", " ") == 2
    assert "--keep-new needs a reason" in capsys.readouterr().err
    (tmp_path / "m.rejected.json").write_text("{}")
    assert _identify(tmp_path, GOOD, "--against", str(tmp_path / "m.rejected.json")) == 2
    assert "give another --out" in capsys.readouterr().err  # a rejected model would overwrite the old one
    assert not (tmp_path / "m.json").exists()
