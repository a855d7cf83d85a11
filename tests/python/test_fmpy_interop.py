"""Interop with fmpy, the reference Python importer: every packaged FMU validates
and simulates, and the FMU state survives a round trip through fmpy's API.

Run after packaging (scripts/test.sh does both): FMUs are read from
$FMU_DIR (default: target/fmus of the workspace).
"""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import fmpy
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import build_minimal_fmu, cosim_binary

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))
FMUS = sorted(FMU_DIR.glob("*.fmu"))


def test_fmus_were_packaged():
    assert FMUS, f"no .fmu files in {FMU_DIR}; run `cargo run -p fmu-package` first"


@pytest.mark.parametrize("fmu", FMUS, ids=lambda p: p.stem)
def test_fmpy_validate_finds_no_problem(fmu):
    problems = validate_fmu(str(fmu))
    assert problems == [], problems
    # The command-line tool, as a user runs it.
    cli = subprocess.run([sys.executable, "-c", "import sys; from fmpy.cli import main; sys.argv[0] = 'fmpy'; sys.exit(main())", "validate", str(fmu)],
                         capture_output=True, text=True)
    assert cli.returncode == 0 and "No problems found" in cli.stdout, cli.stdout + cli.stderr


def robot_emulator(rig="manipulator"):
    """The robot emulator on a free loopback port, for a hardware adapter FMU."""
    import socket
    exe = ROOT / "target" / "debug" / "robot-emulator"
    if not exe.exists():
        pytest.fail(f"{exe} missing; run `cargo build --workspace --all-targets` first")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # Lock-step, with a 30 s watchdog: a busy machine may hold fmpy up for longer
    # than the default 0.1 s between two steps, and the robot would (rightly) end
    # the session.
    proc = subprocess.Popen([str(exe), "--rig", rig, "--fmus", str(FMU_DIR), "--bind", f"127.0.0.1:{port}", "--once",
                             "--watchdog", "30"],
                            stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    assert f"on 127.0.0.1:{port}" in line, line
    return proc, port


@pytest.mark.parametrize("fmu", FMUS, ids=lambda p: p.stem)
def test_default_experiment_simulates(fmu):
    md = read_model_description(str(fmu))
    start_values, emulator = {}, None
    rigs = {"robot_adapter": "manipulator", "aquarium_adapter": "aquarium"}
    if fmu.stem in rigs:
        # A hardware adapter needs its rig: the emulator on loopback.
        emulator, port = robot_emulator(rigs[fmu.stem])
        # Patient: on a busy machine a reply may take milliseconds (a loss is not
        # what this test is about).
        start_values = {"robot.port": port, "reply_timeout": 1.0}
    try:
        result = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", validate=True, start_values=start_values)
    finally:
        if emulator is not None:
            try:
                emulator.wait(timeout=10)
            except subprocess.TimeoutExpired:
                emulator.kill()
    stop = float(md.defaultExperiment.stopTime)
    assert result["time"][-1] == pytest.approx(stop)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    for name in outputs:
        assert np.all(np.isfinite(result[name])), name


def musculotendon():
    path = FMU_DIR / "musculotendon.fmu"
    if not path.exists():
        pytest.fail(f"{path} missing")
    return path


def test_musculotendon_activation_and_force_match_closed_form():
    path = musculotendon()
    h = 1e-3
    result = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        validate=True,
        stop_time=0.2,
        output_interval=h,
        start_values={"tibialis_anterior.excitation": 1.0, "ankle.angle": -0.2},
        output=["tibialis_anterior.activation", "tibialis_anterior.force", "ankle.moment"],
    )
    t = result["time"]
    a = result["tibialis_anterior.activation"]
    # Full excitation from rest: a(t) = 1 - exp(-t / tau_act), tau_act = 15 ms.
    np.testing.assert_allclose(a, 1 - np.exp(-t / 0.015), rtol=0, atol=1e-9)
    # Plantarflexed 0.2 rad: TA lengthens by 0.040 * 0.2 m (rigid tendon, constant thickness).
    l0, lts, alpha0, f0 = 0.098, 0.223, math.radians(5), 905.0
    projected = l0 * math.cos(alpha0) + 0.040 * 0.2
    thickness = l0 * math.sin(alpha0)
    lf = math.hypot(projected, thickness)
    l = lf / l0
    fl = max(0.0, 1 - ((l - 1) / 0.5) ** 2)
    pe = (math.exp(4 * (l - 1) / 0.6) - 1) / (math.exp(4) - 1)
    cos_a = projected / lf
    expected = (a * f0 * fl + f0 * pe) * cos_a
    np.testing.assert_allclose(result["tibialis_anterior.force"], expected, rtol=1e-9)
    assert result["tibialis_anterior.force"][-1] > 800


def signals():
    path = FMU_DIR / "signals.fmu"
    if not path.exists():
        pytest.fail(f"{path} missing")
    return path


