"""Metrics and criteria against hand-computed values on a small synthetic trace."""
from __future__ import annotations

import numpy as np
import pytest

from testbench.metrics import check_criteria, compute_metrics
from testbench.trace import COLUMNS, Trace


def trace(**cols):
    n = len(next(iter(cols.values())))
    base = {k: np.full(n, np.nan) for k in COLUMNS}
    base["time"] = np.arange(n) / 30
    base.update({k: np.asarray(v, float) for k, v in cols.items()})
    return Trace(base)


def test_tracking_errors_and_window():
    tr = trace(vx=[1, 1, 1, 2], vx_ref=[0, 1, 1, 1], omega=[0, 0, 0, 0], omega_ref=[0, 0.3, 0.4, np.nan])
    m = compute_metrics(tr)
    assert m["rmse_vx"] == pytest.approx(np.sqrt(2 / 4))
    assert m["rmse_omega"] == pytest.approx(np.sqrt((0.09 + 0.16) / 3))  # NaN references do not count
    late = compute_metrics(tr, evaluate_from=1 / 30)
    assert late["rmse_vx"] == pytest.approx(np.sqrt(1 / 3))


def test_violations_count_steps():
    delta = [0.0, 0.05, 0.11, 0.249, 0.2491, 0.2]
    a = [0.0, 0.5, 1.0, 4.0, 4.0, 4.2]
    m = compute_metrics(trace(delta=delta, a=a))
    assert m["input_violations"] == 2  # 0.2491 rad, 4.2 m/s^2
    assert m["rate_violations"] == 2  # 0.05 -> 0.11 (0.06 rad), 0.11 -> 0.249 (0.139 rad)


def test_timing_estimates_and_failures():
    n = 200
    tr = trace(ctrl_time_s=np.linspace(1e-4, 2e-4, n), vy=np.zeros(n), vy_hat=np.full(n, 0.01))
    base = {k: tr[k] for k in tr.columns}
    base["mpc_failed"] = np.r_[np.ones(3), np.zeros(n - 3)]
    m = compute_metrics(Trace(base), wall_time_s=2.0, step=1 / 30,
                        flags={"mpc_failed": "mpc_failures", "mhe_failed": "mhe_failures"})
    assert m["ctrl_time_ms_median"] == pytest.approx(0.15)
    assert m["rmse_vy_hat"] == pytest.approx(0.01) and m["max_abs_vy_hat_error"] == pytest.approx(0.01)
    assert m["mpc_failures"] == 3 and "mhe_failures" not in m  # declared, but not in the trace
    assert "mpc_failures" not in compute_metrics(Trace(base))  # a flag nobody declares is not counted
    assert m["realtime_factor"] == pytest.approx(n / 30 / 2.0)
    assert np.isnan(m["est_time_ms_median"])


def test_criteria_checks():
    checks = check_criteria({"rmse_vx": 0.04, "rate_violations": 0, "rmse_omega": float("nan")},
                            {"rmse_vx": {"max": 0.05, "min": 0.045}, "rate_violations": {"max": 0},
                             "rmse_omega": {"max": 1.0}, "max_abs_ey": {"max": 0.4}})
    assert [(c.metric, c.op, c.passed) for c in checks] == [
        ("rmse_vx", "<=", True), ("rmse_vx", ">=", False), ("rate_violations", "<=", True),
        ("rmse_omega", "<=", False), ("max_abs_ey", "<=", False)]


def test_trace_csv_round_trip(tmp_path):
    tr = trace(vx=[1.0, 1.0 + 1e-15, np.nan], delta=[0.1, 0.2, 0.3])
    tr.to_csv(tmp_path / "t.csv")
    back = Trace.from_csv(tmp_path / "t.csv")
    assert back.columns == tr.columns
    for k in tr.columns:
        np.testing.assert_array_equal(back[k], tr[k])


def test_estimate_outside_the_envelope_counts_steps():
    tr = trace(vx_hat=[1.0, 2.8, 1.0, np.nan], vy_hat=[0.0, 0.0, -0.13, 0.0], omega_hat=[0.0, 0.0, 0.0, 0.0])
    assert compute_metrics(tr)["estimate_outside_envelope"] == 2


# ------------------------------------------------------------------------------------------- step responses

