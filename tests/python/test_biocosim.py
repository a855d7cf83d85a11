"""The Python package biocosim against the cosim program: the same experiments
give the same numbers (bit for bit), step by step as at once; errors carry the
master's message; Ctrl-C and the GIL behave as a notebook needs.

The reference is `cosim run` (the program installed with the package), run as a
separate process on the same experiment file.
"""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import biocosim
from biocosim.sweeps import read_results_csv

from conftest import ROOT, build_minimal_fmu

EXPERIMENTS = ROOT / "experiments"
FMUS = ROOT / "target" / "fmus"


def cosim_run(tmp, experiment, *args):
    """`cosim run` of the installed program; its results file read back."""
    out = Path(tmp) / "cli.csv"
    subprocess.run([biocosim.cosim_program(), "run", str(experiment), "--output", str(out), "--quiet", *args],
                   check=True)
    return out, read_results_csv(out)


def assert_identical(df, reference):
    assert list(df.columns) == list(reference.columns)
    assert np.array_equal(df.index.to_numpy(), reference.index.to_numpy())
    for c in df.columns:
        a, b = df[c].to_numpy(), reference[c].to_numpy()
        assert np.array_equal(a, b, equal_nan=True), c


def test_run_gives_the_numbers_of_cosim_run_bit_for_bit(tmp_path):
    exp = EXPERIMENTS / "jump.toml"
    path, reference = cosim_run(tmp_path, exp, "--set", "ground.preset=2", "--set", "jumper.tip_height0=0.000915448")
    df = biocosim.run(exp, set={"ground.preset": 2, "jumper.tip_height0": 0.000915448},
                      output=tmp_path / "py.csv")
    assert len(df) == 2001 and df.index.name == "time"
    assert_identical(df, reference)
    # The file it writes is the file cosim writes, byte for byte.
    assert (tmp_path / "py.csv").read_bytes() == path.read_bytes()
    assert (tmp_path / "py.provenance.json").is_file()
    assert df.attrs["units"]["jumper.com.z"] == "m"
    summary = df.attrs["summary"]
    assert summary["ok"] and summary["steps"] == 2000
    assert summary["metrics"]["jump_height_m"] == df["jumper.jump.height"].iloc[-1]
    assert summary["provenance"]["overrides"] == ["ground.preset=2", "jumper.tip_height0=0.000915448"]


def test_run_takes_an_ssp_and_gives_the_numbers_of_cosim_run(tmp_path):
    ssp = tmp_path / "jump.ssp"
    subprocess.run([biocosim.cosim_program(), "ssp", "export", str(EXPERIMENTS / "jump.toml"), "-o", str(ssp),
                    "--signals-fmu", str(FMUS / "signals.fmu"), "--quiet"], check=True)
    _, reference = cosim_run(tmp_path, EXPERIMENTS / "jump.toml", "--set", "ground.preset=2")
    df = biocosim.run(ssp, set={"ground.preset": 2})
    assert_identical(df, reference)
    # A Session opens one too, and steps it.
    with biocosim.Session(str(ssp)) as s:
        s.step_until(0.1)
        assert s.get("ground.preset") == 0
    # And a sweep over it: each run is `cosim run` of the SSP with its values.
    sweep = biocosim.sweep(ssp, {"ground.preset": [0, 2]}, out=tmp_path / "sweep", jobs=1, progress=False)
    assert list(sweep["ground.preset"]) == [0, 2]


def test_a_multi_rate_experiment_gives_the_numbers_of_cosim_run(tmp_path):
    exp = EXPERIMENTS / "rh_1ms.toml"
    _, reference = cosim_run(tmp_path, exp, "--stop-time", "0.06")
    df = biocosim.run(exp, stop=0.06)
    assert_identical(df, reference)


def jump_in_python():
    """experiments/jump.toml's experiment, built with the Python builder."""
    exp = (biocosim.Experiment(stop=0.2, step=1e-4, name="jump_py", algorithm="jacobi", base_dir=EXPERIMENTS)
           .instance("jumper", "../target/fmus/jumper.fmu", parameters={"tip_height0": 0.001382231})
           .instance("ground", "../target/fmus/substrate.fmu", parameters={"preset": 0}))
    for a in ["x", "z", "pitch", "vx", "vz", "pitch_rate"]:
        exp.connect(f"jumper.tip.{a}", f"ground.foot.{a}")
    for a in ["fx", "fz", "my"]:
        exp.connect(f"ground.contact.{a}", f"jumper.tip.{a}")
    for m in ["hip", "knee", "ankle"]:
        exp.source(f"jumper.u_{m}", "step", t0=0.05, before=0.0, after=1.0)
    # jump.toml's [record] variables.
    exp.record(["jumper.com.z", "jumper.com.vz", "jumper.com.ballistic_apex", "jumper.tip.z", "jumper.tip.fz",
                "ground.contact.fz", "ground.contact.fx", "jumper.knee.angle",
                "jumper.*_extensor.work", "jumper.muscle_work", "jumper.energy.*",
                "jumper.jump.*", "jumper.*_extensor.takeoff_work",
                "ground.contact.dissipated_energy", "ground.contact.elastic_energy", "ground.contact.work",
                "jumper.body.height", "jumper.*.angle", "jumper.tip.x", "jumper.tip.pitch",
                "jumper.*_extensor.force", "jumper.*_extensor.shortening_velocity", "jumper.*_extensor.power"])
    exp.metric("height", "final(jumper.jump.height)")
    return exp


