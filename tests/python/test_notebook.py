"""The example notebook (examples/jump_on_every_substrate.ipynb) runs from top to
bottom in a Jupyter kernel (nbclient), and what it reports is what cosim gives."""

import json
import os
import subprocess

import nbformat
import pandas as pd
from nbclient import NotebookClient

import biocosim

from conftest import ROOT


def test_the_example_notebook_runs_and_reports_cosims_numbers(tmp_path, monkeypatch):
    monkeypatch.setenv("BIOCOSIM_ROOT", str(ROOT))
    monkeypatch.setenv("BIOCOSIM_OUT", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(ROOT / "examples" / "jump_on_every_substrate.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    assert (tmp_path / "notebook-jump-substrates.png").stat().st_size > 10_000
    summary = pd.read_csv(tmp_path / "notebook-jump-summary.csv", index_col="run", engine="pyarrow")
    assert list(summary["substrate"]) == ["rubber", "cardboard", "foam", "turf", "sponge"]
    assert (summary["status"] == "ok").all()
    # Foam's height is that of `cosim run` with its overrides.
    out = tmp_path / "foam.json"
    subprocess.run([biocosim.cosim_program(), "run", str(ROOT / "experiments" / "jump.toml"), "--set",
                    "ground.preset=2", "--set", "jumper.tip_height0=0.000915448", "--output",
                    str(tmp_path / "foam.csv"), "--summary-json", str(out), "--quiet"], check=True)
    assert summary.loc[2, "jump_height_m"] == json.loads(out.read_text())["metrics"]["jump_height_m"]
    # The step-by-step cell printed its take-off.
    printed = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "take-off at t = " in printed