def _step_trace(response, t_step: float = 1.0, r0: float = 0.5, r1: float = 1.5, seconds: float = 8.0):
    """vx following `response` (the unit step response as a function of time since the step) from r0 to r1."""
    t = np.arange(round(seconds * 30)) / 30
    since = np.maximum(t - t_step, 0.0)
    vx = np.where(t < t_step, r0, r0 + (r1 - r0) * response(since))
    return trace(vx=vx, vx_ref=np.where(t < t_step - 1e-9, r0, r1))


def test_step_metrics_of_a_first_order_response_are_the_analytic_ones():
    """y = 1 - exp(-t/tau): rise time tau ln 9, settling time (2 %) tau ln 50, no overshoot; the steady-state
    error is the mean of exp(-t/tau) over the last 10 % of the rows, times the step."""
    tau = 0.4
    m = compute_metrics(_step_trace(lambda s: 1.0 - np.exp(-s / tau)))
    assert m["vx_steps"] == 1 and m["vx_overshoot_pct"] == 0.0
    assert m["vx_rise_time_s"] == pytest.approx(tau * np.log(9), abs=2e-3)  # linear interpolation between rows
    assert m["vx_settling_time_s"] == pytest.approx(tau * np.log(50), abs=2e-3)
    tail = (np.arange(240) / 30)[-21:] - 1.0  # the last 21 of the 210 rows after the step
    assert m["vx_steady_state_error"] == pytest.approx(np.mean(np.exp(-tail / tau)), rel=1e-9)
    assert "omega_steps" not in m  # no reference step in omega


def test_step_metrics_of_an_underdamped_second_order_response_are_the_analytic_ones():
    """zeta = 0.3, wn = 4 rad/s: overshoot 100 exp(-pi zeta / sqrt(1 - zeta^2)) = 37.2 %; rise and settling
    times from the continuous response (fine grid), the metrics from rows 1/30 s apart."""
    zeta, wn = 0.3, 4.0
    wd = wn * np.sqrt(1 - zeta**2)

    def y(s):
        return 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * s))

    fine = np.linspace(0.0, 7.0, 700001)
    yf = y(fine)
    rise = fine[np.argmax(yf >= 0.9)] - fine[np.argmax(yf >= 0.1)]
    settle = fine[np.flatnonzero(np.abs(yf - 1.0) > 0.02)[-1] + 1]
    m = compute_metrics(_step_trace(y, r0=1.0, r1=0.5))  # a downward step: the measures are of its size
    assert m["vx_overshoot_pct"] == pytest.approx(100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), abs=0.5)
    assert m["vx_rise_time_s"] == pytest.approx(rise, abs=5e-3)
    assert m["vx_settling_time_s"] == pytest.approx(settle, abs=5e-3)
    assert m["vx_steady_state_error"] < 0.5 * np.exp(-zeta * wn * 6.3) / np.sqrt(1 - zeta**2)  # the envelope


def test_steps_are_jumps_held_for_a_second_and_the_worst_one_counts():
    t = np.arange(300) / 30
    ref = np.select([t < 2, t < 5, t < 5.5, t < 6.0], [1.0, 2.0, 1.0, 1.5], 1.5 + 0.1 * (t - 6.0))  # ramp at the end
    vx = np.where(t < 2, 1.0, np.where(t < 5, 1.0 + 1.0 * (1 - np.exp(-(t - 2) / 0.2)), ref))
    from testbench.metrics import reference_steps

    assert reference_steps(t, ref) == [(60, 150)]  # 5 s -> 5.5 s and 5.5 s -> 6 s are too short, the ramp no step
    ramp_down = np.maximum(2.0 - 1.5 * np.maximum(t - 1.0, 0.0), 0.0)  # reaches 0 exactly on a row, then stays
    assert reference_steps(t, ramp_down) == [] and reference_steps(t, np.where(t < 1, 0.0, 2.0)) == [(30, 300)]
    m = compute_metrics(trace(vx=vx, vx_ref=ref))
    assert m["vx_steps"] == 1 and m["vx_rise_time_s"] == pytest.approx(0.2 * np.log(9), abs=2e-3)
    never = compute_metrics(trace(vx=np.where(t < 2, 1.0, 1.5), vx_ref=np.where(t < 2, 1.0, 2.0)))
    assert np.isnan(never["vx_rise_time_s"]) and np.isnan(never["vx_settling_time_s"])  # it never got there
    assert never["vx_steady_state_error"] == pytest.approx(0.5)


