"""Identification: settings file, excitation data, a smaller model learned from scratch, reports."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from testbench.envelope import DU_MAX, STATE_NAMES, U_MAX, U_MIN, X_MAX, X_MIN
from testbench.errors import InputError
from testbench.atomic import write_json
from testbench.identify import Dataset, IdentifySettings, generate_dataset, identify
from testbench.identify.scoring import fit_arx, one_step_errors, open_loop_rmse
from testbench.identify.settings import default_settings_path
from testbench.plant.barc import BarcParameters, BarcPlant
from testbench.report.identification import write_identification_report

SMALL = IdentifySettings(trajectories=150, steps=300)
SMALL = replace(SMALL, anfis=replace(SMALL.anfis, epochs=15))


def test_settings_file_is_the_defaults():
    assert IdentifySettings.load(default_settings_path()) == IdentifySettings()
    assert IdentifySettings.from_mapping(IdentifySettings().to_mapping()) == IdentifySettings()


@pytest.mark.parametrize("text, match", [
    ("seed: 1\nbogus: 2\n", "bogus"),
    ("split: [0.5, 0.5, 0.5]\n", "split"),
    ("anfis: {mfs: 2, colour: red}\n", "colour"),
    ("anfis: {method: sgd}\n", "method"),
    ("- 1\n- 2\n", "mapping"),
])
def test_bad_settings_are_input_errors(tmp_path, text, match):
    path = tmp_path / "identify.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=match) as err:
        IdentifySettings.load(path)
    assert str(path) in str(err.value)


def test_excitation_respects_the_bounds_and_is_reproducible(tmp_path):
    s = IdentifySettings(trajectories=6, steps=300, split=(0.5, 0.25, 0.25))
    data = generate_dataset(s)
    assert data.states.shape == (6, 301, 3) and data.inputs.shape == (6, 300, 2)
    assert X_MIN[0] <= data.states[..., 0].min() and data.states[..., 0].max() <= X_MAX[0]
    assert np.all(data.inputs >= U_MIN - 1e-12) and np.all(data.inputs <= U_MAX + 1e-12)
    u0 = np.array([0.0, BarcParameters().mu * BarcParameters().g])  # the excitation starts from rest input
    du = np.diff(np.concatenate([np.broadcast_to(u0, (6, 1, 2)), data.inputs], axis=1), axis=1)
    assert np.all(np.abs(du) <= DU_MAX + 1e-12)
    assert np.abs(data.inputs[..., 0]).max() > 0.15 and np.ptp(data.inputs[..., 1]) > 3.0  # rich excitation
    noise = (data.measured - data.states).reshape(-1, 3)
    np.testing.assert_allclose(noise.std(axis=0), s.noise_std, rtol=0.15)
    parts = data.parts
    assert sorted(np.concatenate(list(parts.values())).tolist()) == list(range(6))
    assert [len(parts[k]) for k in ("train", "check", "test")] == [3, 2, 1]
    again = generate_dataset(s)
    np.testing.assert_array_equal(again.measured, data.measured)
    np.testing.assert_array_equal(again.inputs, data.inputs)
    other = generate_dataset(replace(s, seed=s.seed + 1))
    assert not np.allclose(other.inputs, data.inputs)
    data.save(tmp_path / "d.npz")
    back = Dataset.load(tmp_path / "d.npz")
    np.testing.assert_array_equal(back.measured, data.measured)
    assert back.meta == data.meta and {k: v.tolist() for k, v in back.parts.items()} == \
        {k: v.tolist() for k, v in data.parts.items()}
    zeta, x_next = data.pairs("train", measured=False)
    assert zeta.shape == (3 * 300, 5)
    np.testing.assert_array_equal(x_next[0], data.states[0, 1])


def test_fmu_data_equal_the_python_reference_plant():
    s = IdentifySettings(trajectories=3, steps=40)
    fmu = generate_dataset(s)
    ref = generate_dataset(s, plant=BarcPlant, plant_info={"kind": "python"})
    assert fmu.meta["plant"]["kind"] == "fmu" and len(fmu.meta["plant"]["sha256"]) == 64
    np.testing.assert_allclose(ref.states, fmu.states, rtol=0, atol=1e-12)


def test_smaller_model_learned_from_scratch_is_comparable(fresh_data, shipped_model, tmp_path):
    model, report = identify(SMALL)
    assert report["export_check"] < 1e-10
    assert report["dataset"]["samples"]["train"] == 90 * 300
    small = one_step_errors(model.predict, fresh_data)
    shipped = one_step_errors(shipped_model.predict, fresh_data)
    arx = fit_arx(fresh_data)
    ol_small = open_loop_rmse(model.predict, fresh_data, 30)
    ol_arx = open_loop_rmse(arx, fresh_data, 30)
    for s in STATE_NAMES:
        assert small[s] <= 2.0 * shipped[s], (s, small, shipped)
        assert 10.0 * ol_small[s] <= ol_arx[s], (s, ol_small, ol_arx)
    # the report: accuracy tables, coverage, MF curves, both file forms
    assert set(report["one_step_pct"]) == {"ts", "arx", "persistence"}
    assert len(report["coverage"]["per_rule"]["vx"]) == 32
    curves = report["membership"]["omega"]["delta"]
    assert len(curves["mf"]) == 2 and len(curves["mf"][0]) == len(curves["z"])
    html = write_identification_report(report, tmp_path / "id.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "omega" in html
    write_json(tmp_path / "id.json", report)
    assert json.loads((tmp_path / "id.json").read_text())["settings"]["seed"] == 1
    assert model.provenance["plant"]["kind"] == "fmu" and "accuracy" in model.provenance


def test_hybrid_and_lm_are_both_reported():
    s = IdentifySettings(trajectories=30, steps=200, compare_methods=True, compare_epochs=40)
    s = replace(s, anfis=replace(s.anfis, epochs=8))
    _, report = identify(s)
    methods = report["methods"]
    assert set(methods) == {"lm", "hybrid", "hybrid_over_lm"}
    assert all(methods["hybrid_over_lm"][k] < 3.0 for k in STATE_NAMES), methods
