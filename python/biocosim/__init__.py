"""biocosim: the bio-robotics co-simulation master (cosim) from Python.

* ``run(experiment, set={...}, stop=None)`` runs an experiment (a TOML file's
  path, or an ``Experiment`` built here) and gives its results as a pandas
  DataFrame: the time as index, one column per recorded variable, the units in
  ``df.attrs["units"]`` and the run summary in ``df.attrs["summary"]``;
* ``Session`` steps a run by hand (a notebook): ``step``, ``step_until``,
  ``get``/``set`` by name, ``results()``;
* ``inspect(fmu)`` gives an FMU's variables as a DataFrame;
* ``sweep(experiment, grid_or_overrides, client=None)`` runs many runs, on a Dask
  cluster when given a client (``biocosim.sweep``'s documentation).

The master runs in Rust with the GIL released; Ctrl-C stops it (a ``run``
ends as interrupted with its rows kept, a ``step_until`` between two steps).
Errors are ``CosimError``s carrying the master's message: ``InvalidInput``
(the experiment, an FMU, a name; nothing ran), ``RunFailed`` (it ran and
failed: ``.results`` holds the rows so far, ``.summary`` the summary), and of
those ``FmuCrashed`` and ``StepTimeout`` for an isolated instance.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import sysconfig
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd

from . import _native
from ._native import CosimError, FmuCrashed, InvalidInput, RunFailed, StepTimeout
from .experiment import Experiment, set_text, source_text

__version__ = _native.__version__
__all__ = [
    "run",
    "Session",
    "inspect",
    "sweep",
    "Experiment",
    "CosimError",
    "InvalidInput",
    "RunFailed",
    "FmuCrashed",
    "StepTimeout",
    "cosim_program",
]


def cosim_program() -> str:
    """The cosim program installed with this package (``$COSIM`` if set): sweeps
    run each run in a ``cosim run`` process of it, isolated instances in its
    ``cosim fmu-worker``."""
    env = os.environ.get("COSIM")
    if env:
        return env
    here = Path(sysconfig.get_path("scripts")) / "cosim"
    if here.is_file():
        return str(here)
    beside = Path(sys.executable).parent / "cosim"
    if beside.is_file():
        return str(beside)
    found = shutil.which("cosim")
    if found:
        return found
    raise CosimError(
        "the cosim program is not installed beside this Python (it comes with the biocosim wheel "
        "built by scripts/setup.sh); set COSIM to its path"
    )


def _worker_env() -> None:
    # An isolated instance's worker is the cosim program, not this Python.
    if "COSIM_FMU_WORKER" not in os.environ:
        try:
            os.environ["COSIM_FMU_WORKER"] = cosim_program()
        except CosimError:
            pass  # the master says so if an instance asks for isolation


def _sets(set: Mapping[str, Any] | Iterable[str] | None) -> list[str]:
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [set_text(k, v) for k, v in set.items()]
    return [str(s) for s in set]


def _frame(table) -> pd.DataFrame:
    names, units, strings, times, data = table
    t = np.frombuffer(times, dtype=np.float64)
    values = np.frombuffer(data, dtype=np.float64).reshape(len(names), len(t)) if names else np.empty((0, len(t)))
    columns: dict[str, Any] = {}
    for k, name in enumerate(names):
        if strings[k] is not None:
            texts = strings[k]
            columns[name] = pd.array([texts[int(c)] if 0 <= c < len(texts) else None for c in values[k]], dtype=object)
        else:
            columns[name] = values[k].copy()
    df = pd.DataFrame(columns, index=pd.Index(t.copy(), name="time"))
    df.attrs["units"] = {n: u for n, u in zip(names, units) if u}
    return df


class Session:
    """A run stepped by hand.

    ``Session(experiment, set={...})`` loads the FMUs and makes the instances;
    ``initialize()`` (or the first ``step``) runs the FMI initialization. Use it
    as a context manager, or call ``close()``, to free the instances.
    """

    def __init__(
        self,
        experiment: "Experiment | str | os.PathLike",
        set: Mapping[str, Any] | Iterable[str] | None = None,
        stop: float | None = None,
        record: Iterable[str] | None = None,
        output: str | os.PathLike | None = None,
        replay: Mapping[str, str | os.PathLike] | None = None,
        input: str | os.PathLike | None = None,
        isolate: bool = False,
        cache: str | os.PathLike | None = None,
    ):
        _worker_env()
        text, file = source_text(experiment)
        sets = _sets(set)
        if stop is not None:
            sets.append(f"stop={float(stop)!r}")
        self._run = _native.Run(
            text,
            str(file),
            sets,
            str(cache) if cache is not None else _native.default_cache,
            record=list(record) if record is not None else None,
            output=os.fspath(output) if output is not None else None,
            replays=[(k, os.fspath(v)) for k, v in (replay or {}).items()],
            input=os.fspath(input) if input is not None else None,
            isolate=isolate,
        )
        self.summary: dict | None = None

    def initialize(self) -> None:
        self._run.initialize()

    def step(self) -> None:
        """One communication step."""
        self._run.step()

    def step_until(self, t: float) -> None:
        """Steps until the time reaches ``t`` (s) or the run its stop."""
        self._run.step_until(float(t))

    @property
    def time(self) -> float:
        return self._run.time()

    @property
    def done(self) -> bool:
        return self._run.is_done()

    def get(self, name: str) -> Any:
        """A variable's value, ``instance.variable``."""
        return self._run.get(name)

    def set(self, name: str, value: Any) -> None:
        """A start value before initialization; an input or tunable parameter after."""
        if isinstance(value, np.generic):
            value = value.item()  # a NumPy scalar as the Python value it holds
        self._run.set(name, value)

    __getitem__ = get
    __setitem__ = set

    def results(self) -> pd.DataFrame:
        """The recorded rows so far."""
        df = _frame(self._run.results())
        if self.summary is not None:
            df.attrs["summary"] = self.summary
        return df

    def run(self) -> pd.DataFrame:
        """The remaining steps; the results."""
        self.summary = self._ended(self._run.run)
        return self.results()

    def finish(self) -> dict:
        """Ends a run stepped by hand; its summary."""
        self.summary = self._ended(self._run.finish)
        return self.summary

    def _ended(self, call) -> dict:
        try:
            return json.loads(call())
        except RunFailed as e:
            summary = self._run.summary()
            e.summary = json.loads(summary) if summary else None
            e.results = _frame(self._run.results())
            raise
        except KeyboardInterrupt as e:
            e.results = _frame(self._run.results())
            raise

    def close(self) -> None:
        """Frees the instances (a hardware adapter says bye)."""
        self._run.close()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run(
    experiment: "Experiment | str | os.PathLike",
    set: Mapping[str, Any] | Iterable[str] | None = None,
    stop: float | None = None,
    record: Iterable[str] | None = None,
    output: str | os.PathLike | None = None,
    replay: Mapping[str, str | os.PathLike] | None = None,
    input: str | os.PathLike | None = None,
    isolate: bool = False,
    cache: str | os.PathLike | None = None,
) -> pd.DataFrame:
    """Runs an experiment to its end; its results as a DataFrame.

    ``set``: start values and times (``{"ground.preset": 2, "stop": 0.1}``, or
    ``--set`` texts); ``record``: variables instead of the experiment's;
    ``output``: also write the results file as ``cosim run`` does (CSV and its
    provenance); ``replay``: ``{instance: recording}``; ``input``: a CSV table
    driving inputs (fmpy's layout); ``isolate``: every FMU in a worker process.
    """
    with Session(experiment, set=set, stop=stop, record=record, output=output, replay=replay,
                 input=input, isolate=isolate, cache=cache) as s:
        return s.run()


def inspect(fmu: str | os.PathLike, cache: str | os.PathLike | None = None) -> pd.DataFrame:
    """An FMU's variables, one row each in the file's order."""
    rows = _native.inspect(os.fspath(fmu), str(cache) if cache is not None else _native.default_cache)
    columns = ["name", "value_reference", "causality", "variability", "type", "start", "unit", "description"]
    return pd.DataFrame(rows, columns=columns)


def sweep(*args, **kwargs):
    """Runs many runs of an experiment; see ``biocosim.sweeps.sweep``."""
    from .sweeps import sweep as _sweep

    return _sweep(*args, **kwargs)