# ------------------------------------------------------------------------------------------------- windows

def test_windowed_criteria_have_their_own_keys_and_rows():
    from testbench.metrics import Window, parse_criteria

    crit = parse_criteria({"rmse_vx": [{"max": 0.1, "from": 5, "to": 20}, {"max": 0.2, "mode": "racing"}],
                           "rate_violations": {"max": 0}})
    assert [c.key for c in crit] == ["rmse_vx[5..20 s]", "rmse_vx[racing]", "rate_violations"]
    assert Window(start=2.0).label() == "2.. s" and Window(mode="cruise", end=3).label() == "cruise, ..3 s"
    tr = Trace({**{k: trace(vx=np.zeros(6))[k] for k in COLUMNS}, "mode": np.array([0, 0, 1, 1, 0, 1.0])})
    np.testing.assert_array_equal(Window(mode="racing").rows(tr, ("cruise", "racing")), [0, 0, 1, 1, 0, 1])
    np.testing.assert_array_equal(Window(start=1 / 30, end=3 / 30).rows(tr), [0, 1, 1, 1, 0, 0])
    checks = check_criteria({"rmse_vx[5..20 s]": 0.05, "rmse_vx[racing]": 0.3, "rate_violations": 0}, crit)
    assert [(c.metric, c.passed) for c in checks] == [("rmse_vx[5..20 s]", True), ("rmse_vx[racing]", False),
                                                     ("rate_violations", True)]


def test_steady_state_error_and_estimates_against_the_measurement():
    from testbench.metrics import steady_error

    t = np.arange(0.0, 10.0, 0.1)
    ref = np.where(t < 4.0, 1.0, 2.0)
    win = np.ones_like(t, dtype=bool)
    # an offset of 0.05 on the first stretch, -0.02 converging on the second: the last second of each counts
    value = ref + np.where(t < 4.0, 0.05, -0.02 + 0.5 * np.exp(-(t - 4.0) * 5))
    assert steady_error(t, value, ref, win) == pytest.approx(0.05)
    assert steady_error(t, value, ref, t >= 4.0) == pytest.approx(0.02, abs=1e-4)
    assert np.isnan(steady_error(t, value, ref + 0.01 * t, win))  # never constant for 3 s
    assert np.isnan(steady_error(t[:20], value[:20], ref[:20], win[:20]))  # too short
    m = compute_metrics(trace(time=t, vx=value, vx_ref=ref, vx_meas=value + 0.002, vx_hat=value + 0.001,
                              omega=np.zeros_like(t), omega_meas=np.full_like(t, 1e-4), omega_hat=np.full_like(t, 2e-4)))
    assert m["steady_error_vx"] == pytest.approx(0.05)
    assert m["rmse_vx_meas"] == pytest.approx(0.002) and m["vx_hat_over_meas"] == pytest.approx(0.5)
    assert m["omega_hat_over_meas"] == pytest.approx(2.0)


def test_lateral_offset_and_heading_error_against_the_first_heading():
    # start at (1, 2) heading 30 deg; drive 3 m along it, then 0.4 m to its left and 0.1 m back toward it
    psi0 = np.pi / 6
    along, left = np.array([0.0, 1.0, 3.0, 3.0, 3.5]), np.array([0.0, 0.0, 0.0, 0.4, 0.3])
    x = 1.0 + along * np.cos(psi0) - left * np.sin(psi0)
    y = 2.0 + along * np.sin(psi0) + left * np.cos(psi0)
    psi = psi0 + np.array([0.0, 0.01, 0.05, 0.2, 0.12])
    m = compute_metrics(trace(X=x, Y=y, psi=psi, omega_ref=np.zeros(5)))
    assert m["final_lateral_offset_m"] == pytest.approx(0.3, abs=1e-12)
    assert m["max_abs_lateral_offset_m"] == pytest.approx(0.4, abs=1e-12)
    assert m["final_heading_error_rad"] == pytest.approx(0.12, abs=1e-12)
    # a reference yaw rate of 0.9 rad/s held over the 4 steps of 1/30 s turns the reference heading by 0.12 rad
    turning = compute_metrics(trace(X=x, Y=y, psi=psi, omega_ref=[0.9, 0.9, 0.9, 0.9, 5.0]))
    assert turning["final_heading_error_rad"] == pytest.approx(0.0, abs=1e-12)  # the last row's rate is not held
    assert np.isnan(compute_metrics(trace(X=x, Y=y, psi=psi))["final_heading_error_rad"])  # no reference yaw rate
    assert np.isnan(compute_metrics(trace(vx=[1.0, 1.0]))["final_lateral_offset_m"])  # no pose


