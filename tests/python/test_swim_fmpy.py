"""The frog and aquarium FMUs in fmpy, the reference importer: both validate, and a
short run of each alone behaves: the frog held isometric at 45 deg under a constant
activation gives A FL1(1.072) (0.904 A) and no motion; the aquarium under a constant
torque in still water turns the foot propulsively with a positive normal force.

Run after packaging (`cargo run -p fmu-package`): the FMUs are read from $FMU_DIR
(default: target/fmus of the workspace); a missing FMU fails, as in
test_fmpy_interop.py.
"""

import math
import os
from pathlib import Path

import numpy as np
import pytest
import fmpy
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))
T = 1e-4


def fmu(name):
    path = FMU_DIR / f"{name}.fmu"
    if not path.exists():
        pytest.fail(f"{path} missing; run `cargo run -p fmu-package` first")
    return path


@pytest.mark.parametrize("name", ["frog", "aquarium"])
def test_validates(name):
    problems = validate_fmu(str(fmu(name)))
    assert problems == [], problems


def test_frog_isometric():
    res = fmpy.simulate_fmu(
        str(fmu("frog")), fmi_type="CoSimulation", validate=True, stop_time=0.01,
        step_size=T, output_interval=T, start_values={"activation": 5.7},
        output=["muscle.force", "muscle.fl", "torque", "body_velocity"],
    )
    fl = math.exp(-abs((1.072 ** -1.44 - 1) / -0.508) ** 1.37)
    assert abs(fl - 0.904) < 5e-4
    assert np.allclose(res["muscle.force"], 5.7 * fl, rtol=1e-12)
    assert np.allclose(res["torque"], 5.25e-3 * 5.7 * fl, rtol=1e-12)
    assert np.all(res["body_velocity"] == 0.0)


def test_aquarium_turns_under_a_torque():
    res = fmpy.simulate_fmu(
        str(fmu("aquarium")), fmi_type="CoSimulation", validate=True, stop_time=0.02,
        step_size=T, output_interval=T, start_values={"torque": 0.01},
        output=["theta", "rate", "F_normal", "energy.residual", "energy.torque_work"],
    )
    assert res["theta"][-1] > math.radians(45.0)
    assert np.all(np.diff(res["rate"]) >= 0.0)
    assert res["F_normal"][-1] > 0.0
    assert abs(res["energy.residual"][-1]) < 1e-9 * res["energy.torque_work"][-1]
