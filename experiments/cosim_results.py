"""Reading what cosim writes, for the report scripts (one loader for all of them).

* results files (`cosim run`: `time [s]`, then `<instance>.<variable> [unit]`):
  `read_results(path)` -> (columns, units): every column as a numpy array by name
  (units stripped from the names: `numpy.genfromtxt` would mangle them), and the
  units by name ("1" when none is given);
* sweep summaries (`cosim sweep`: one row per run): `read_summary(sweep)` -> a list
  of dicts, and `group_runs(summary, key)` -> the runs by the value of one column;
* telemetry and hardware recordings (`X.telemetry.csv`, `X.<instance>.recording.csv`):
  `read_table(path)` -> every numeric column as an array (comment lines and a
  recording's `init` line skipped);
* `replace_into(out, write)`: writes a file through a temporary name and a rename,
  so a reader never sees half of it.

Every file is read with the csv module (quoted fields may hold commas).
"""
import csv
import os
from collections import OrderedDict
from pathlib import Path

import numpy as np

__all__ = ["read_results", "read_summary", "group_runs", "read_table", "replace_into", "split_unit"]


def split_unit(header):
    """`name [unit]` -> (name, unit); (name, "1") without a unit."""
    if header.endswith("]") and " [" in header:
        name, unit = header[:-1].rsplit(" [", 1)
        return name, unit
    return header, "1"


def read_results(path):
    """A results file: ({name: array}, {name: unit}) in column order (time first)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise SystemExit(f"{path}: empty (no header)")
    names, units = zip(*(split_unit(h) for h in rows[0]))
    data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float).reshape(-1, len(names))
    columns = OrderedDict((n, data[:, k]) for k, n in enumerate(names))
    return columns, dict(zip(names, units))


def read_summary(sweep):
    """A sweep's summary.csv (the folder or the file): one dict per run, as text."""
    path = Path(sweep)
    if path.is_dir():
        path = path / "summary.csv"
    if not path.exists():
        raise SystemExit(f"{path} missing: run the sweep first")
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def group_runs(summary, key):
    """The runs of a summary by the value of column `key`, in order of first appearance."""
    if not summary or key not in summary[0]:
        raise SystemExit(f"summary.csv: no {key} column: is this the right sweep?")
    by = OrderedDict()
    for run in summary:
        by.setdefault(run[key], []).append(run)
    return by


def read_table(path):
    """Telemetry or a hardware recording: {column: array}, comment lines and the
    recording's `init` line (the values at initialization, not a step) skipped."""
    with open(path, newline="") as f:
        lines = [line for line in f if not line.startswith("#")]
    reader = csv.reader(lines)
    names = next(reader)
    data = np.array([[float(x) for x in r] for r in reader if r and r[0] != "init"], dtype=float)
    data = data.reshape(-1, len(names))
    return {n: data[:, i] for i, n in enumerate(names)}


def replace_into(out, write):
    """Calls write(tmp) for a temporary file beside `out`, then renames it to `out`."""
    out = Path(out)
    tmp = out.with_name(out.stem + ".partial" + out.suffix)
    write(tmp)
    os.replace(tmp, out)
