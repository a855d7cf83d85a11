"""Sweeps: many runs of one experiment, on a Dask cluster or in local processes.

Each run is one ``cosim run`` process (the program installed with this
package), as ``cosim sweep`` runs them: an FMU that crashes or hangs loses only
its run, which is reported as failed with the reason. On Dask each run is a
task; a task runs its ``cosim run`` process on whichever worker has it, and the
process dies with that worker (PR_SET_PDEATHSIG), so a killed worker's runs are
run again elsewhere by Dask (or, past Dask's ``allowed-failures``, reported as
failed) while every other run is kept.

What a sweep writes in ``out``:

* ``run-NNNN.csv`` / ``.json`` (summary, with provenance) / ``.log`` per run, as
  ``cosim sweep`` writes them;
* ``results.parquet/run=NNNN/part-0.parquet``: every run's results, one
  partition per run (``pandas.read_parquet(out / "results.parquet")`` reads them
  all, with a ``run`` column); the time column is ``time``, the units are in
  the Parquet schema's metadata;
* ``summary.csv`` and ``summary.parquet``: one row per run (its index, the
  overrides, the metrics, status, wall time, message, host).

A run already finished in ``out`` (its summary says ok, with the same
experiment file, the same FMU files and the same overrides, and its partition
is there) is not run again: a sweep that stopped goes on where it stopped.
``runs=(a, b)`` (or ``"a-b"``) runs only runs a to b: shards of one sweep.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import hashlib
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

from .experiment import Experiment, set_text

# The results' Parquet dataset, in the sweep's folder.
DATASET = "results.parquet"


def _die_with_parent() -> None:
    # In the child before exec: end with the Dask worker (or sweep) that started
    # it, so a killed worker leaves no run behind writing its files.
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _sha256(path: Path) -> str | None:
    try:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()
    except OSError:
        return None


def _strip_unit(header: str) -> tuple[str, str | None]:
    name, sep, rest = header.partition(" [")
    return (name, rest[:-1]) if sep and rest.endswith("]") else (header, None)


def read_results_csv(path: str | os.PathLike) -> pd.DataFrame:
    """A results file of ``cosim run`` as a DataFrame: plain names as columns, the
    time as index, units in ``attrs["units"]``; numbers read back exactly (the
    file holds each one's shortest round-trip text)."""
    # pyarrow's reader rounds every number correctly (pandas' own C reader
    # may be one unit in the last place off).
    df = pd.read_csv(path, engine="pyarrow")
    names, units = zip(*(_strip_unit(c) for c in df.columns)) if len(df.columns) else ((), ())
    df.columns = list(names)
    df = df.set_index(df.columns[0])
    df.index.name = "time"
    df.attrs["units"] = {n: u for n, u in zip(names[1:], units[1:]) if u}
    return df


def write_partition(df: pd.DataFrame, out: Path, index: int) -> Path:
    """One run's results as its partition of the dataset, written whole or not
    at all (a temporary file, then a rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = out / DATASET / f"run={index:04d}"
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(df.reset_index(), preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"biocosim.units": json.dumps(df.attrs.get("units", {})).encode()})
    final = folder / "part-0.parquet"
    tmp = folder / f".part-0.{os.getpid()}.{time.monotonic_ns()}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, final)
    return final


def run_one(task: Mapping[str, Any]) -> dict:
    """One run of a sweep (a Dask task, or a local pool's job): its ``cosim run``
    process, its files, its partition; its row of the summary."""
    out = Path(task["out"])
    index = int(task["index"])
    base = out / f"run-{index:04d}"
    cmd = [task["cosim"], "--cache", task["cache"], "--log-level", task.get("log_level", "warn"),
           "run", task["experiment"]]
    for s in task["sets"]:
        cmd += ["--set", s]
    for m in task.get("metrics", []):
        cmd += ["--metric", m]
    if task.get("sequential", True):
        # The runs share the CPUs already: no worker threads within a run.
        cmd.append("--sequential")
    cmd += ["--output", str(base) + ".csv", "--summary-json", str(base) + ".json", "--quiet"]
    started = time.monotonic()
    status, message = "ok", ""
    with open(str(base) + ".log", "w") as log:
        child = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log,
                                 preexec_fn=_die_with_parent)
        try:
            code = child.wait(timeout=task.get("run_timeout"))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
            code = None
            status, message = "failed", f"timed out: still running after {task['run_timeout']} s (run_timeout), its process was stopped"
    wall = time.monotonic() - started
    last = ""
    try:
        lines = [l for l in Path(str(base) + ".log").read_text().splitlines() if l.strip()]
        last = lines[-1] if lines else ""
    except OSError:
        pass
    if code is not None and code < 0:
        name = signal.Signals(-code).name if -code in signal.valid_signals() else str(-code)
        status, message = "failed", f"the run's process was killed by {name} (a crash in an FMU?): {last}"
    elif code not in (None, 0, 4):
        status, message = "failed", f"exit code {code}: {last}"
    elif code == 4:
        message = f"real time not kept: {last}"
    metrics: dict[str, float] = {}
    try:
        summary = json.loads(Path(str(base) + ".json").read_text())
        metrics = {k: float(v) if v is not None else float("nan") for k, v in summary.get("metrics", {}).items()}
    except (OSError, ValueError):
        if status == "ok":
            status, message = "failed", f"no summary {base}.json: {last}"
    csv = Path(str(base) + ".csv")
    if csv.is_file() and task.get("parquet", True):
        try:
            write_partition(read_results_csv(csv), out, index)
        except Exception as e:  # a half-written CSV of a crashed run: report it
            if status == "ok":
                status, message = "failed", f"reading {csv}: {e}"
    try:  # the Dask worker that ran it (none in the local pool)
        from distributed import get_worker

        worker = get_worker().address
    except (ImportError, ValueError):
        worker = ""
    row = {"run": index, "replicate": task.get("replicate", 0), **task.get("overrides", {}), **metrics,
           "status": status, "wall_s": round(wall, 3), "message": message, "host": socket.gethostname(),
           "worker": worker}
    return row


def finished_row(task: Mapping[str, Any], experiment_sha: str | None) -> dict | None:
    """The row of a run already finished in the output with the same inputs."""
    out = Path(task["out"])
    index = int(task["index"])
    base = out / f"run-{index:04d}"
    if not (out / DATASET / f"run={index:04d}" / "part-0.parquet").is_file():
        return None
    try:
        summary = json.loads(Path(str(base) + ".json").read_text())
    except (OSError, ValueError):
        return None
    prov = summary.get("provenance") or {}
    if not summary.get("ok") or prov.get("overrides") != list(task["sets"]):
        return None
    if experiment_sha is None or (prov.get("experiment") or {}).get("sha256") != experiment_sha:
        return None
    for fmu in prov.get("fmus", []):
        if _sha256(Path(fmu.get("file", ""))) != fmu.get("sha256"):
            return None
    metrics = {k: float(v) if v is not None else float("nan") for k, v in summary.get("metrics", {}).items()}
    return {"run": index, "replicate": task.get("replicate", 0), **task.get("overrides", {}), **metrics,
            "status": "ok", "wall_s": round(float(summary.get("wall_s", 0.0)), 3),
            "message": "finished earlier (kept)", "host": prov.get("host", ""), "worker": ""}


def plan(grid_or_overrides: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The runs: a grid (``{name: [values]}``: every combination, the first name
    slowest) or a list of overrides (one dict per run)."""
    if isinstance(grid_or_overrides, Mapping):
        names = list(grid_or_overrides)
        for n in names:
            if isinstance(grid_or_overrides[n], (str, bytes)) or not isinstance(grid_or_overrides[n], Iterable):
                raise ValueError(f"sweep grid {n!r}: give a list of values")
        return [dict(zip(names, combo)) for combo in itertools.product(*(list(grid_or_overrides[n]) for n in names))]
    return [dict(o) for o in grid_or_overrides]


def _shard(runs: str | tuple[int, int] | None, total: int) -> range:
    if runs is None:
        return range(total)
    if isinstance(runs, str):
        a, sep, b = runs.partition("-")
        if not sep or not a.strip().isdigit() or not b.strip().isdigit():
            raise ValueError(f"runs {runs!r}: expected FIRST-LAST, e.g. 0-9 (both included)")
        runs = (int(a), int(b))
    first, last = runs
    if first < 0 or last < first:
        raise ValueError(f"runs {first}-{last}: expected 0 <= FIRST <= LAST")
    return range(first, min(last, total - 1) + 1)


class _Progress:
    """One line per ``every`` runs with an ETA when stderr is not a terminal (CI,
    cluster logs); a line rewritten in place when it is."""

    def __init__(self, total: int):
        self.total, self.done, self.failed = total, 0, 0
        self.started = time.monotonic()
        self.tty = sys.stderr.isatty()
        self.every = max(1, total // 10)

    def interactive(self) -> bool:
        """On a terminal, or in a notebook (an IPython kernel)."""
        if self.tty:
            return True
        shell = sys.modules.get("IPython")
        ip = shell.get_ipython() if shell is not None else None
        return ip is not None and type(ip).__name__ == "ZMQInteractiveShell"

    def update(self, row: dict) -> None:
        self.done += 1
        self.failed += row.get("status") != "ok"
        elapsed = time.monotonic() - self.started
        eta = elapsed / self.done * (self.total - self.done)
        line = f"sweep: {self.done}/{self.total} runs, {self.failed} failed, {elapsed:.0f} s (eta {eta:.0f} s)"
        if self.tty:
            print("\r" + line, end="" if self.done < self.total else "\n", file=sys.stderr, flush=True)
        elif self.done % self.every == 0 or self.done == self.total:
            print(line, file=sys.stderr, flush=True)


def run_tasks(tasks: list[dict], experiment_sha: str | None, client=None, jobs: int | None = None,
              progress: bool = True, fresh: bool = False) -> list[dict]:
    """Runs the tasks (skipping those finished earlier, unless ``fresh``); their
    rows, in order."""
    rows: dict[int, dict] = {}
    todo = []
    for t in tasks:
        kept = None if fresh else finished_row(t, experiment_sha)
        if kept is not None:
            rows[t["index"]] = kept
        else:
            todo.append(t)
    bar = _Progress(len(todo)) if progress and todo else None
    if client is not None:
        from distributed import as_completed

        futures = client.map(run_one, todo, key=[f"biocosim-run-{t['token']}-{t['index']:04d}" for t in todo],
                             pure=False)
        index_of = {f.key: t["index"] for f, t in zip(futures, todo)}
        task_of = {f.key: t for f, t in zip(futures, todo)}
        if bar and bar.interactive():
            # Dask's own progress: a widget in a notebook, a bar on a terminal
            # (which returns once every run has ended).
            from distributed import progress as dask_progress

            try:
                dask_progress(futures)
                bar = None
            except ImportError:  # a notebook without ipywidgets: our lines
                pass
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as e:  # KilledWorker past allowed-failures, a lost task
                t = task_of[future.key]
                row = {"run": t["index"], "replicate": t.get("replicate", 0), **t.get("overrides", {}),
                       "status": "failed", "wall_s": float("nan"),
                       "message": f"{type(e).__name__}: {e} (the Dask task did not complete)", "host": "",
                       "worker": ""}
            rows[index_of[future.key]] = row
            if bar:
                bar.update(row)
    else:
        n = jobs or os.cpu_count() or 1
        with concurrent.futures.ThreadPoolExecutor(max_workers=n) as pool:
            futures = {pool.submit(run_one, t): t for t in todo}
            for future in concurrent.futures.as_completed(futures):
                row = future.result()
                rows[futures[future]["index"]] = row
                if bar:
                    bar.update(row)
    return [rows[t["index"]] for t in tasks]


def summary_frame(rows: list[dict], override_names: list[str]) -> pd.DataFrame:
    """The summary: run, replicate, overrides, metrics, status, wall_s, message,
    host, worker (the Dask worker's address)."""
    fixed = ["run", "replicate", *override_names]
    tail = ["status", "wall_s", "message", "host", "worker"]
    metric_names: list[str] = []
    for r in rows:
        for k in r:
            if k not in fixed and k not in tail and k not in metric_names:
                metric_names.append(k)
    df = pd.DataFrame(rows, columns=[*fixed, *metric_names, *tail])
    return df.set_index("run")


def sweep(
    experiment: "Experiment | str | os.PathLike",
    grid_or_overrides: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]],
    client=None,
    out: str | os.PathLike | None = None,
    set: Mapping[str, Any] | None = None,
    metrics: Mapping[str, str] | None = None,
    runs: str | tuple[int, int] | None = None,
    jobs: int | None = None,
    run_timeout: float | None = None,
    cache: str | os.PathLike | None = None,
    progress: bool = True,
    fresh: bool = False,
) -> pd.DataFrame:
    """Runs every run of ``grid_or_overrides`` and gives the summary DataFrame
    (one row per run: overrides, metrics, status, wall time), every run's
    results written as a Parquet dataset partitioned by run (module docs).

    ``client``: a ``distributed.Client``; each run is then a Dask task. Without
    one the runs go to a local pool of ``jobs`` ``cosim run`` processes at once
    (default: the number of CPUs), as ``cosim sweep`` runs them.
    ``metrics``: ``{name: "final(instance.variable)"}`` besides the experiment's.
    ``runs``: only runs FIRST to LAST (``"0-9"`` or ``(0, 9)``); ``fresh``: run
    again also the runs that finished earlier in ``out``.
    """
    from . import _native, cosim_program

    overrides = plan(grid_or_overrides)
    if not overrides:
        raise ValueError("the sweep has no runs: give a grid with values or a list of overrides")
    if isinstance(experiment, Experiment):
        out = Path(out) if out is not None else Path.cwd() / f"{experiment.file.stem}-sweep"
        out.mkdir(parents=True, exist_ok=True)
        file = experiment.save(out / "experiment.toml")
    else:
        file = Path(experiment).absolute()
        if not file.is_file():
            raise _native.InvalidInput(f"experiment file {file} does not exist")
        out = Path(out) if out is not None else file.with_name(f"{file.stem}-sweep")
        out.mkdir(parents=True, exist_ok=True)
    # Every value checked in the experiment before any run starts: the master
    # loads the experiment with each run's overrides (no instance is made).
    fixed = [set_text(k, v) for k, v in (set or {}).items()]
    names: list[str] = []
    for o in overrides:
        for k in o:
            if k not in names:
                names.append(k)
    tasks = []
    cosim = cosim_program()
    cache_dir = str(cache) if cache is not None else _native.default_cache
    token = hashlib.sha256(f"{file}{time.time_ns()}".encode()).hexdigest()[:8]
    shard = _shard(runs, len(overrides))
    all_sets = {i: fixed + [set_text(k, v) for k, v in overrides[i].items()] for i in shard}
    _native.check(file.read_text(), str(file), [all_sets[i] for i in shard], cache_dir)
    for i in shard:
        sets = all_sets[i]
        tasks.append({"index": i, "sets": sets, "overrides": overrides[i], "experiment": str(file),
                      "out": str(out), "cosim": cosim, "cache": cache_dir, "run_timeout": run_timeout,
                      "metrics": [f"{k}={v}" for k, v in (metrics or {}).items()], "token": token,
                      "sequential": client is not None or (jobs or os.cpu_count() or 1) > 1})
    rows = run_tasks(tasks, _sha256(file), client=client, jobs=jobs, progress=progress, fresh=fresh)
    summary = summary_frame(rows, names)
    write_summary(summary, out)
    return summary


def write_summary(summary: pd.DataFrame, out: Path) -> None:
    """summary.csv and summary.parquet, each through a temporary file."""
    for name, write in (("summary.csv", lambda p: summary.to_csv(p)),
                        ("summary.parquet", lambda p: summary.to_parquet(p))):
        tmp = out / f".{name}.tmp"
        write(tmp)
        os.replace(tmp, out / name)


def sweep_plan(plan_file: str | os.PathLike, scheduler: str | None) -> int:
    """``cosim sweep --dask ADDRESS``: the runs the CLI planned (a JSON file) on
    the Dask scheduler at ``scheduler``; summary.csv as ``cosim sweep`` writes
    it. Returns the exit code (0, or 3 when a run failed)."""
    from distributed import Client

    p = json.loads(Path(plan_file).read_text())
    out = Path(p["out"])
    tasks = []
    for r in p["runs"]:
        tasks.append({"index": r["index"], "replicate": r.get("replicate", 0), "sets": r["sets"],
                      "overrides": r["overrides"], "experiment": p["experiment"], "out": str(out),
                      "cosim": p["cosim"], "cache": p["cache"], "log_level": p.get("log_level", "warn"),
                      "run_timeout": p.get("run_timeout"), "metrics": p.get("metrics", []),
                      "token": p.get("token", "cli")})
    with Client(scheduler or p["scheduler"]) as client:
        rows = run_tasks(tasks, _sha256(Path(p["experiment"])), client=client, fresh=bool(p.get("fresh")))
    summary = summary_frame(rows, list(p.get("override_names", [])))
    # cosim sweep's columns: the metrics it planned, in its order.
    metric_names = p.get("metric_names")
    if metric_names is not None:
        keep = ["replicate", *p.get("override_names", []), *metric_names, "status", "wall_s", "message", "host",
                "worker"]
        summary = summary.reindex(columns=keep)
    write_summary(summary, out)
    failed = int((summary["status"] != "ok").sum())
    print(f"cosim sweep: {len(summary) - failed} of {len(summary)} runs succeeded on Dask ({scheduler or p['scheduler']}); "
          f"summary: {out / 'summary.csv'}", file=sys.stderr)
    return 0 if failed == 0 else 3
