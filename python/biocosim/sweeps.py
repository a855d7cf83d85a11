"""Sweeps: many runs of one experiment, on a Dask cluster or in local processes.

Each run is one ``cosim run`` process (the program installed with this
package), as ``cosim sweep`` runs them: an FMU that crashes or hangs loses only
its run, which is reported as failed with the reason. On Dask each run is a
task; a task runs its ``cosim run`` process on whichever worker has it, and the
process dies with that worker (PR_SET_PDEATHSIG, which ``cosim`` sets itself when
``COSIM_DIE_WITH_PARENT`` names its parent), so a killed worker's runs are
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
overrides and the same files: the experiment, the files it extends, the FMUs,
the input tables, by their SHA-256; its partition is there) is not run again: a
sweep that stopped goes on where it stopped. ``runs=(a, b)`` (or ``"a-b"``)
runs only runs a to b: shards of one sweep. The summary has a row for every
run (those not run say so).
"""

from __future__ import annotations

import concurrent.futures
import csv
import hashlib
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

try:  # at import, so that a worker warmed up by importing this module has it
    import pyarrow  # noqa: F401
    import pyarrow.csv  # noqa: F401
    import pyarrow.parquet  # noqa: F401
except ImportError:  # the Parquet results need it: pip install pyarrow
    pass

from .experiment import Experiment, set_text, source_text

# The results' Parquet dataset, in the sweep's folder.
DATASET = "results.parquet"


# The `cosim run` processes running now (a local pool's, or a Dask worker's), so
# that Ctrl-C can end them.
_children: set = set()
_children_lock = threading.Lock()


def _kill_children() -> None:
    with _children_lock:
        for child in list(_children):
            if child.poll() is None:
                child.kill()


def _strip_unit(header: str) -> tuple[str, str | None]:
    name, sep, rest = header.partition(" [")
    return (name, rest[:-1]) if sep and rest.endswith("]") else (header, None)


