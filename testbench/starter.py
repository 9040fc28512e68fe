"""`testbench init DIR`: a starter folder for a user's own suite, made from the shipped example scenarios."""
from __future__ import annotations

import shutil
from pathlib import Path

from testbench.errors import InputError
from testbench.resources import examples

EXAMPLES = ("open_loop_step_steer.yaml", "pi_closed_loop.yaml", "pi_closed_loop_hifi.yaml", "mpc_tracking.yaml",
            "paper_racing.yaml", "estimation/base.yaml", "estimation/mhe_paper_noise.yaml",
            "car/speed_yaw_tracking.yaml")
"""The example scenarios copied into a starter folder (paths inside the shipped suite)."""

README = """# My testbench suite

Scenario files for testbench, made by `testbench init`.

```
testbench run                       # every scenario below scenarios/, report in reports/latest/index.html
testbench run scenarios/paper_racing.yaml --out results/racing
testbench validate scenarios        # check the files without running them
```

What is here:

| file | what |
|---|---|
| `scenarios/open_loop_step_steer.yaml` | open-loop step steer on the BARC plant FMU |
| `scenarios/pi_closed_loop.yaml` | PI speed and yaw-rate control |
| `scenarios/pi_closed_loop_hifi.yaml` | the same against the second plant, `plant: {fmu: BARC_HiFi}` |
| `scenarios/mpc_tracking.yaml` | the TS-MPC with the TS-MHE tracking speed and yaw-rate references |
| `scenarios/paper_racing.yaml` | the paper's racing experiment (120 s on the L-shaped track) |
| `scenarios/estimation/` | the TS-MHE estimating the unmeasured lateral velocity (`base.yaml` is shared) |
| `scenarios/car/speed_yaw_tracking.yaml` | a passenger car (`plant: {fmu: Car}`) with its learned model (`model: car_ts`, shipped) |

Edit them or add your own: every key is explained in the testbench README ("Scenario files") and in its
docs/scenarios.md; `testbench validate --schema` prints the JSON Schema for your editor. Your own plant FMU goes
in `plant: {fmu: path/to/your.fmu, mapping: {...}}` (check it first with `testbench fmu check`), your own
estimator or controller in `controller: {type: "yourpackage.module:factory"}`.
"""


def write_starter(folder: Path) -> Path:
    """Write the starter suite into `folder` (created; refused if it exists and is not empty)."""
    folder = Path(folder)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise InputError("exists and is not an empty folder: choose a new folder for the starter suite",
                         file=str(folder))
    source = examples()
    for name in EXAMPLES:
        target = folder / "scenarios" / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source / name, target)
    (folder / "README.md").write_text(README, encoding="utf-8")
    (folder / ".gitignore").write_text("reports/\n", encoding="utf-8")
    return folder
