"""Small scenarios the tests of runs, suites, sweeps and executors share (tests/ is on sys.path)."""
from __future__ import annotations

PI = {
    "name": "pi_short", "duration": 3.0, "seed": 7, "plant": {"initial": {"vx": 1.0}},
    "reference": {"type": "signals", "vx": 1.3, "omega": {"type": "sine", "amplitude": 0.5, "frequency": 0.3}},
    "controller": {"type": "pi"}, "criteria": {"rmse_vx": {"max": 0.5}, "rate_violations": {"max": 0}},
}
OPEN = {
    "name": "open", "duration": 2.0, "noise": "none", "plant": {"initial": {"vx": 1.2, "psi": 0.3}},
    "reference": {"type": "signals", "delta": {"type": "sine", "amplitude": 0.1, "frequency": 1.0}, "a": 1.0},
}
SWEEP = {
    "name": "sweep", "duration": 2.0, "seed": 11, "plant": {"initial": {"vx": 1.0}},
    "reference": {"type": "signals", "vx": 1.4, "omega": {"type": "sine", "amplitude": 0.6, "frequency": 0.5}},
    "controller": {"type": "pi"},
    "sweep": {"grid": {"plant.parameters.mu": [0.08, 0.12], "noise.scale": [1.0, 100.0]}, "seeds": 2},
}
