"""The manipulator FMU in fmpy, the reference importer: it validates, and a short run
with a 3 mm step in target.z and a constant contact force settles on the target
(less the arm's yield under the force) with the sensed wrench equal to the applied
one to the ADC resolution.

Run after packaging (`cargo run -p fmu-package`): the FMU is read from $FMU_DIR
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

# Defaults of the FMU (README): control at 10 kHz, PD at wn = 2 pi 30 Hz (the wrist
# 2 pi 100 Hz), links.
T = 1e-4
KP = (2 * math.pi * 30.0) ** 2
KP_WRIST = (2 * math.pi * 100.0) ** 2
FORCE_LSB = 100.0 / 4096  # 12 bits over +-50 N
MOMENT_LSB = 4.0 / 4096  # 12 bits over +-2 N m
STEP = -0.003  # m, target.z at 5 ms
FZ = 5.0  # N, contact.fz throughout


def manipulator():
    path = FMU_DIR / "manipulator.fmu"
    if not path.exists():
        pytest.fail(f"{path} missing; run `cargo run -p fmu-package` first")
    return path


def test_manipulator_validates():
    problems = validate_fmu(str(manipulator()))
    assert problems == [], problems


def simulate():
    inputs = np.array(
        [(0.0, 0.0), (0.005, 0.0), (0.005, STEP), (0.05, STEP)],
        dtype=[("time", np.float64), ("target.z", np.float64)],
    )
    outputs = ["ee.x", "ee.z", "ee.pitch", "ee.vx", "ee.vz", "ee.pitch_rate",
               "wrench.fx", "wrench.fz", "wrench.my", "tracking.in_contact",
               "tracking.contact_time", "tracking.peak_position_error",
               "tracking.rms_position_error", "tracking.peak_angle_error"]
    return fmpy.simulate_fmu(
        str(manipulator()),
        fmi_type="CoSimulation",
        validate=True,
        stop_time=0.05,
        step_size=T,
        output_interval=T,
        start_values={"contact.fz": FZ},
        input=inputs,
        output=outputs,
    )


def elbow_yield():
    """The arm's static yield under FZ at the tip (foot hanging, q0 = q1 = 0, q2 =
    -90 deg): J^T F = (0, l1 FZ, 0); the wrist row of M Kp dq = J^T F gives
    Kp_wrist dq2 = -Kp dq1, the elbow row dq1 = l1 FZ / (Kp (M11 - I_ee)),
    M11 - I_ee = I1 + I2 + l2^2 (m3 + m4) + m_ee l1^2. The tip rises l1 dq1 and the
    foot turns by dq1 + dq2 = dq1 (1 - Kp / Kp_wrist). Returns (rise, turn)."""
    l1, l2 = 0.25, 0.05
    m = 138e-4 + 43e-4 + l2 ** 2 * (0.0668 + 0.0668) + 0.040 * l1 ** 2
    dq1 = l1 * FZ / (KP * m)
    return l1 * dq1, dq1 * (1 - KP / KP_WRIST)


def test_short_run_settles_and_senses_the_contact():
    r = simulate()
    t = r["time"]
    assert t[-1] == pytest.approx(0.05)
    # Starts at rest where the target is at initialization (the interface origin):
    # the contact force is already on, so the tip starts there exactly and yields.
    assert abs(r["ee.x"][0]) < 1e-12 and abs(r["ee.z"][0]) < 1e-12
    assert r["ee.vz"][0] == 0.0
    rise, turn = elbow_yield()
    final = {k: r[k][-1] for k in ("ee.x", "ee.z", "ee.pitch")}
    print(f"yield predicted {rise * 1e3:.4f} mm, {turn * 1e3:.4f} mrad; final tip ({final['ee.x'] * 1e3:.4f}, "
          f"{final['ee.z'] * 1e3:.4f}) mm, pitch {final['ee.pitch'] * 1e3:.4f} mrad")
    # Settled: 45 ms after the step (1.2 of the rig's 2 % settling time, 37.5 ms) the
    # tip sits on target.z plus the static yield within 50 um (measured 25 um: the
    # last 0.5 % of the step still to go, the yield computed at q = 0 rather than at
    # the target, and the encoders: an elbow count moves the tip 13 um, a wrist count
    # 92 um along x) and has stopped moving.
    assert abs(final["ee.z"] - (STEP + rise)) < 50e-6
    # The foot turned by the yield (measured 1.34 of 1.53 mrad), which moves the tip
    # 60 mm below the wrist along x; within about one wrist count (1.5 mrad).
    assert abs(final["ee.pitch"] - turn) < 1.5e-3
    assert abs(final["ee.x"] - 0.060 * final["ee.pitch"]) < 100e-6
    last = t > 0.045
    assert np.ptp(r["ee.z"][last]) < 20e-6
    assert abs(r["ee.vz"][-1]) < 0.01
    # The sensed wrench, back at the tip in the interface frame, is the applied one
    # within the ADC resolution (per axis in the sensor frame, then turned back).
    w = {k: r[k][-1] for k in ("wrench.fx", "wrench.fz", "wrench.my")}
    print(f"sensed wrench {w}")
    assert abs(w["wrench.fx"]) < 1.5 * FORCE_LSB
    assert abs(w["wrench.fz"] - FZ) < 1.5 * FORCE_LSB
    assert abs(w["wrench.my"]) < 1.5 * MOMENT_LSB + 0.06 * 1.5 * FORCE_LSB
    # In contact all along: 500 ticks (0 .. 49.9 ms) of 100 us. Output row k (t_k =
    # k T) is the plant at tick k, which ran with the target applied for the step
    # from t_k; the statistics over the ticks, recomputed from the rows, match.
    assert np.all(r["tracking.in_contact"])
    assert r["tracking.contact_time"][-1] == pytest.approx(0.05, abs=1e-12)
    target_z = np.where(t >= 0.005 - 1e-12, STEP, 0.0)[:-1]
    e = np.hypot(r["ee.x"][:-1], r["ee.z"][:-1] - target_z)
    peak, rms = r["tracking.peak_position_error"][-1], r["tracking.rms_position_error"][-1]
    print(f"peak position error {peak * 1e3:.4f} mm (rows {e.max() * 1e3:.4f}), RMS "
          f"{rms * 1e3:.4f} mm (rows {math.sqrt(np.mean(e ** 2)) * 1e3:.4f})")
    assert peak == pytest.approx(e.max(), rel=1e-12)
    assert rms == pytest.approx(math.sqrt(np.mean(e ** 2)), rel=1e-12)
    # The peak is the 3 mm step on top of what the tip has yielded (0.10 mm at 5 ms,
    # still rising) under the force: 3.107 mm, a few ticks after the step.
    assert -STEP < peak < -STEP + rise
    # The elbow (30 Hz) and the wrist (100 Hz) answer the step at different speeds,
    # so the foot turns on the way: measured 7.9 mrad.
    assert r["tracking.peak_angle_error"][-1] < 10e-3
