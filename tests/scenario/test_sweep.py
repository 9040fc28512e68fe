"""Sweeps: names, seeds and values of the expanded runs; bad sweeps are input errors before anything runs."""
from __future__ import annotations

import pytest
from scenarios_data import SWEEP

from testbench.scenario import expand, load_scenario


def runs():
    return expand(load_scenario(SWEEP))


def test_sweep_expansion_names_seeds_and_values():
    scs = runs()
    assert [s.name for s in scs] == [f"sweep--{p:03d}-{r:03d}" for p in range(4) for r in range(2)]
    assert len({s.seed for s in scs}) == 8
    assert [s.parameters["mu"] for s in scs] == [0.08] * 4 + [0.12] * 4
    assert scs[2].noise_std["vx"] == pytest.approx(1e-2) and scs[0].noise_std["vx"] == pytest.approx(1e-3)
    assert scs[3].sweep_point == {"base": "sweep", "index": 3, "repetition": 1,
                                  "point": {"plant.parameters.mu": 0.08, "noise.scale": 100.0}}
    # adding repetitions keeps the names, points and seeds of the existing runs
    more = {s.name: s for s in expand(load_scenario({**SWEEP, "sweep": {**SWEEP["sweep"], "seeds": 3}}))}
    for s in scs:
        assert more[s.name].seed == s.seed and more[s.name].sweep_point["point"] == s.sweep_point["point"]


def test_bad_sweep_key_is_an_input_error():
    from testbench.errors import InputError

    with pytest.raises(InputError, match="unknown key"):
        expand(load_scenario({**SWEEP, "sweep": {"grid": {"plant.paramters.mu": [1.0]}}}))


def test_bad_sweep_value_is_found_before_running(barc_fmu, tmp_path):
    import json as _json

    from testbench.errors import InputError
    from testbench.suite import load_suite

    path = tmp_path / "s.yaml"
    path.write_text(_json.dumps({**SWEEP, "sweep": {"grid": {"controller.kp_speed": [1.0, "abc"]}}}))
    with pytest.raises(InputError, match="kp_speed"):
        load_suite([path])