def test_an_experiment_built_in_python_runs_as_its_file_does(tmp_path):
    exp = jump_in_python()
    df = biocosim.run(exp)
    _, reference = cosim_run(tmp_path, EXPERIMENTS / "jump.toml")
    assert_identical(df, reference)
    assert df.attrs["summary"]["metrics"]["height"] == reference["jumper.jump.height"].iloc[-1]
    # Saved, it is a file cosim runs from anywhere (its paths made absolute).
    saved = exp.save(tmp_path / "elsewhere" / "jump.toml")
    _, again = cosim_run(tmp_path, saved)
    assert_identical(again, df)


def test_a_session_steps_by_hand_and_gets_and_sets_by_name(tmp_path):
    exp = EXPERIMENTS / "jump.toml"
    with biocosim.Session(exp, set={"ground.preset": 1, "jumper.tip_height0": 0.000913336}) as s:
        with pytest.raises(biocosim.InvalidInput, match="initialize"):
            s.get("ground.preset")  # an FMU gives values from its initialization on
        s.initialize()
        assert s.get("ground.preset") == 1
        s.step()
        assert s.time == pytest.approx(1e-4)
        s.step_until(0.1)
        assert s.time == pytest.approx(0.1)
        partial = s.results()
        assert len(partial) == 1001
        s.step_until(1.0)  # stops at the experiment's stop
        assert s.done and s.time == pytest.approx(0.2)
        summary = s.finish()
        assert summary["ok"]
        full = s.results()
    _, reference = cosim_run(tmp_path, exp, "--set", "ground.preset=1", "--set", "jumper.tip_height0=0.000913336")
    assert_identical(full, reference)
    assert_identical(partial, reference.iloc[:1001])


def test_setting_an_input_by_hand_drives_the_model(tmp_path):
    fmu = build_minimal_fmu(tmp_path)
    exp = (biocosim.Experiment(stop=0.01, step=0.001, base_dir=tmp_path)
           .instance("m", fmu.name).record("m.y", "m.w", "m.echo"))
    with biocosim.Session(exp) as s:
        s.initialize()
        s["m.u"] = 2.0
        s["m.note"] = "hello"
        s.step_until(0.005)
        # y integrates u (2 per second): the closed form.
        assert s["m.y"] == pytest.approx(2.0 * 0.005, rel=1e-12)
        s["m.u"] = -1.0
        s.step_until(0.01)
        assert s["m.y"] == pytest.approx(2.0 * 0.005 - 1.0 * 0.005, rel=1e-12, abs=1e-15)
        assert s["m.w"] == -2.0
        df = s.results()
    assert df["m.echo"].iloc[-1] == "hello"
    assert df["m.w"].iloc[3] == 4.0


def test_a_recorded_hardware_run_replays_from_python(tmp_path):
    fmu = build_minimal_fmu(tmp_path)
    exp = (biocosim.Experiment(stop=0.02, step=1e-3, algorithm="jacobi", base_dir=tmp_path)
           .instance("hw", fmu.name, hardware=True).instance("model", fmu.name)
           .connect("model.w", "hw.u").source("model.u", "ramp", t0=0.0, t1=0.02, **{"from": 1.0, "to": 3.0})
           .section("realtime", {"mode": "measured", "busy_wait": 1e-4, "pin_cpu": False,
                                 "realtime_class": False, "max_missed": 1.0}))
    live = biocosim.run(exp, output=tmp_path / "live.csv")
    recording = tmp_path / "live.hw.recording.csv"
    assert recording.is_file()
    replayed = biocosim.run(exp, replay={"hw": recording})
    assert_identical(replayed, live)
    assert replayed.attrs["summary"]["replay"][0]["inputs_identical"] is True
    # cosim run --replay of the same recording gives the same numbers.
    saved = exp.save(tmp_path / "exp.toml")
    _, cli = cosim_run(tmp_path, saved, "--replay", f"hw={recording}")
    assert_identical(replayed, cli)


