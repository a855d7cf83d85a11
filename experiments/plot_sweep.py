"""Overlays the runs of a `cosim sweep`: one panel per requested quantity, one line
per run, labelled by the swept values from summary.csv.

    python3 experiments/plot_sweep.py results/jump-sweep --out results/jump-com.png \
        --column jumper.com.z --column jumper.com.ballistic_apex --label ground.preset=rubber,cardboard,foam,turf,sponge

A column may be a sum: "jumper.energy.kinetic+jumper.energy.potential". The PNG is
written to a temporary name and renamed.
"""

import argparse
import os
from pathlib import Path

from cosim_results import read_results, read_summary


def read(path):
    return read_results(path)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sweep")
    p.add_argument("--out", required=True)
    p.add_argument("--column", action="append", required=True)
    p.add_argument("--label", default=None, help="name=a,b,c: names for the values of a swept variable")
    p.add_argument("--title", default=None)
    args = p.parse_args()
    sweep = Path(args.sweep)
    summary = read_summary(sweep)
    names = {}
    if args.label:
        key, values = args.label.split("=", 1)
        names = {str(i): v for i, v in enumerate(values.split(","))}

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(args.column), 1, figsize=(8, 3 * len(args.column)), sharex=True, squeeze=False)
    for ax, col in zip(axes[:, 0], args.column):
        unit = "1"
        for run in summary:
            if run["status"] != "ok":
                continue
            data, units = read(sweep / f"run-{int(run['run']):04d}.csv")
            parts = col.split("+")
            values = [sum(v) for v in zip(*(data[p] for p in parts))]
            unit = units[parts[0]]
            if args.label:
                key = args.label.split("=", 1)[0]
                label = names.get(run[key], f"{key}={run[key]}")
            else:
                label = f"run {run['run']}"
            ax.plot(data["time"], values, label=label)
        ax.set_ylabel(f"{col} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(args.title or sweep.name)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".partial" + out.suffix)
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
