"""Shared helpers of the Python tests."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def build_minimal_fmu(folder, name="minimal", cflags=()):
    """Builds the C fixture FMU (master/fixtures/cfmu: y the integral of u, w = 2 u)
    as folder/<name>.fmu, compiled with `cflags`."""
    src = ROOT / "master" / "fixtures" / "cfmu"
    folder = Path(folder)
    unpacked = folder / (name + ".unpacked")
    (unpacked / "binaries" / "linux64").mkdir(parents=True)
    subprocess.run(["cc", "-shared", "-fPIC", "-O1", *cflags, "-o",
                    str(unpacked / "binaries" / "linux64" / "minimal.so"), str(src / "minimal.c")], check=True)
    (unpacked / "modelDescription.xml").write_text((src / "modelDescription.xml").read_text())
    archive = shutil.make_archive(str(folder / name), "zip", str(unpacked))
    fmu = folder / (name + ".fmu")
    Path(archive).rename(fmu)
    shutil.rmtree(unpacked)
    return fmu


def reader_folder(folder):
    """`folder` laid out like the repository, as a reader's clone is: a copy of
    experiments/, results/ empty, target/ and .venv/ the repository's own (so
    commands run there write nothing into the repository)."""
    folder = Path(folder)
    shutil.copytree(ROOT / "experiments", folder / "experiments",
                    ignore=shutil.ignore_patterns("__pycache__", "*.csv.partial"))
    (folder / "results").mkdir()
    for name in ("target", ".venv"):
        (folder / name).symlink_to(ROOT / name)
    return folder


def cosim_binary():
    for profile in ("debug", "release"):
        exe = ROOT / "target" / profile / "cosim"
        if exe.exists():
            return exe
    pytest.fail("the cosim binary is not built; run `cargo build -p cosim`")
