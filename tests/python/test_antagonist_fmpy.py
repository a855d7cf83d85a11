"""The antagonist hinge FMU in fmpy, the reference importer: it validates, and a
short co-simulation with a torque step on a co-activated joint settles at the
deflection the analytic stiffness predicts, with the energy balance closed; the
reaching outputs of three pulse patterns agree with a reading of the trajectory
written apart from the FMU.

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


def paper_criterion(t, q, qd, target=45 * np.pi / 180, tol=2 * np.pi / 180, rate_tol=2 * np.pi / 180,
                    dwell=0.05, half_range=80 * np.pi / 180):
    """The reaching criteria from a trajectory sampled at the communication points,
    written apart from the FMU's reach.rs: (reach time, longest stop, rest time),
    None for a time that never came. A stop is a run of consecutive samples in band
    and slow, its length from its first to its last sample; the reach time is the
    first sample of the first stop lasting the dwell; the rest time the first sample
    in band and slow, or the linear zero of a rate that changes sign between two
    samples in band, whichever comes first; all before the first sample beyond the
    range."""
    out = np.flatnonzero(np.abs(q) > half_range)
    end = out[0] if out.size else len(t)
    band = np.abs(q[:end] - target) <= tol
    ok = band & (np.abs(qd[:end]) <= rate_tol)
    reach, longest, start = None, 0.0, None
    for k in range(end):
        if ok[k]:
            start = t[k] if start is None else start
            longest = max(longest, t[k] - start)
            if reach is None and t[k] - start >= dwell - 1e-9:
                reach = start
        else:
            start = None
    rests = [t[k] for k in range(end) if ok[k]]
    rests += [t[k - 1] + (t[k] - t[k - 1]) * qd[k - 1] / (qd[k - 1] - qd[k])
              for k in range(1, end) if band[k - 1] and band[k] and qd[k - 1] * qd[k] < 0]
    return reach, longest, min(rests) if rests else None


@pytest.mark.parametrize("viscosity, d1, t2, d2", [(True, 0.35, 0.125, 0.2), (False, 0.35, 0.125, 0.2),
                                                   (True, 0.15, 0.15, 0.125)])
def test_reach_outputs_match_an_independent_reading_of_the_trajectory(viscosity, d1, t2, d2):
    # The optimisation's pulses at the paper's amplitudes (experiments/antagonist_optimise.toml):
    # a stop (viscous), neither stop nor rest (non-viscous), a turning point only (viscous).
    r = fmpy.simulate_fmu(
        str(antagonist()),
        fmi_type="CoSimulation",
        stop_time=2.0,
        step_size=1e-3,
        output_interval=1e-3,
        start_values={"control_mode": 2, "viscosity": viscosity, "pulse.a1": 0.2, "pulse.a2": 0.2,
                      "pulse.d1": d1, "pulse.t2": t2, "pulse.d2": d2, "internal_step": 2.5e-4},
        output=["angle", "rate", "reach.reached", "reach.reach_time", "reach.longest_stop",
                "reach.rested", "reach.rest_time"],
    )
    reach, longest, rest = paper_criterion(r["time"], r["angle"], r["rate"])
    assert bool(r["reach.reached"][-1]) == (reach is not None)
    assert r["reach.reach_time"][-1] == pytest.approx(10.0 if reach is None else reach, abs=1e-9)
    assert r["reach.longest_stop"][-1] == pytest.approx(longest, abs=1e-9)
    assert bool(r["reach.rested"][-1]) == (rest is not None)
    assert r["reach.rest_time"][-1] == pytest.approx(10.0 if rest is None else rest, abs=1e-9)
    # The three cases are what they are meant to be.
    assert (reach is not None, rest is not None) == {(True, 0.35): (True, True), (False, 0.35): (False, False),
                                                     (True, 0.15): (False, True)}[(viscosity, d1)]