# ------------------------------------------------------------------------------------------------- preview

def test_a_step_response_ends_before_a_previewing_controller_can_act_on_the_next_change():
    """Steps 0.5 -> 1.0 at 1 s (row 30) and 1.0 -> 1.5 at 3 s (row 90); vx a first-order lag (tau 0.4 s) on
    each, and a controller with a 7-row preview starting the second manoeuvre early: it sees row 90 at step 84,
    so vx ramps away from row 85 on. The first step's response is rows 30..84: settled tau ln 50 after it."""
    from testbench.metrics import response_end

    t = np.arange(150) / 30
    ref = np.select([t < 1 - 1e-9, t < 3 - 1e-9], [0.5, 1.0], 1.5)
    vx = np.where(t < 1, 0.5, 1.0 - 0.5 * np.exp(-(t - 1) / 0.4))
    vx = np.where(t >= 85 / 30 - 1e-9, vx + 0.5 * (t - 84 / 30), vx)  # the anticipation
    start = vx[90]  # 1.0966: the second step starts 0.403 below its reference
    vx = np.where(t >= 3 - 1e-9, 1.5 - (1.5 - start) * np.exp(-(t - 3) / 0.4), vx)
    tr = trace(vx=vx, vx_ref=ref)
    assert response_end(30, 90, 150, 7) == 85 and response_end(30, 90, 150, 1) == 90
    assert response_end(90, 150, 150, 7) == 150  # held to the end of the run: nothing to cut
    m = compute_metrics(tr, preview=7)
    first, second = 0.4 * np.log(50), 0.4 * np.log((1.5 - start) / (0.02 * 0.5))
    assert m["vx_steps"] == 2 and second < first
    assert m["vx_settling_time_s"] == pytest.approx(first, abs=2e-3)
    assert np.isnan(compute_metrics(tr)["vx_settling_time_s"])  # without the preview: "never settled"
    assert np.isnan(compute_metrics(tr, preview=6)["vx_settling_time_s"])  # a 6-row preview would not see row 90
    # at step 84, so row 85 belongs to the first step's response: it has left the band there


def test_the_settling_time_of_a_real_preview_controller_is_measured_up_to_its_preview():
    """TS-MPC (preview 7 rows) on vx steps 1.0 -> 1.5 at 1 s, -> 2.0 at 3.5 s: it accelerates from row 100, five
    rows before the second change (row 105), so the first step never settled within the rows up to that change."""
    from testbench import run_scenario
    from testbench.metrics import step_response

    doc = {"name": "steps", "duration": 6.0, "seed": 1, "plant": {"initial": {"vx": 1.0}}, "noise": "paper",
           "reference": {"type": "signals", "omega": 0.0,
                         "vx": {"type": "steps", "times": [1.0, 3.5], "values": [1.0, 1.5, 2.0]}},
           "estimator": {"type": "measured"}, "controller": {"type": "ts-mpc"}}
    result = run_scenario(doc)
    tr, m = result.trace, result.metrics
    t, vx = tr.time, tr["vx"]
    assert m["vx_steps"] == 2 and abs(vx[100] - 1.5) > 0.01 >= abs(vx[99] - 1.5)  # row 100 already moves
    by_hand = max(step_response(t[30:100], vx[30:100], 1.0, 1.5)["settling_time_s"],
                  step_response(t[105:], vx[105:], 1.5, 2.0)["settling_time_s"])
    assert 0.1 < by_hand < 0.5 and m["vx_settling_time_s"] == by_hand
    assert np.isnan(compute_metrics(tr)["vx_settling_time_s"])  # what it was: "never settled"
