"""`testbench bench`'s per-kind FMU figure: every kind measured side by side, in the same units."""
from __future__ import annotations

from testbench.bench import FMU_KINDS, fmu_kinds_step_us


def test_fmu_kinds_are_measured_side_by_side() -> None:
    figures = fmu_kinds_step_us(steps=300, block=50)
    assert list(figures) == list(FMU_KINDS) == ["fmi2_cs", "fmi3_cs", "me_rk4", "me_cvode"]
    for entry in figures.values():
        assert entry["samples"] == 300 and 0 < entry["median"] <= entry["p99"]
        assert entry["ratio_to_fmi2_cs"] == entry["median"] / figures["fmi2_cs"]["median"]
    assert figures["fmi2_cs"]["ratio_to_fmi2_cs"] == 1.0
    # integrating 6 states with 10 RK4 sub-steps through ctypes costs far more than one compiled doStep
    assert figures["me_rk4"]["ratio_to_fmi2_cs"] > 3