def test_errors_carry_the_masters_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('stop = 0.1\nstep = 1e-3\n[instances.a]\nfmu = "nowhere.fmu"\n[[connections]]\nfrom = "a.y"\n')
    with pytest.raises(biocosim.InvalidInput) as e:
        biocosim.run(bad)
    assert "bad.toml:5:1" in str(e.value), str(e.value)
    with pytest.raises(biocosim.InvalidInput) as e:
        biocosim.run(EXPERIMENTS / "jump.toml", set={"ground.presset": 1})
    assert "presset" in str(e.value) and "preset" in str(e.value)
    with biocosim.Session(EXPERIMENTS / "jump.toml") as s, pytest.raises(biocosim.InvalidInput) as e:
        s.get("jumper.com.zz")
    assert "did you mean" in str(e.value)
    with pytest.raises(biocosim.InvalidInput):
        biocosim.run(tmp_path / "missing.toml")
    assert issubclass(biocosim.RunFailed, biocosim.CosimError)


def test_a_crashing_isolated_fmu_is_an_exception_with_the_rows_so_far(tmp_path):
    fmu = build_minimal_fmu(tmp_path, "crashing", cflags=['-DMINIMAL_LABEL="segfault"'])
    exp = (biocosim.Experiment(stop=0.01, step=0.001, base_dir=tmp_path)
           .instance("m", fmu.name).source("m.u", "constant", value=1.0).record("m.y"))
    with pytest.raises(biocosim.FmuCrashed) as e:
        biocosim.run(exp, isolate=True)
    assert "'m'" in str(e.value) and "crashed" in str(e.value)
    # segfault at t = 0.003: the rows before it are kept.
    rows = e.value.results
    assert 1 <= len(rows) <= 4 and rows.index[-1] <= 0.003 + 1e-12
    assert e.value.summary is not None and not e.value.summary["ok"]


def test_inspect_lists_the_variables(tmp_path):
    fmu = build_minimal_fmu(tmp_path)
    df = biocosim.inspect(fmu)
    assert list(df["name"]) == ["u", "y", "discard_at", "w", "steps", "flag", "label", "note", "echo"]
    row = df.set_index("name").loc["label"]
    assert row["type"] == "String" and row["causality"] == "parameter"
    sub = biocosim.inspect(FMUS / "substrate.fmu").set_index("name")
    assert sub.loc["preset", "type"] == "Enumeration(Substrate.Preset)" and sub.loc["contact.fz", "unit"] == "N"


def test_the_gil_is_released_while_the_master_runs():
    # While the master runs in a thread (the native call itself, nothing of
    # Python around it), this thread runs Python code: with the GIL held through
    # the call it could not run at all until the call returned.
    session = biocosim.Session(EXPERIMENTS / "jump.toml", stop=2.0)
    session.step()
    in_call = threading.Event()
    done = threading.Event()

    def run():
        in_call.set()
        session._run.run()
        done.set()

    t = threading.Thread(target=run)
    t.start()
    in_call.wait()
    ran_during_call = 0
    while not done.is_set():
        ran_during_call += 1
        time.sleep(0.001)
    t.join()
    session.close()
    assert ran_during_call >= 10


def read_line(p, timeout=120):
    """A line of a child's output, failing (not hanging) if none comes."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(p.stdout, selectors.EVENT_READ)
    if not sel.select(timeout):
        p.kill()
        pytest.fail(f"no output from the child within {timeout} s")
    return p.stdout.readline()


def test_ctrl_c_stops_a_run_cleanly_and_keeps_its_rows(tmp_path):
    # Runs that cannot end on their own within the test: the jump for 10^4 s.
    # Each part prints its line inside the try, just before the call into the
    # master, and the signal comes a moment after the line: in the call. (Should
    # it come before, Python raises it there and the except still runs; then the
    # time the part reports shows whether the master had stepped.)
    script = tmp_path / "long.py"
    script.write_text(textwrap.dedent(f"""
        import biocosim
        exp = {str(EXPERIMENTS / 'jump.toml')!r}
        with biocosim.Session(exp, stop=1e4) as s:
            s.step()
            try:
                print("go", flush=True)
                s.run()
            except KeyboardInterrupt as e:
                print("interrupted", len(getattr(e, "results", [])), flush=True)
        with biocosim.Session(exp, stop=1e4) as s:
            s.step()
            try:
                print("step_until", flush=True)
                s.step_until(1e4)
            except KeyboardInterrupt:
                t = s.time
                s.step()  # the session is still usable
                print("usable", t > 0.001, s.time > t, flush=True)
    """))
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert read_line(p).strip() == "go"
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        line = read_line(p).split()
        # The rows recorded up to the interrupt (the first step's and more).
        assert line[0] == "interrupted" and int(line[1]) > 2, line
        assert read_line(p).strip() == "step_until"
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        assert read_line(p).split() == ["usable", "True", "True"]
        assert p.wait(timeout=60) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
