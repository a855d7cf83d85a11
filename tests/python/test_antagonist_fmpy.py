"""The antagonist hinge FMU in fmpy, the reference importer: it validates, and a
short co-simulation with a torque step on a co-activated joint settles at the
deflection the analytic stiffness predicts, with the energy balance closed.

Run after packaging (`cargo run -p fmu-package`): the FMU is read from $FMU_DIR
(default: target/fmus of the workspace); a missing FMU fails, as in
test_fmpy_interop.py.
"""

import os
from pathlib import Path

import numpy as np
import pytest
import fmpy
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))

# The default pair: r = 0.25 l0 / 80 deg, F0 = 1000 N, l0 = 0.12 m; at mid-range
# (l = 0.85) FL' = 1.2, so K = 2 r^2 F0 / l0 * 1.2 * a (README).
R = 0.25 * 0.12 / (80 * np.pi / 180)
K_PER_ACTIVATION = 2 * R ** 2 * 1000.0 / 0.12 * 1.2
A = 0.5
TORQUE = 0.05


def antagonist():
    path = FMU_DIR / "antagonist.fmu"
    if not path.exists():
        pytest.fail(f"{path} missing; run `cargo run -p fmu-package` first")
    return path


def test_antagonist_validates():
    problems = validate_fmu(str(antagonist()))
    assert problems == [], problems


def test_torque_step_deflects_by_torque_over_stiffness():
    inputs = np.array(
        [(0.0, 0.0), (1.0, 0.0), (1.0, TORQUE), (6.0, TORQUE)],
        dtype=[("time", np.float64), ("torque_ext", np.float64)],
    )
    r = fmpy.simulate_fmu(
        str(antagonist()),
        fmi_type="CoSimulation",
        validate=True,
        stop_time=6.0,
        step_size=1e-3,
        output_interval=1e-2,
        start_values={"u_flexor": A, "u_extensor": A},
        input=inputs,
        output=["angle", "rate", "stiffness", "perturbation.stiffness", "perturbation.crossings",
                "energy.balance_error", "flexor.activation"],
    )
    assert r["time"][-1] == pytest.approx(6.0)
    # Symmetric co-activation: still at 0 until the torque arrives.
    before = r["time"] < 1.0
    assert np.all(np.abs(r["angle"][before]) < 1e-12)
    assert r["flexor.activation"][-1] == pytest.approx(A, rel=1e-9)
    k = K_PER_ACTIVATION * A
    assert r["stiffness"][50] == pytest.approx(k, rel=1e-9)
    # 5 s after the step (the overdamped creep's time constant is about 0.6 s).
    assert r["angle"][-1] == pytest.approx(TORQUE / k, rel=2e-3)
    assert r["perturbation.stiffness"][-1] == pytest.approx(k, rel=2e-3)
    assert r["perturbation.crossings"][-1] == 0
    assert np.max(np.abs(r["energy.balance_error"])) < 1e-9