def test_signals_kinds_match_closed_forms_in_fmpy():
    """The signals FMU as fmpy runs it: a ramp and a table (its text a String
    parameter), each output against the shape worked out by hand."""
    h = 1e-3
    run = lambda start: fmpy.simulate_fmu(str(signals()), fmi_type="CoSimulation", validate=True,
                                         stop_time=1.0, output_interval=h, start_values=start,
                                         output=["y", "y_integer", "y_boolean"])
    ramp = run({"kind": 2, "t0": 0.2, "t1": 0.6, "from": -1.0, "to": 3.0})
    t = ramp["time"]
    expected = np.clip(-1.0 + 4.0 * (t - 0.2) / 0.4, -1.0, 3.0)
    np.testing.assert_allclose(ramp["y"], expected, rtol=0, atol=1e-12)
    # As the master drives Integer and Boolean inputs: rounded (halves away from
    # zero), and != 0.
    y = ramp["y"]
    half = np.abs(y - np.trunc(y)) == 0.5
    np.testing.assert_array_equal(ramp["y_integer"], np.where(half, np.trunc(y) + np.sign(y), np.rint(y)))
    assert half.any(), "the ramp passes through halves (-0.5, 0.5, ...)"
    np.testing.assert_array_equal(ramp["y_boolean"], y != 0)
    table = run({"kind": 5, "table": "0 0;0.5 10;0.5 -2;1 2"})
    t = table["time"]
    expected = np.where(t < 0.5, 20.0 * t, -2.0 + 8.0 * (t - 0.5))
    np.testing.assert_allclose(table["y"], expected, rtol=0, atol=1e-12)


def test_signals_refuses_a_bad_table_at_initialization():
    with pytest.raises(Exception, match="fmi2ExitInitializationMode|fmi2Error"):
        fmpy.simulate_fmu(str(signals()), fmi_type="CoSimulation", stop_time=0.1,
                          start_values={"kind": 5, "table": "0 0;1 x"})


def test_musculotendon_state_round_trip_in_fmpy(tmp_path):
    path = musculotendon()
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(path), str(tmp_path / "unzipped"))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="roundtrip",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h = 1e-3
    exc = [vr[f"{m}.excitation"] for m in ("tibialis_anterior", "gastrocnemius_lateralis", "gastrocnemius_medialis")]
    force = [vr[f"{m}.force"] for m in ("tibialis_anterior", "gastrocnemius_lateralis", "gastrocnemius_medialis")]

    def run(t0, n):
        out = []
        for k in range(n):
            t = t0 + k * h
            fmu.setReal(exc, [0.5 + 0.5 * math.sin(20 * t), 0.3, 0.8 if t > 0.15 else 0.0])
            fmu.setReal([vr["ankle.angle"], vr["ankle.velocity"]], [0.2 * math.sin(6 * t), 1.2 * math.cos(6 * t)])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            out.append(fmu.getReal(force))
        return out

    run(0.0, 100)
    state = fmu.getFMUstate()
    serialized = fmu.serializeFMUstate(state)
    first = run(0.1, 150)
    fmu.setFMUstate(state)
    assert run(0.1, 150) == first
    restored = fmu.deSerializeFMUstate(serialized)
    fmu.setFMUstate(restored)
    assert run(0.1, 150) == first
    assert max(f[2] for f in first) > 100, "the run exercised the muscles"
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)
    fmu.terminate()
    fmu.freeInstance()


