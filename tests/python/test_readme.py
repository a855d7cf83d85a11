"""The code blocks of README.md and docs/python.md, run as a reader would run them.

Each file's ```sh blocks run in order as one bash script, then its ```python
blocks in order as one program, in a fresh folder laid out like the repository
(a copy of experiments/, results/ empty, target/ and .venv/ the repository's
own), so the commands write nothing into the repository. Blocks marked ```text
are signatures or output, not commands. `bash scripts/setup.sh` and the
packaging command are the two lines not run here: scripts/test.sh runs them
before the tests (checked below).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import reader_folder

ROOT = Path(__file__).resolve().parents[2]
DONE_BY_TEST_SH = {"bash scripts/setup.sh", "cargo run --release -p fmu-package"}


def blocks(path, language):
    text = path.read_text()
    return [m.group(1) for m in re.finditer(rf"^```{language}\n(.*?)^```$", text, re.S | re.M)]


@pytest.fixture
def reader(tmp_path):
    return reader_folder(tmp_path)


def run_sh(folder, script):
    lines = [l for l in script.splitlines() if l.strip() not in DONE_BY_TEST_SH]
    done = subprocess.run(["bash", "-euo", "pipefail", "-c", "\n".join(lines)], cwd=folder,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{script}\n--- stdout\n{done.stdout}\n--- stderr\n{done.stderr}"
    return done


def run_python(folder, program):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-c", program], cwd=folder,
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, f"{program}\n--- stdout\n{done.stdout}\n--- stderr\n{done.stderr}"
    return done


def test_the_lines_left_out_are_what_scripts_test_sh_does_first():
    test_sh = (ROOT / "scripts" / "test.sh").read_text()
    assert "bash scripts/setup.sh" in test_sh and "-p fmu-package" in test_sh


def test_the_readme_runs(reader):
    readme = ROOT / "README.md"
    sh = blocks(readme, "sh")
    assert sh, "README.md has no ```sh blocks"
    run_sh(reader, "\n".join(sh))
    assert (reader / "results" / "jump.png").read_bytes()[:4] == b"\x89PNG"
    summary = (reader / "results" / "my_jump-sweep" / "summary.csv").read_text().splitlines()
    assert len(summary) == 26 and all(",ok," in row for row in summary[1:]), summary[:3]
    python = blocks(readme, "python")
    assert len(python) >= 3
    out = run_python(reader, "\n".join(python))
    assert (reader / "results" / "jump-presets" / "summary.csv").exists(), out.stdout


def test_the_python_guide_runs(reader):
    program = "import biocosim\n" + "\n".join(blocks(ROOT / "docs" / "python.md", "python"))
    run_python(reader, program)
