"""Sweeps with biocosim: on a Dask LocalCluster of two worker processes, in the
local pool, and from `cosim sweep --dask`; a crashing FMU loses only its run, a
killed worker loses nothing; runs finished earlier are kept; shards.

Every run's numbers are checked against a separate `cosim run` of the same
overrides (the program itself, not the sweep).
"""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from distributed import Client, LocalCluster

import biocosim
from biocosim.sweeps import read_results_csv

from conftest import ROOT, build_minimal_fmu

JUMP = ROOT / "experiments" / "jump.toml"
# Three substrates, each at its touch height (experiments/jump.toml's trials).
SUBSTRATES = [
    {"ground.preset": 0, "jumper.tip_height0": 0.001382231},
    {"ground.preset": 2, "jumper.tip_height0": 0.000915448},
    {"ground.preset": 4, "jumper.tip_height0": -0.000056586},
]


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      host="127.0.0.1") as c, Client(c) as client:
        yield c, client


def cli_run(tmp, overrides, *extra):
    out = Path(tmp) / f"cli-{abs(hash(json.dumps(overrides, sort_keys=True)))}.csv"
    cmd = [biocosim.cosim_program(), "run", str(JUMP), "--output", str(out), "--quiet", "--summary-json",
           str(out.with_suffix(".json"))]
    for k, v in overrides.items():
        cmd += ["--set", f"{k}={v}"]
    subprocess.run([*cmd, *extra], check=True)
    return read_results_csv(out), json.loads(out.with_suffix(".json").read_text())


def test_a_sweep_on_two_dask_workers_gives_each_runs_numbers(cluster, tmp_path):
    _, client = cluster
    out = tmp_path / "sweep"
    summary = biocosim.sweep(JUMP, SUBSTRATES, client=client, out=out, progress=False)
    assert list(summary.index) == [0, 1, 2]
    assert (summary["status"] == "ok").all(), summary["message"].tolist()
    dataset = pd.read_parquet(out / "results.parquet")
    assert sorted(dataset["run"].astype(int).unique()) == [0, 1, 2]
    for i, overrides in enumerate(SUBSTRATES):
        reference, ref_summary = cli_run(tmp_path, overrides)
        # The metrics of the summary are the run's.
        for name, value in ref_summary["metrics"].items():
            assert summary.loc[i, name] == value, name
        assert summary.loc[i, "ground.preset"] == overrides["ground.preset"]
        # The run's partition holds its results, bit for bit.
        part = dataset[dataset["run"].astype(int) == i].drop(columns="run").set_index("time")
        assert np.array_equal(part.index.to_numpy(), reference.index.to_numpy())
        for c in reference.columns:
            assert np.array_equal(part[c].to_numpy(), reference[c].to_numpy()), c
    # The summary is also on disk, as CSV and Parquet.
    on_disk = pd.read_csv(out / "summary.csv", index_col="run", engine="pyarrow")
    assert list(on_disk["status"]) == ["ok"] * 3
    assert pd.read_parquet(out / "summary.parquet").shape[0] == 3


def test_a_sweep_goes_on_where_it_stopped_and_shards(cluster, tmp_path):
    _, client = cluster
    out = tmp_path / "sweep"
    first = biocosim.sweep(JUMP, SUBSTRATES, out=out, runs="0-1", jobs=2, progress=False)
    # A row for every run; the one outside the shard says it was not run.
    assert list(first["status"]) == ["ok", "ok", "not run"]
    assert not (out / "run-0002.log").exists()
    with pytest.raises(ValueError, match="runs 0 to 2"):
        biocosim.sweep(JUMP, SUBSTRATES, out=out, runs="5-9", progress=False)
    logs = {i: (out / f"run-{i:04d}.log").stat().st_mtime_ns for i in (0, 1)}
    # The rest on Dask: runs 0 and 1 are kept, not run again.
    full = biocosim.sweep(JUMP, SUBSTRATES, client=client, out=out, progress=False)
    assert list(full["status"]) == ["ok"] * 3
    assert list(full["message"])[:2] == ["finished earlier (kept)"] * 2
    assert {i: (out / f"run-{i:04d}.log").stat().st_mtime_ns for i in (0, 1)} == logs
    assert full.loc[0, "jump_height_m"] == first.loc[0, "jump_height_m"]
    # A changed value is a different run: run 1 is run again.
    changed = [SUBSTRATES[0], {**SUBSTRATES[1], "jumper.tip_height0": 0.000665448}, SUBSTRATES[2]]
    again = biocosim.sweep(JUMP, changed, client=client, out=out, progress=False)
    assert list(again["message"]) == ["finished earlier (kept)", "", "finished earlier (kept)"]
    assert (out / "run-0001.log").stat().st_mtime_ns != logs[1]


def crash_sweep_fixture(tmp_path):
    fmu = build_minimal_fmu(tmp_path)
    exp = tmp_path / "minimal.toml"
    exp.write_text(f'stop = 0.01\nstep = 0.001\n[instances.m]\nfmu = "{fmu}"\n'
                   '[[sources]]\nto = "m.u"\nsignal = { kind = "constant", value = 1.0 }\n'
                   '[record]\nvariables = ["m.y", "m.echo"]\n'
                   '[metrics]\ny_end = "final(m.y)"\n')
    # The String output echo repeats the input note: text, and text that looks
    # like a number, in one dataset.
    return exp, [{"m.label": "", "m.note": "hello"}, {"m.label": "segfault", "m.note": "x"},
                 {"m.label": "", "m.note": "42"}]


