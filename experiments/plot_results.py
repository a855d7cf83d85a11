"""Plots a results CSV written by `cosim run` (header "time [s],name [unit],...").

Columns are grouped into panels by their unit, so forces, moments and
dimensionless activations get their own axes. The PNG is written to a temporary
name and renamed, so an interrupted run never leaves a half-written plot.

    python3 experiments/plot_results.py results/musculotendon_gait_cosim.csv --out results/musculotendon_gait.png
"""

import argparse
import os
from collections import OrderedDict
from pathlib import Path

from cosim_results import read_results, split_unit


def read(path):
    columns, units = read_results(path)
    header = [f"{n} [{u}]" if u != "1" or n == "time" else n for n, u in units.items()]
    return header, [list(c) for c in columns.values()]


split = split_unit


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv")
    p.add_argument("--out", required=True)
    p.add_argument("--title", default=None)
    args = p.parse_args()
    header, columns = read(args.csv)
    time = columns[0]
    panels = OrderedDict()
    for name, values in zip(header[1:], columns[1:]):
        label, unit = split(name)
        panels.setdefault(unit, []).append((label, values))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.8 * len(panels)), sharex=True, squeeze=False)
    for ax, (unit, series) in zip(axes[:, 0], panels.items()):
        for label, values in series:
            ax.plot(time, values, label=label)
        ax.set_ylabel(unit if unit != "1" else "(dimensionless)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(args.title or Path(args.csv).stem)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".partial" + out.suffix)
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
