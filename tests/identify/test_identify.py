"""Identification: settings file, excitation data, a smaller model learned from scratch, reports."""
from __future__ import annotations

import json
import platform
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

SMALL = IdentifySettings(trajectories=150, steps=300, vertex_contraction=None)  # training alone (vertices: below)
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
    s = IdentifySettings(trajectories=30, steps=200, compare_methods=True, compare_epochs=40, vertex_contraction=None)
    s = replace(s, anfis=replace(s.anfis, epochs=8))
    _, report = identify(s)
    methods = report["methods"]
    assert set(methods) == {"lm", "hybrid", "hybrid_over_lm"}
    assert all(methods["hybrid_over_lm"][k] < 3.0 for k in STATE_NAMES), methods


SMALL_SETTINGS = """seed: 3
trajectories: 30
steps: 200
vertex_contraction: {vertex}
anfis: {{epochs: 8, consistency: {consistency}}}
"""
"""Identification settings small enough for a test, as a YAML file."""


def _identify_cli(tmp_path, name: str, consistency: float, env: dict[str, str] | None = None,
                  vertex: str = "0.999"):
    """`testbench identify` in a subprocess on the small settings: (exit status, model file bytes, stderr)."""
    import os
    import subprocess
    import sys

    settings = tmp_path / f"{name}.yaml"
    settings.write_text(SMALL_SETTINGS.format(vertex=vertex, consistency=consistency))
    out = tmp_path / f"{name}.json"
    proc = subprocess.run([sys.executable, "-m", "testbench", "identify", "--settings", str(settings), "--out",
                           str(out), "--report", str(tmp_path / f"{name}_report")],
                          env={**os.environ, **(env or {})}, capture_output=True, text=True, timeout=900)
    return proc.returncode, out.read_bytes(), proc.stderr


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory, barc_fmu):
    """Three runs of the whole pipeline (data, training, vertex constraint, terminal designs, checks): with the
    consistency term on one and on two BLAS/OpenMP threads, and without the term."""
    tmp = tmp_path_factory.mktemp("identify")
    return {"one": _identify_cli(tmp, "one", 1e-5, {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}),
            "two": _identify_cli(tmp, "two", 1e-5, {"OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2"}),
            "plain": _identify_cli(tmp, "plain", 0.0, vertex="null")}


def test_identification_is_byte_for_byte_reproducible(small_runs):
    """The same settings on the same FMU give the same model file, whatever the machine's thread counts (the
    pipeline pins BLAS and OpenMP to one thread), with no timestamp in it."""
    (status, first, _), (status2, second, _) = small_runs["one"], small_runs["two"]
    assert status == status2 == 0
    assert first == second
    doc = json.loads(first)
    assert "created" not in doc["provenance"] and doc["provenance"]["consistency"]["passed"]
    assert doc["provenance"]["vertices"]["vertex_contraction"] <= 0.999 + 1e-5
    assert set(doc["terminal"]["blend"]) == {"sampled", "vertices"} and set(doc["terminal"]["taylor"]) == {"sampled"}
    libraries = doc["provenance"]["libraries"]  # what the byte identity also needs: the same library versions
    assert libraries["numpy"] == np.__version__ and libraries["python"] == platform.python_version()
    assert any(pool["user_api"] == "blas" and pool["version"] != "None" for pool in libraries["threadpools"])


def test_the_library_versions_are_those_installed_and_loaded():
    """numpy, scipy and the others from the installed distributions; the BLAS libraries threadpoolctl finds
    (numpy's and scipy's own copies), without their paths or thread counts."""
    import scipy
    from threadpoolctl import threadpool_info

    from testbench.identify.learn import LIBRARIES, library_versions

    found = library_versions()
    assert found["numpy"] == np.__version__ and found["scipy"] == scipy.__version__
    assert set(found) == {"python", *LIBRARIES, "threadpools"}
    loaded = {(info["internal_api"], info["version"]) for info in threadpool_info()}
    assert {(pool["internal_api"], pool["version"]) for pool in found["threadpools"]} == loaded
    assert all("num_threads" not in pool and not pool["file"].startswith("/") for pool in found["threadpools"])
    assert found == library_versions()  # deterministic: a file holding it stays byte-identical


