"""`cosim cross-check DIR` against the FMI cross-check's own tool: on a tree in the
cross-check layout, cosim's verdicts and outlier counts equal those of fmpy's
`fmpy.cross_check.validate_result` / `validate_signal` (the rule the cross-check
repository applies) on the same result files, with references made by fmpy.
"""

import csv
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import fmpy
from fmpy.util import read_csv, write_csv
from fmpy.cross_check import validate_result, validate_signal

from conftest import ROOT, build_minimal_fmu, cosim_binary

FMU_DIR = ROOT / "target" / "fmus"


def model_folder(tree, tool, model, platform="linux64", kind="cs"):
    folder = tree / "2.0" / kind / platform / tool / "1.0" / model
    folder.mkdir(parents=True)
    return folder


def ref_opt(folder, model, start=0.0, stop=1.0, step=0.01):
    (folder / f"{model}_ref.opt").write_text(
        f"StartTime,{start}\nStopTime,{stop}\nStepSize,{step}\nRelTol,0.0001\n")


@pytest.fixture(scope="module")
def checked(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cross")
    tree = tmp / "fmus"
    signal = np.array([(0.0, 0.0), (0.3, 3.0), (0.6, -1.0), (1.0, 2.0)],
                      dtype=[("time", np.float64), ("u", np.float64)])
    fmu = build_minimal_fmu(tmp)
    # The input u in the reference too: the cross-check compares whatever it holds.
    reference = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", input=signal, output=["u", "y", "w"],
                                  output_interval=0.01)

    def minimal_model(model, ref, fmu=fmu, **opts):
        folder = model_folder(tree, "HandC", model)
        shutil.copy(fmu, folder / f"{model}.fmu")
        write_csv(str(folder / f"{model}_in.csv"), signal)
        write_csv(str(folder / f"{model}_ref.csv"), ref)
        ref_opt(folder, model, **opts)
        return folder

    # Passes: the reference is fmpy's run of the same FMU with the same input.
    minimal_model("Ramp", reference)
    # Fails: from t = 0.5 on, the reference's y is 0.3 higher (the range of y is
    # about 1, so the band is 0.1 high): about half of the samples are outside.
    off = reference.copy()
    off["y"][off["time"] >= 0.5] += 0.3
    minimal_model("Shifted", off)
    # Near the edges: noise about as large as the band on the reference's y and w,
    # sampled on its own grid, so that many samples fall just inside or outside
    # and the window's minimum and maximum matter.
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 37)
    noisy = np.zeros(len(t), dtype=[("time", np.float64), ("y", np.float64), ("w", np.float64)])
    noisy["time"] = t
    for name in ["y", "w"]:
        clean = np.interp(t, reference["time"], reference[name])
        noisy[name] = clean + rng.normal(0.0, 0.2 * np.ptp(clean), len(t))
    minimal_model("Noisy", noisy)
    # Fails: the FMU segfaults at t = 0.003.
    crashing = build_minimal_fmu(tmp, "segv", cflags=['-DMINIMAL_LABEL="segfault"'])
    minimal_model("Crash", reference, fmu=crashing)
    # Fails: the FMU never returns from the step at t = 0.005 (stopped at --timeout).
    hanging = build_minimal_fmu(tmp, "hang", cflags=['-DMINIMAL_LABEL="hang"'])
    minimal_model("Hang", reference, fmu=hanging)
    # Rejected: the options are not valid.
    minimal_model("BadOptions", reference, start=1.0, stop=1.0)
    # Skipped: marked not compliant, and an FMU for another type and platform.
    minimal_model("Old", reference)
    (tree / "2.0" / "cs" / "linux64" / "HandC" / "1.0" / "Old" / "notCompliantWithLatestRules").write_text("")
    for kind, platform in [("me", "linux64"), ("cs", "win64")]:
        folder = model_folder(tree, "HandC", "Elsewhere", platform=platform, kind=kind)
        shutil.copy(fmu, folder / "Elsewhere.fmu")

    # One of ours, with no inputs: the musculotendon unit over 5 s in steps of 1 ms
    # (5000 steps: the result is decimated to about 2000 rows).
    mt = FMU_DIR / "musculotendon.fmu"
    folder = model_folder(tree, "cosim-fmus", "musculotendon")
    shutil.copy(mt, folder / "musculotendon.fmu")
    mt_ref = fmpy.simulate_fmu(str(mt), stop_time=5.0, step_size=1e-3, output_interval=1e-2)
    write_csv(str(folder / "musculotendon_ref.csv"), mt_ref)
    ref_opt(folder, "musculotendon", stop=5.0, step=1e-3)

    results = tmp / "results"
    run = subprocess.run([str(cosim_binary()), "--cache", str(tmp / "cache"), "cross-check", str(tree),
                          "--results", str(results), "--tool-version", "test", "--timeout", "5"],
                         capture_output=True, text=True, timeout=600)
    with open(results / "cross-check.csv") as f:
        rows = {r["model"]: r for r in csv.DictReader(f)}
    return tree, results, run, rows


