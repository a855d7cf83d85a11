"""The Experiment builder: an experiment file's content, built in Python.

The same model as the Rust ``Experiment`` builder and the TOML files of
docs/experiment-format.md: instances (FMU and start values), connections,
sources, the record, metrics, and any other top-level section by keyword. An
``Experiment`` becomes TOML text (``to_toml``), which the master reads exactly as
it reads a file, so its checks and messages are the file's.
"""

from __future__ import annotations

import copy
import numbers
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import tomli_w


class Experiment:
    """An experiment: ``Experiment(stop=0.2, step=1e-4)`` then the builder methods.

    Relative paths (FMUs, tables, the output) start in ``base_dir`` (the current
    folder when not given), as a file's start in its folder.
    """

    def __init__(
        self,
        stop: float,
        step: float,
        start: float = 0.0,
        name: str | None = None,
        algorithm: str | None = None,
        base_dir: str | os.PathLike | None = None,
        **top_level: Any,
    ):
        self.base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
        self._top: dict[str, Any] = {"start": float(start), "stop": float(stop), "step": float(step)}
        if name is not None:
            self._top["name"] = name
        if algorithm is not None:
            self._top["algorithm"] = algorithm
        self._top.update(top_level)
        self._instances: dict[str, dict[str, Any]] = {}
        self._connections: list[dict[str, Any]] = []
        self._sources: list[dict[str, Any]] = []
        self._record: dict[str, Any] = {}
        self._metrics: dict[str, str] = {}
        self._sections: dict[str, Any] = {}

    def instance(self, name: str, fmu: str | os.PathLike, parameters: Mapping[str, Any] | None = None, **options: Any) -> "Experiment":
        """An FMU instance with start values (``parameters``) and instance options
        (``isolation="process"``, ``hardware=True``, ...)."""
        spec: dict[str, Any] = {"fmu": os.fspath(fmu), **options}
        if parameters:
            spec["parameters"] = dict(parameters)
        self._instances[name] = spec
        return self

    def parameter(self, name: str, value: Any) -> "Experiment":
        """A start value, ``instance.variable``."""
        instance, _, variable = name.partition(".")
        if instance not in self._instances or not variable:
            known = ", ".join(self._instances) or "none yet"
            raise ValueError(f"parameter {name!r}: expected '<instance>.<variable>' of an instance added first (instances: {known})")
        self._instances[instance].setdefault("parameters", {})[variable] = value
        return self

    def connect(self, source: str, to: str, **options: Any) -> "Experiment":
        """An output to an input (``factor``, ``offset`` as in the file)."""
        self._connections.append({"from": source, "to": to, **options})
        return self

    def source(self, input: str, kind: str, /, **signal: Any) -> "Experiment":
        """A signal to an input: ``source("jumper.u_hip", "step", t0=0.05, after=1.0)``
        (a ramp's ``from`` is a Python keyword: ``**{"from": 1.0, "to": 3.0}``)."""
        self._sources.append({"to": input, "signal": {"kind": kind, **signal}})
        return self

    def record(self, *variables: str | Iterable[str], output: str | None = None, decimation: int | None = None) -> "Experiment":
        """The variables to record (names or glob patterns)."""
        names: list[str] = []
        for v in variables:
            names.extend([v] if isinstance(v, str) else list(v))
        if names:
            self._record.setdefault("variables", []).extend(names)
        if output is not None:
            self._record["output"] = output
        if decimation is not None:
            self._record["decimation"] = int(decimation)
        return self

    def metric(self, name: str, definition: str) -> "Experiment":
        """A metric of the run: ``metric("height", "final(jumper.jump.height)")``."""
        self._metrics[name] = definition
        return self

    def section(self, name: str, table: Mapping[str, Any]) -> "Experiment":
        """Any other section of the file (``realtime``, ``algorithm_options``, ...)."""
        self._sections[name] = dict(table)
        return self

    def to_dict(self, absolute: bool = False) -> dict[str, Any]:
        """The file's tables; with ``absolute``, relative paths made absolute from
        ``base_dir`` (so the text can be read from anywhere)."""
        d: dict[str, Any] = dict(self._top)
        instances = copy.deepcopy(self._instances)
        sources = copy.deepcopy(self._sources)
        record = copy.deepcopy(self._record)
        if absolute:
            for spec in instances.values():
                spec["fmu"] = self._absolute(spec["fmu"])
            for s in sources:
                if "file" in s["signal"]:
                    s["signal"]["file"] = self._absolute(s["signal"]["file"])
            if "output" in record:
                record["output"] = self._absolute(record["output"])
        if instances:
            d["instances"] = instances
        if self._connections:
            d["connections"] = copy.deepcopy(self._connections)
        if sources:
            d["sources"] = sources
        if record:
            d["record"] = record
        if self._metrics:
            d["metrics"] = dict(self._metrics)
        d.update(copy.deepcopy(self._sections))
        return d

    def _absolute(self, path: str) -> str:
        p = Path(path)
        return str(p if p.is_absolute() else (self.base_dir / p).resolve())

    def to_toml(self, absolute: bool = False) -> str:
        """The experiment as the text of an experiment file."""
        return tomli_w.dumps(self.to_dict(absolute=absolute))

    def save(self, path: str | os.PathLike) -> Path:
        """Writes it as an experiment file; relative paths made absolute, so the
        file runs wherever it is (``cosim run path``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_toml(absolute=True))
        return path

    @property
    def file(self) -> Path:
        """The file its text is read as: a name in ``base_dir`` (for messages and
        relative paths; it need not exist)."""
        return self.base_dir / f"{self._top.get('name', 'experiment')}.toml"

    def __repr__(self) -> str:
        return (f"Experiment({self._top.get('name', 'experiment')!r}: {len(self._instances)} instances, "
                f"{len(self._connections)} connections, {len(self._sources)} sources)")


def source_text(experiment: "Experiment | str | os.PathLike") -> tuple[str, Path]:
    """The TOML text of an experiment (a file's, or an Experiment's) and the file
    it is read as."""
    if isinstance(experiment, Experiment):
        return experiment.to_toml(), experiment.file
    path = Path(experiment)
    if path.suffix.lower() in (".ssp", ".ssd") or (path / "SystemStructure.ssd").is_file():
        # An SSP: read by the master itself (cosim-ssp), not as TOML text.
        return "", path.absolute()
    try:
        return path.read_text(), path.absolute()
    except OSError as e:
        from ._native import InvalidInput

        raise InvalidInput(f"cannot read experiment file {path}: {e.strerror}") from None


def set_text(name: str, value: Any) -> str:
    """A ``--set NAME=VALUE`` text: Strings quoted (so "42" stays a String).
    NumPy scalars count as the Python numbers they are (``np.linspace`` grids)."""
    if isinstance(value, (bool, np.bool_)):
        v = "true" if value else "false"
    elif isinstance(value, numbers.Integral):
        v = str(int(value))
    elif isinstance(value, numbers.Real):
        v = repr(float(value))
    elif isinstance(value, str):
        v = tomli_w.dumps({"v": value}).split("=", 1)[1].strip()
    else:
        raise TypeError(f"{name}: cannot set a {type(value).__name__}; give a bool, int, float or str")
    return f"{name}={v}"