@pytest.mark.parametrize("where", ["dask", "local"])
def test_a_crashing_fmu_loses_only_its_run(cluster, tmp_path, where):
    _, client = cluster
    exp, overrides = crash_sweep_fixture(tmp_path)
    summary = biocosim.sweep(exp, overrides, client=client if where == "dask" else None, out=tmp_path / "out",
                             progress=False)
    assert list(summary["status"]) == ["ok", "failed", "ok"]
    assert "exit code 6" in summary.loc[1, "message"] and "'m'" in summary.loc[1, "message"]
    # y integrates u = 1 over 0.01 s: the closed form.
    assert summary.loc[0, "y_end"] == pytest.approx(0.01, rel=1e-12)
    # The whole dataset reads, with one schema: numbers as float64, the String
    # as text (also "42"); the crashed run's partition holds what its results
    # file held at the crash (whole rows; the few rows of 3 ms may not be flushed).
    data = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert str(data["m.y"].dtype) == "float64"
    by_run = {int(r): d for r, d in data.groupby("run", observed=True)}
    assert set(by_run[0]["m.echo"]) == {"hello"} and set(by_run[2]["m.echo"]) == {"42"}
    assert len(by_run.get(1, [])) <= 4
    assert len(by_run[0]) == len(by_run[2]) == 11


def test_a_killed_worker_loses_no_run(tmp_path):
    # Its own cluster: one of its workers is killed while a run is in its hands.
    # The runs are jumps of 2 s (a second or more of work each), so a run seen
    # on the worker has not ended when the kill comes.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      host="127.0.0.1") as cluster, Client(cluster) as client:
        overrides = [dict(SUBSTRATES[i % 3], **{"stop": 2.0, "jumper.tip_height0":
                                                 SUBSTRATES[i % 3]["jumper.tip_height0"] + 1e-6 * i})
                     for i in range(6)]
        import threading

        result = {}
        t = threading.Thread(target=lambda: result.update(summary=biocosim.sweep(
            JUMP, overrides, client=client, out=tmp_path / "out", progress=False)))
        t.start()
        victim, held = None, ()
        while victim is None and t.is_alive():
            busy = [(w, tasks) for w, tasks in client.processing().items() if tasks]
            if busy:
                victim, held = busy[0]
            time.sleep(0.01)
        assert victim is not None, "the sweep ended before any worker was seen busy"
        pid = client.run(os.getpid, workers=[victim])[victim]
        os.kill(pid, signal.SIGKILL)
        t.join(timeout=900)
        summary = result["summary"]
    # Every run is in the summary, ok; the runs the killed worker held were run
    # again, by another worker.
    assert list(summary.index) == list(range(6))
    assert (summary["status"] == "ok").all(), summary["message"].tolist()
    rerun = [int(k.rsplit("-", 1)[1]) for k in held]
    assert rerun and all(summary.loc[i, "worker"] != victim for i in rerun), (victim, held, summary["worker"])
    dataset = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert sorted(dataset["run"].astype(int).unique()) == list(range(6))
    # No half-written partition is left beside the parts.
    assert not list((tmp_path / "out" / "results.parquet").rglob("*.tmp"))


def test_cosim_sweep_dask_runs_the_files_sweep_on_a_scheduler(cluster, tmp_path):
    c, _ = cluster
    exp = tmp_path / "small.toml"
    exp.write_text(f'extends = "{JUMP}"\n[sweep.list]\n"ground.preset" = [0, 2]\n'
                   '"jumper.tip_height0" = [0.001382231, 0.000915448]\n')
    out = tmp_path / "out"
    r = subprocess.run([biocosim.cosim_program(), "sweep", str(exp), "--dask", c.scheduler_address,
                        "--python", os.sys.executable, "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = pd.read_csv(out / "summary.csv", index_col="run", engine="pyarrow")
    assert list(summary["status"]) == ["ok", "ok"]
    # The same columns as a local `cosim sweep`, then the host and the worker.
    local = subprocess.run([biocosim.cosim_program(), "sweep", str(exp), "--out", str(tmp_path / "local"),
                            "--fresh"], capture_output=True, text=True)
    assert local.returncode == 0, local.stderr
    reference = pd.read_csv(tmp_path / "local" / "summary.csv", index_col="run", engine="pyarrow")
    assert list(summary.columns) == list(reference.columns) + ["host", "worker"]
    for name in ["jump_height_m", "peak_ground_force_N", "work_total_J"]:
        assert list(summary[name]) == list(reference[name])
    assert sorted(pd.read_parquet(out / "results.parquet")["run"].astype(int).unique()) == [0, 1]
    # Run again: both kept.
    r = subprocess.run([biocosim.cosim_program(), "sweep", str(exp), "--dask", c.scheduler_address,
                        "--python", os.sys.executable, "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert list(pd.read_csv(out / "summary.csv")["message"]) == ["finished earlier (kept)"] * 2


def test_cosim_sweep_dask_says_what_is_missing(tmp_path):
    exp = tmp_path / "small.toml"
    exp.write_text(f'extends = "{JUMP}"\n[sweep.list]\n"ground.preset" = [0]\n"jumper.tip_height0" = [0.001382231]\n')
    r = subprocess.run([biocosim.cosim_program(), "sweep", str(exp), "--dask", "tcp://127.0.0.1:9",
                        "--python", str(tmp_path / "no-python"), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--python" in r.stderr and "no-python" in r.stderr, r.stderr