def test_cosim_and_fmpy_agree_on_the_same_run(tmp_path):
    """The master and fmpy, the reference importer, give the same trajectories."""
    path = musculotendon()
    start = {"tibialis_anterior.excitation": 0.7, "gastrocnemius_medialis.excitation": 0.4,
             "ankle.angle": 0.1, "knee.angle": 0.3, "tendon_model": 1}
    outputs = ["tibialis_anterior.force", "gastrocnemius_medialis.force", "ankle.moment", "knee.moment"]
    params = {k: v for k, v in start.items() if k == "tendon_model"}
    sources = "".join(
        f'[[sources]]\nto = "leg.{k}"\nsignal = {{ kind = "constant", value = {v} }}\n'
        for k, v in start.items() if k not in params)
    exp = tmp_path / "same.toml"
    exp.write_text(
        f'stop = 0.2\nstep = 1e-3\nalgorithm = "jacobi"\n[instances.leg]\nfmu = "{path}"\n'
        f'[instances.leg.parameters]\ntendon_model = 1\n{sources}'
        f'[record]\nvariables = [{", ".join(repr("leg." + o).replace(chr(39), chr(34)) for o in outputs)}]\n')
    out = tmp_path / "cosim.csv"
    run = subprocess.run([str(cosim_binary()), "--cache", str(tmp_path / "cache"), "run", str(exp), "--output", str(out), "--quiet"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    data = np.genfromtxt(out, delimiter=",", skip_header=1)
    ref = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=0.2, step_size=1e-3,
                            output_interval=1e-3, start_values=start, output=outputs)
    assert len(ref) == len(data) == 201
    np.testing.assert_allclose(data[:, 0], ref["time"], atol=1e-12)
    # Row 0 is the state after initialization in both; then step by step.
    for k, name in enumerate(outputs):
        np.testing.assert_allclose(data[1:, k + 1], ref[name][1:], rtol=1e-12, atol=1e-9, err_msg=name)


def _press_input():
    """The foot tip's target pressed 3 mm down (into the substrate) over the run."""
    return np.array([(0.0, 0.0), (0.2, -0.003)], dtype=[("time", np.float64), ("target.z", np.float64)])


@pytest.mark.parametrize("rig", ["manipulator", "aquarium"])
def test_an_adapter_offline_runs_alone_and_equals_the_emulator_program(rig):
    """offline = true: the adapter FMU emulates its robot in process (no hardware, no
    other program) and gives what the robot emulator program gives over loopback,
    lock-step, bit for bit."""
    fmu = FMU_DIR / ("robot_adapter.fmu" if rig == "manipulator" else "aquarium_adapter.fmu")
    md = read_model_description(str(fmu))
    outputs = [v.name for v in md.modelVariables
               if v.causality == "output" and not v.name.startswith("link.")]
    kwargs = dict(fmi_type="CoSimulation", validate=True, output=outputs)
    if rig == "manipulator":
        kwargs["input"] = _press_input()
    else:
        kwargs["start_values"] = {"body_velocity": 0.2}
    offline = fmpy.simulate_fmu(str(fmu), **{**kwargs, "start_values": {**kwargs.get("start_values", {}), "offline": True}})
    emulator, port = robot_emulator(rig)
    try:
        online = fmpy.simulate_fmu(str(fmu), **{**kwargs, "start_values": {**kwargs.get("start_values", {}),
                                                                          "robot.port": port, "reply_timeout": 1.0}})
    finally:
        try:
            emulator.wait(timeout=10)
        except subprocess.TimeoutExpired:
            emulator.kill()
    assert len(offline) == len(online) > 10
    for name in outputs:
        assert np.array_equal(offline[name], online[name]), name
    # It did something: the robot pressed the substrate / the foot met the water.
    felt = offline["wrench.fz" if rig == "manipulator" else "F_normal"]
    assert np.max(np.abs(felt)) > 1e-3, felt[-5:]


MODEL_FMUS = [f for f in FMUS if not f.stem.endswith("_adapter")]


@pytest.mark.parametrize("fmu", MODEL_FMUS, ids=lambda p: p.stem)
def test_a_bare_cosim_run_of_an_fmu_equals_fmpy_simulate(fmu, tmp_path):
    """`cosim run model.fmu` runs the FMU alone as `fmpy simulate` does: its
    DefaultExperiment, every output, fmpy's CSV layout, and the same numbers."""
    exe = ROOT / "target" / "debug" / "cosim"
    if not exe.exists():
        pytest.fail(f"{exe} missing; run `cargo build --workspace --all-targets` first")
    out = tmp_path / "cosim.csv"
    run = subprocess.run([str(exe), "--cache", str(tmp_path / "cache"), "run", str(fmu), "-o", str(out), "--quiet"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    md = read_model_description(str(fmu))
    step = float(md.defaultExperiment.stepSize)
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", output_interval=step)
    with open(out) as f:
        header = f.readline().strip()
    assert header == ",".join(f'"{n}"' for n in ref.dtype.names), header
    ours = np.genfromtxt(out, delimiter=",", skip_header=1)
    assert ours.shape == (len(ref), len(ref.dtype.names))
    # The same numbers: fmpy computes the communication points in floating point,
    # cosim in whole nanoseconds, so a time (and what depends on it) may differ in
    # its last bits.
    for k, name in enumerate(ref.dtype.names):
        theirs = ref[name].astype(float)
        scale = max(np.max(np.abs(theirs)), 1e-300)
        assert np.allclose(ours[:, k], theirs, rtol=0, atol=1e-12 * scale, equal_nan=True), name


def test_a_bare_run_with_an_input_file_equals_fmpy_with_the_same_input(tmp_path):
    """`cosim run model.fmu --input in.csv` drives the inputs from a file in fmpy's
    layout as fmpy does: a continuous Real input linear between rows. The FMU
    (master/fixtures/cfmu, y the integral of u, w = 2 u) gives the same outputs."""
    exe = cosim_binary()
    fmu = build_minimal_fmu(tmp_path)
    signal = np.array([(0.0, 0.0), (0.3, 3.0), (0.6, -1.0), (1.0, 2.0)],
                      dtype=[("time", np.float64), ("u", np.float64)])
    inputs = tmp_path / "in.csv"
    fmpy.util.write_csv(str(inputs), signal)
    out = tmp_path / "cosim.csv"
    run = subprocess.run([str(exe), "--cache", str(tmp_path / "cache"), "run", str(fmu), "--input", str(inputs),
                          "-o", str(out), "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", input=signal, output=["y", "w"], output_interval=0.01)
    ours = np.genfromtxt(out, delimiter=",", names=True)
    assert len(ours) == len(ref)
    for name in ["y", "w"]:
        assert np.allclose(ours[name], ref[name], rtol=0, atol=1e-12), name
    # It did follow the file: the row at t = 0.31 holds w = 2 u(0.30) = 6, the input
    # of the step that ended there.
    k = int(np.argmin(np.abs(ref["time"] - 0.31)))
    assert abs(ours["w"][k] - 6.0) < 1e-9