def test_the_python_api_gives_the_model_the_command_line_writes(small_runs, tmp_path):
    """`identify_model` is the whole workflow: its model carries the MPC's terminal ingredients (both LMI designs
    for the blended form, the sampled one for the Taylor form) and is, byte for byte, the file `testbench
    identify` writes for the same settings."""
    from testbench.identify import identify_model

    settings_file = tmp_path / "one.yaml"
    settings_file.write_text(SMALL_SETTINGS.format(vertex="0.999", consistency=1e-5))
    model, report = identify_model(IdentifySettings.load(settings_file))
    assert set(model.terminal["blend"]) == {"sampled", "vertices"} and set(model.terminal["taylor"]) == {"sampled"}
    assert report["terminal"] == {"blend": ["sampled", "vertices"], "taylor": ["sampled"]}
    assert report["terminal_missing"] == {} and report["timing"]["terminal_s"] > 0
    model.save(tmp_path / "api.json")
    assert (tmp_path / "api.json").read_bytes() == small_runs["one"][1]
    assert json.loads(small_runs["one"][1])["terminal"]["blend"]["vertices"]["P"]  # the CLI's file has them too


def test_consistency_check_fails_on_a_model_trained_without_the_term(small_runs):
    """Plain ANFIS (no consistency term): the model predicts as well, but its blended steering gain is not its own
    slope: `testbench identify` saves it, says so and exits 1; with the term the same run passes."""
    status, plain, err = small_runs["plain"]
    assert status == 1 and "consistency check failed" in err
    doc = json.loads(plain)
    check = doc["provenance"]["consistency"]
    assert not check["passed"]
    assert not 0.9 <= check["b_omega_delta_ratio"]["median"] <= 1.1 or check["relative_error_pct"] > 20.0
    good = json.loads(small_runs["one"][1])["provenance"]["consistency"]
    assert good["passed"] and 0.9 <= good["b_omega_delta_ratio"]["median"] <= 1.1
    assert good["relative_error_pct"] < 0.5 * check["relative_error_pct"]
    one_step = {k: json.loads(run[1])["provenance"]["accuracy"]["one_step_pct"]["ts"] for k, run in small_runs.items()}
    assert all(one_step["plain"][s] <= 1.5 * one_step["one"][s] for s in STATE_NAMES)  # it predicts as well


def test_consistency_figures_against_a_direct_computation(shipped_model, fresh_data):
    """The check's figures recomputed here from the model's own matrices and Jacobian on the same points."""
    from testbench.identify.scoring import consistency

    figures = consistency(shipped_model, fresh_data)
    zeta, _ = fresh_data.pairs("test", measured=False)
    zeta = zeta[:: max(1, len(zeta) // 4000)]
    a_mat, b_mat, _ = shipped_model.matrices(zeta)
    j_a, j_b = shipped_model.jacobian(zeta[:, :3], zeta[:, 3:])
    assert figures["b_omega_delta_ratio"]["median"] == pytest.approx(np.median(b_mat[:, 2, 0] / j_b[:, 2, 0]))
    diff = np.concatenate([a_mat - j_a, b_mat - j_b], axis=2)
    slope = np.concatenate([j_a - np.eye(3), j_b], axis=2)
    assert figures["relative_error_pct"] == pytest.approx(100 * np.linalg.norm(diff) / np.linalg.norm(slope))
    assert figures["passed"] and figures["points"] == len(zeta)


def test_hybrid_settings_file_is_valid_and_jangs_method():
    from testbench.resources import package_path

    hybrid = IdentifySettings.load(package_path("testbench.model.shipped", "identify_hybrid.yaml"))
    assert hybrid.anfis.method == "hybrid" and hybrid.anfis.consistency > 0
    assert replace(hybrid, anfis=replace(hybrid.anfis, method="lm", epochs=40)) == IdentifySettings()