def result_dir(results, tool, model):
    return results / "2.0" / "cs" / "linux64" / "cosim" / "test" / tool / "1.0" / model


def test_the_table_has_every_model_for_this_tool_and_the_exit_code_says_some_failed(checked):
    tree, results, run, rows = checked
    assert run.returncode == 3, run.stderr
    assert set(rows) == {"Ramp", "Shifted", "Noisy", "Crash", "Hang", "BadOptions", "musculotendon"}, run.stderr
    # Noisy's verdict is the band rule's (checked against fmpy below).
    noisy = rows["Noisy"]["verdict"]
    passed, failed = 2 + (noisy == "passed"), 3 + (noisy == "failed")
    assert f"{passed} passed, {failed} failed, 1 rejected of 7 models (3 skipped" in run.stderr
    assert (results / "cross-check.md").read_text().count("\n") == 2 + 7


@pytest.mark.parametrize("tool,model", [("HandC", "Ramp"), ("HandC", "Shifted"), ("HandC", "Noisy"),
                                        ("cosim-fmus", "musculotendon")])
def test_verdicts_and_outliers_equal_the_cross_checks_own_rule(checked, tool, model):
    tree, results, run, rows = checked
    out = result_dir(results, tool, model)
    result = read_csv(str(out / f"{model}_out.csv"))
    reference = read_csv(str(tree / "2.0" / "cs" / "linux64" / tool / "1.0" / model / f"{model}_ref.csv"))
    stop = 1.0 if tool == "HandC" else 5.0
    problem = validate_result(result=result, reference=reference, t_start=0.0, t_stop=stop)
    expected = "passed" if problem is None else "failed"
    assert rows[model]["verdict"] == expected, (problem, rows[model])
    assert (out / expected).exists()
    assert not any((out / k).exists() for k in {"passed", "failed", "rejected"} - {expected})
    # The worst signal and its count of samples outside the band, as fmpy counts.
    counts = {}
    for name in reference.dtype.names[1:]:
        _, _, _, outliers = validate_signal(t=result["time"], y=result[name], t_ref=reference["time"],
                                            y_ref=reference[name], t_start=0.0, t_stop=stop)
        counts[name] = int(np.sum(outliers))
    worst = max(counts, key=counts.get)
    assert int(rows[model]["outside"]) == counts[worst], (counts, rows[model])
    if counts[worst] > 0:
        assert rows[model]["signal"] == worst
    assert int(rows[model]["samples"]) == len(result)
    if model == "Shifted":
        assert rows[model]["signal"] == "y" and counts["y"] > 0.4 * len(result)
    if model == "Noisy":
        assert all(5 < c < len(result) - 5 for c in counts.values()), counts
    readme = (out / "README.md").read_text()
    assert f"--stop-time {stop:g}" in readme and expected in readme


def test_the_results_pass_the_cross_check_repositorys_own_validation(checked):
    """fmpy's validate_cross_check_result (what the repository runs on a pull
    request) finds nothing wrong with a passed model's folder, and each folder holds
    only what the repository takes; the logs are beside the tree."""
    from fmpy.cross_check.validate_vendor_repo import validate_cross_check_result
    tree, results, run, rows = checked
    for tool, model in [("HandC", "Ramp"), ("cosim-fmus", "musculotendon")]:
        out = result_dir(results, tool, model)
        assert validate_cross_check_result(str(out)) == [], model
        assert {p.name for p in out.iterdir()} == {"passed", f"{model}_out.csv", "README.md"}, model
        logs = results / "logs" / tool / "1.0" / model
        assert (logs / "cosim.log").exists() and (logs / "provenance.json").exists()
    # 5000 steps, every third recorded.
    mt = read_csv(str(result_dir(results, "cosim-fmus", "musculotendon") / "musculotendon_out.csv"))
    assert len(mt) == 1668 and mt["time"][1] == 0.003, len(mt)
    # The reference's input column was recorded and compared like the outputs.
    assert "u" in read_csv(str(result_dir(results, "HandC", "Ramp") / "Ramp_out.csv")).dtype.names


def test_a_crash_fails_only_its_model_and_says_what_happened(checked):
    tree, results, run, rows = checked
    row = rows["Crash"]
    assert row["verdict"] == "failed"
    assert row["detail"].startswith("exit 6: "), row
    assert "SIGSEGV" in row["detail"], row
    assert (result_dir(results, "HandC", "Crash") / "failed").exists()


def test_a_hang_is_stopped_at_the_timeout_and_fails_only_its_model(checked):
    tree, results, run, rows = checked
    row = rows["Hang"]
    assert row["verdict"] == "failed"
    assert row["detail"].startswith("timed out: still running after 5 s (--timeout), stopped"), row
    assert (result_dir(results, "HandC", "Hang") / "failed").exists()


def test_invalid_options_are_rejected_with_the_reason(checked):
    tree, results, run, rows = checked
    row = rows["BadOptions"]
    assert row["verdict"] == "rejected"
    assert row["detail"].endswith("BadOptions_ref.opt: StartTime (1) must be before StopTime (1)"), row
    assert (result_dir(results, "HandC", "BadOptions") / "rejected").exists()
