"""Every command the README and docs/ show, beyond the ```sh blocks that
test_readme.py runs whole:

* the synopsis of "The master" in the README is run, line by line, every
  optional [...] part included, with the substitutions a reader makes (an FMU
  of ours for `some.fmu`, a cross-check tree of one model for
  `fmi-cross-check/fmus`, the debug build of cosim that scripts/test.sh makes);
* every other command, indented, fenced or inline (`cargo bench -p X --bench Y`,
  `bash scripts/X.sh`, `cosim run experiments/X.toml --flag`), names what
  exists: the package and its bench, test or example target, the script, the
  experiment file, the subcommand and each of its flags. These are not run here:
  they are benchmarks and real-time runs (seconds to minutes each, and timing
  that a test on a busy machine must not assert), or the two commands of the
  whole job (scripts/test.sh and scripts/run.sh).
"""

import json
import re
import shlex
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.util import write_csv

from conftest import ROOT, cosim_binary, reader_folder

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
COMMAND = re.compile(r"^(\./target/release/cosim|target/release/|cosim |cargo |bash scripts/)")


def doc_commands():
    """(file:line, command) of every command line in the docs: indented lines,
    lines of fenced blocks unmarked or marked ```text (a synopsis: commands with
    [optional] parts, or what a reader runs by hand), and inline code."""
    found = []
    for path in DOCS:
        fenced = None
        for number, line in enumerate(path.read_text().splitlines(), 1):
            where = f"{path.relative_to(ROOT)}:{number}"
            if line.startswith("```"):
                fenced = None if fenced is not None else line[3:].strip()
                continue
            # ```sh blocks are run whole by test_readme.py.
            if fenced in ("", "text") or (fenced is None and line.startswith("    ")):
                text = line.strip()
                if COMMAND.match(text):
                    found.append((where, text))
            if fenced is None:
                for span in re.findall(r"`([^`]+)`", line):
                    if COMMAND.match(span) and " " in span:
                        found.append((where, span))
    return found


def words(command):
    """The command's words, its comment dropped, the brackets of optional parts
    removed (their contents kept), only its first part when `&&` joins two."""
    command = re.sub(r"\s#\s.*$", "", command).rstrip("\\ ")
    return [w.strip("[]") for w in shlex.split(command) if w.strip("[]")]


@lru_cache
def cargo_targets():
    meta = json.loads(subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"],
                                     cwd=ROOT, capture_output=True, text=True, check=True).stdout)
    return {p["name"]: {(kind, t["name"]) for t in p["targets"] for kind in t["kind"]}
            for p in meta["packages"]}


@lru_cache
def cosim_flags(subcommand):
    done = subprocess.run([str(cosim_binary()), *subcommand.split(), "--help"], capture_output=True, text=True)
    assert done.returncode == 0, f"cosim has no subcommand {subcommand}: {done.stderr}"
    return set(re.findall(r"(--[a-z][a-z-]*)", done.stdout))


def check_cargo(where, w):
    assert w[1] in ("bench", "build", "run", "test"), f"{where}: cargo {w[1]}"
    packages = [w[i + 1] for i, x in enumerate(w) if x == "-p"]
    targets = cargo_targets()
    for package in packages:
        assert package in targets, f"{where}: no package {package} in the workspace"
    for flag, kind in (("--bench", "bench"), ("--test", "test"), ("--example", "example")):
        for i, x in enumerate(w):
            if x == flag:
                name = w[i + 1]
                assert any((kind, name) in targets[p] for p in packages), \
                    f"{where}: none of {packages} has the {kind} target {name}"


# Subcommands with subcommands of their own (`cosim ssp export`).
NESTED = {"ssp"}


def check_cosim(where, w):
    subcommand, rest = w[1], w[2:]
    if subcommand in NESTED and rest:
        subcommand, rest = f"{subcommand} {rest[0]}", rest[1:]
    flags = cosim_flags(subcommand) | cosim_flags("run") & {"--quiet", "--verbose", "--log-level"}
    for x in rest:
        flag = x.split("=")[0]
        if flag.startswith("--"):
            assert flag in flags, f"{where}: `cosim {subcommand}` has no option {flag}"
        if x.startswith("experiments/") and x.endswith(".toml"):
            assert (ROOT / x).is_file(), f"{where}: {x} does not exist"