def _read_table(path: str | os.PathLike, strings: Iterable[str] = ()):
    """A results file as a pyarrow Table with the plain names, and the units by
    name. Every column is float64 but the String variables named in ``strings``
    (text), whatever a file's values look like, so the results of every run of a
    sweep have one schema."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    with open(path, newline="") as f:
        header = next(csv.reader(f), [])
    names, units = zip(*(_strip_unit(c) for c in header)) if header else ((), ())
    text = set(strings)
    types = {h: (pa.string() if n in text else pa.float64()) for h, n in zip(header, names)}
    # pyarrow's reader rounds every number correctly (pandas' own C reader may
    # be one unit in the last place off); the types are given, not guessed; one
    # thread (the runs of a sweep share the CPUs already).
    table = pacsv.read_csv(path, read_options=pacsv.ReadOptions(use_threads=False),
                           convert_options=pacsv.ConvertOptions(column_types=types, strings_can_be_null=False))
    names = ["time", *names[1:]] if names else []
    table = table.rename_columns(names)
    return table, {n: u for n, u in zip(names[1:], units[1:]) if u}


def read_results_csv(path: str | os.PathLike, strings: Iterable[str] = ()) -> pd.DataFrame:
    """A results file of ``cosim run`` as a DataFrame: plain names as columns, the
    time as index, units in ``attrs["units"]``; numbers read back exactly (the
    file holds each one's shortest round-trip text); String variables named in
    ``strings`` as text, every other column float64."""
    table, units = _read_table(path, strings)
    df = table.to_pandas()
    if len(df.columns):
        df = df.set_index("time")
    df.attrs["units"] = units
    return df


def write_partition(results: str | os.PathLike, out: Path, index: int, strings: Iterable[str] = ()) -> Path:
    """One run's results file as its partition of the dataset (CSV to Parquet,
    no DataFrame between), written whole or not at all (a temporary file, then a
    rename)."""
    import pyarrow.parquet as pq

    table, units = _read_table(results, strings)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"biocosim.units": json.dumps(units).encode()})
    folder = out / DATASET / f"run={index:04d}"
    folder.mkdir(parents=True, exist_ok=True)
    final = folder / "part-0.parquet"
    tmp = folder / f".part-0.{os.getpid()}.{time.monotonic_ns()}.tmp"
    # Dictionary encoding pays for texts only (trying it on every float column
    # costs a third of the write).
    pq.write_table(table, tmp, use_dictionary=[n for n in table.column_names if n in set(strings)])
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
    if int(task.get("write_every", 1)) > 1:
        # cosim sweep's rows per millisecond of model time (the metrics see them all).
        cmd += ["--write-every", str(int(task["write_every"]))]
    cmd += ["--output", str(base) + ".csv", "--summary-json", str(base) + ".json", "--quiet"]
    # What an earlier run left is not this run's: a run that ends without writing
    # its summary or results must not look finished.
    partition = out / DATASET / f"run={index:04d}" / "part-0.parquet"
    for stale in (Path(str(base) + ".json"), partition):
        stale.unlink(missing_ok=True)
    started = time.monotonic()
    status, message = "ok", ""
    # The run's process ends with this one (PR_SET_PDEATHSIG, set by cosim
    # itself): a killed Dask worker leaves no run behind writing its files.
    env = {**os.environ, "COSIM_DIE_WITH_PARENT": str(os.getpid())}
    with open(str(base) + ".log", "w") as log:
        child = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log, env=env)
        with _children_lock:
            _children.add(child)
        try:
            code = child.wait(timeout=task.get("run_timeout"))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
            code = None
            status, message = "failed", f"timed out: still running after {task['run_timeout']} s (run_timeout), its process was stopped"
        finally:
            with _children_lock:
                _children.discard(child)
    wall = time.monotonic() - started
    last = ""
    try:
        lines = [l for l in Path(str(base) + ".log").read_text().splitlines() if l.strip()]
        last = lines[-1] if lines else ""
    except OSError:
        pass
    if code is not None and code < 0:
        # As cosim sweep says it.
        name = signal.Signals(-code).name if -code in signal.valid_signals() else None
        what = f"signal {-code} ({name})" if name else f"signal {-code}"
        status, message = "failed", f"the worker was killed by {what} (a crash in an FMU?): {last}"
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
    results = Path(str(base) + ".csv")
    if results.is_file() and task.get("parquet", True):
        try:
            write_partition(results, out, index, task.get("strings", ()))
        except Exception as e:  # a results file that cannot be read: say so
            if status == "ok":
                status, message = "failed", f"reading {results}: {e}"
    try:  # the Dask worker that ran it (none in the local pool)
        from distributed import get_worker

        worker = get_worker().address
    except (ImportError, ValueError):
        worker = ""
    row = {"run": index, "replicate": task.get("replicate", 0), **task.get("overrides", {}), **metrics,
           "status": status, "wall_s": round(wall, 3), "message": message, "host": socket.gethostname(),
           "worker": worker}
    return row


def _identities(prov: Mapping[str, Any], key: str, fields: tuple[str, ...]) -> list[tuple]:
    return [tuple(e.get(f) for f in fields) for e in prov.get(key) or []]


def same_inputs(prov: Mapping[str, Any], identity: Mapping[str, Any]) -> bool:
    """Whether a run's provenance names the program (commit, version) and the files
    of ``identity`` (this sweep's: the experiment, the files it extends, the FMUs,
    the input tables) with the same SHA-256."""
    sha = (identity.get("experiment") or {}).get("sha256")
    # The program too: another master may give other numbers.
    same_program = (prov.get("commit"), prov.get("cosim_version")) == (identity.get("commit"),
                                                                      identity.get("cosim_version"))
    return (same_program and sha is not None and (prov.get("experiment") or {}).get("sha256") == sha
            and _identities(prov, "extends", ("file", "sha256")) == _identities(identity, "extends", ("file", "sha256"))
            and _identities(prov, "fmus", ("instance", "sha256")) == _identities(identity, "fmus", ("instance", "sha256"))
            and _identities(prov, "inputs", ("file", "sha256")) == _identities(identity, "inputs", ("file", "sha256")))


def finished_row(task: Mapping[str, Any], identity: Mapping[str, Any]) -> dict | None:
    """The row of a run already finished in the output with the same inputs: its
    summary says ok, with the same overrides, the same files (``same_inputs``)
    and every metric asked for; its partition is there."""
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
    if not summary.get("ok") or prov.get("overrides") != list(task["sets"]) or not same_inputs(prov, identity):
        return None
    got = summary.get("metrics", {})
    if any(m.split("=", 1)[0] not in got for m in task.get("metrics", [])):
        return None
    metrics = {k: float(v) if v is not None else float("nan") for k, v in got.items()}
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
    if first >= total:
        raise ValueError(f"runs {first}-{last}: the sweep has runs 0 to {total - 1}")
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


def _failed_row(t: Mapping[str, Any], message: str) -> dict:
    return {"run": t["index"], "replicate": t.get("replicate", 0), **t.get("overrides", {}),
            "status": "failed", "wall_s": float("nan"), "message": message, "host": "", "worker": ""}


def run_tasks(tasks: list[dict], identity: Mapping[str, Any], client=None, jobs: int | None = None,
              progress: bool = True, fresh: bool = False) -> dict[int, dict]:
    """Runs the tasks (skipping those finished earlier, unless ``fresh``); their
    rows by run. On Ctrl-C the runs going on are stopped and ``Interrupted`` is
    raised carrying the rows so far."""
    rows: dict[int, dict] = {}
    todo = []
    for t in tasks:
        kept = None if fresh else finished_row(t, identity)
        if kept is not None:
            rows[t["index"]] = kept
        else:
            todo.append(t)
    bar = _Progress(len(todo)) if progress and todo else None
    if client is not None:
        from distributed import as_completed

        futures = client.map(run_one, todo, key=[f"biocosim-run-{t['token']}-{t['index']:04d}" for t in todo],
                             pure=False)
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
        try:
            for future in as_completed(futures):
                t = task_of[future.key]
                try:
                    row = future.result()
                except Exception as e:  # KilledWorker past allowed-failures, a lost task
                    row = _failed_row(t, f"{type(e).__name__}: {e} (the Dask task did not complete)")
                rows[t["index"]] = row
                if bar:
                    bar.update(row)
        except KeyboardInterrupt:
            client.cancel(futures)
            raise Interrupted(rows) from None
    else:
        n = jobs or os.cpu_count() or 1
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=n)
        try:
            futures = {pool.submit(run_one, t): t for t in todo}
            for future in concurrent.futures.as_completed(futures):
                t = futures[future]
                try:
                    row = future.result()
                except Exception as e:  # the run could not even start: its row says why
                    row = _failed_row(t, f"{type(e).__name__}: {e}")
                rows[t["index"]] = row
                if bar:
                    bar.update(row)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            _kill_children()
            pool.shutdown(wait=True)
            raise Interrupted(rows) from None
        pool.shutdown(wait=True)
    return rows


class Interrupted(KeyboardInterrupt):
    """Ctrl-C in a sweep: the runs going on were stopped; ``rows`` holds those that
    ended (the summary written has them)."""

    def __init__(self, rows: dict[int, dict]):
        super().__init__("sweep interrupted")
        self.rows = rows


def all_rows(tasks: list[dict], rows: dict[int, dict], identity: Mapping[str, Any]) -> list[dict]:
    """A row for every run of the sweep: those run now, those finished earlier
    in the output (also by another shard, meanwhile), the rest "not run"."""
    out = []
    for t in tasks:
        row = rows.get(t["index"]) or finished_row(t, identity)
        if row is None:
            row = {"run": t["index"], "replicate": t.get("replicate", 0), **t.get("overrides", {}),
                   "status": "not run", "wall_s": float("nan"), "message": "", "host": "", "worker": ""}
        out.append(row)
    return out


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
        if not file.exists():
            raise _native.InvalidInput(f"experiment file {file} does not exist")
        out = Path(out) if out is not None else file.with_name(f"{file.stem}-sweep")
        out.mkdir(parents=True, exist_ok=True)
    fixed = [set_text(k, v) for k, v in (set or {}).items()]
    names: list[str] = []
    for o in overrides:
        for k in o:
            if k not in names:
                names.append(k)
    extra = [(k, v) for k, v in (metrics or {}).items()]
    shard = _shard(runs, len(overrides))
    all_sets = [fixed + [set_text(k, v) for k, v in o.items()] for o in overrides]
    cache_dir = str(cache) if cache is not None else _native.default_cache
    # Every value (and metric) checked in the experiment before any run starts:
    # the master loads it with each run's overrides (no instance is made).
    # An experiment file's text, or an SSP (read by the master itself).
    text, _ = source_text(file)
    identity, strings = _native.check(text, str(file), all_sets, cache_dir, extra)
    identity = json.loads(identity)
    cosim = cosim_program()
    token = hashlib.sha256(f"{file}{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:12]
    tasks = [{"index": i, "sets": all_sets[i], "overrides": overrides[i], "experiment": str(file),
              "out": str(out), "cosim": cosim, "cache": cache_dir, "run_timeout": run_timeout,
              "metrics": [f"{k}={v}" for k, v in extra], "token": token, "strings": strings,
              "sequential": client is not None or (jobs or os.cpu_count() or 1) > 1}
             for i in range(len(overrides))]
    try:
        rows = run_tasks([tasks[i] for i in shard], identity, client=client, jobs=jobs, progress=progress,
                         fresh=fresh)
    except Interrupted as e:
        write_summary(summary_frame(all_rows(tasks, e.rows, identity), names), out)
        raise
    summary = summary_frame(all_rows(tasks, rows, identity), names)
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
    the Dask scheduler at ``scheduler``; summary.csv with the columns of ``cosim
    sweep``'s. Returns the exit code (0, or 3 when a run failed)."""
    from distributed import Client

    from . import _native

    p = json.loads(Path(plan_file).read_text())
    out = Path(p["out"])
    file = Path(p["experiment"])
    extra = [tuple(m.split("=", 1)) for m in p.get("metrics", [])]
    identity, strings = _native.check(file.read_text(), str(file), [r["sets"] for r in p["runs"]], p["cache"],
                                      extra)
    identity = json.loads(identity)
    tasks = []
    for r in p["runs"]:
        tasks.append({"index": r["index"], "replicate": r.get("replicate", 0), "sets": r["sets"],
                      "overrides": r["overrides"], "experiment": str(file), "out": str(out),
                      "cosim": p["cosim"], "cache": p["cache"], "log_level": p.get("log_level", "warn"),
                      "run_timeout": p.get("run_timeout"), "metrics": p.get("metrics", []),
                      "token": p.get("token", "cli"), "strings": strings, "in_shard": r.get("in_shard", True),
                      "write_every": p.get("write_every", 1)})
    names = list(p.get("override_names", []))

    def frame(rows):
        summary = summary_frame(all_rows(tasks, rows, identity), names)
        # cosim sweep's columns: the metrics it planned, in its order.
        metric_names = p.get("metric_names")
        if metric_names is not None:
            keep = ["replicate", *names, *metric_names, "status", "wall_s", "message", "host", "worker"]
            summary = summary.reindex(columns=keep)
        return summary

    with Client(scheduler or p["scheduler"]) as client:
        try:
            rows = run_tasks([t for t in tasks if t["in_shard"]], identity, client=client,
                             fresh=bool(p.get("fresh")))
        except Interrupted as e:
            write_summary(frame(e.rows), out)
            raise
    summary = frame(rows)
    write_summary(summary, out)
    failed = int((summary["status"] == "failed").sum())
    ran = int((summary["status"] != "not run").sum())
    print(f"cosim sweep: {ran - failed} of {ran} runs succeeded on Dask ({scheduler or p['scheduler']}); "
          f"summary: {out / 'summary.csv'}", file=sys.stderr)
    return 0 if failed == 0 else 3