def test_the_docs_show_commands():
    found = doc_commands()
    assert len(found) > 30, found
    assert any("--bench exchange" in c for _, c in found), "inline commands are found too"


@pytest.mark.parametrize("where,command", doc_commands(), ids=lambda x: x if ":" in str(x) else "")
def test_every_command_names_what_exists(where, command):
    for part in command.split("&&"):
        w = words(part)
        if w[0] == "cargo":
            check_cargo(where, w)
        elif w[0] == "bash":
            assert (ROOT / w[1]).is_file(), f"{where}: {w[1]} does not exist"
        elif w[0].endswith("cosim"):
            check_cosim(where, w)
        elif w[0].startswith("target/release/"):
            # An example's binary, built by the `cargo build --example` line before it.
            name = w[0].rsplit("/", 1)[1]
            assert any(("example", name) in t for t in cargo_targets().values()), f"{where}: {name}"


def the_master_synopsis():
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## The master\n", 1)[1]
    block = re.search(r"^```text\n(.*?)^```$", section, re.S | re.M)
    return block.group(1).splitlines()


@pytest.fixture
def reader(tmp_path):
    """A folder laid out like the repository (experiments/ copied, results/ empty),
    with a one-model tree in the FMI cross-check's layout for `cross-check`."""
    reader_folder(tmp_path)
    fmu = ROOT / "target" / "fmus" / "substrate.fmu"
    model = tmp_path / "fmi-cross-check/fmus/2.0/cs/linux64/biocosim/1.0/substrate"
    model.mkdir(parents=True)
    shutil.copy(fmu, model / "substrate.fmu")
    # The input: the foot pressed 3 mm in over the run; the reference is fmpy's
    # run of the same FMU with it.
    signal = np.array([(0.0, 0.0), (0.5, -0.003)], dtype=[("time", np.float64), ("foot.z", np.float64)])
    reference = fmpy.simulate_fmu(str(fmu), start_time=0, stop_time=0.5, step_size=1e-3,
                                  output_interval=1e-2, input=signal, output=["contact.fz"])
    write_csv(str(model / "substrate_in.csv"), signal)
    write_csv(str(model / "substrate_ref.csv"), reference)
    (model / "substrate_ref.opt").write_text("StartTime,0\nStopTime,0.5\nStepSize,1e-3\nRelTol,1e-4\n")
    return tmp_path


def test_the_master_synopsis_runs(reader):
    lines = the_master_synopsis()
    assert len(lines) >= 10, lines
    cosim = str(cosim_binary())
    ran = []
    for line in lines:
        w = words(line)
        if w[0] == "cargo":
            # `cargo build --release -p cosim`: scripts/test.sh has built the same
            # program in its debug profile, which the lines below run.
            assert w[:2] == ["cargo", "build"], line
            continue
        if "--dask" in w:
            # Needs a Dask scheduler: test_biocosim_sweep.py runs `cosim sweep
            # --dask` against one.
            continue
        assert w[0] == "./target/release/cosim", line
        w = [cosim] + [
            {"some.fmu": "target/fmus/substrate.fmu", "vendor.fmu": "target/fmus/substrate.fmu",
             "name=value": "foot.z=-0.002", "DIR": "results/cross-check"}.get(x, x)
            for x in w[1:]]
        done = subprocess.run(w, cwd=reader, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{line}\n--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}"
        ran.append(line)
    assert len(ran) >= 9, ran
    # What the lines wrote where a reader would look.
    assert (reader / "results" / "jump.csv").stat().st_size > 0
    assert (reader / "substrate_out.csv").stat().st_size > 0
    table = (reader / "results" / "cross-check" / "cross-check.md").read_text()
    assert "| substrate | passed |" in table, table
