"""The swim experiment's report: the sweeps of `experiments/swim.toml` (four feet x
three trials) and `experiments/swim_partial.toml` (four muscle models on the natural
foot x three trials), averaged per group, as tables and figures.

    cosim sweep experiments/swim.toml --out results/swim-sweep
    cosim sweep experiments/swim_partial.toml --out results/swim-partial
    python3 experiments/swim_report.py results/swim-sweep --partial results/swim-partial --out results/swim

writes
  <out>-summary.csv  one row per foot, then one per muscle model: mean and SD over the
                     trials of the summary over the period of active muscle force
                     (computed inside the frog FMU, see fmus/frog/README.md): muscle
                     impulse (N s), peak shortening velocity (Lo/s), net muscle work
                     (J/kg muscle), thrust impulse (mN s), peak swimming velocity
                     (m/s), distance travelled (mm), muscle-propulsive efficiency;
                     and the stop's share of the muscle work over the whole run (%,
                     -water.energy.stop_work / frog.muscle.work)
  <out>-summary.md   the same as Markdown tables (printed too)
  <out>-feet.png     muscle force, shortening velocity, thrust and body velocity vs
                     time, the four feet
  <out>-gains.png    the FL and FV gains and their ratio FL/FV vs time, the four feet
  <out>-partial.png  muscle force, shortening velocity, thrust and body velocity vs
                     time, the four muscle models on the natural foot

Curves are the trial mean after resampling every trial to a common time base, with a
band of one standard deviation. Every file is written to a temporary name and
renamed, so a reader never sees half of one.
"""

import argparse
import csv
import math
from collections import OrderedDict
from pathlib import Path

import numpy as np

from cosim_results import group_runs, read_results, read_summary, replace_into

FEET = ["AR 0.74", "AR 1.4 (natural)", "AR 2.9", "AR 4.9"]
MODELS = ["A*FV*FL (full)", "A only", "A*FL", "A*FV"]
FOOT_GROUP = "water.foot.preset"
MODEL_GROUP = "frog.muscle.model"

# (column in summary.csv, heading, factor from the SI value)
METRICS = [
    ("muscle_impulse_N_s", "muscle impulse (N s)", 1.0),
    ("peak_shortening_velocity_Lo_s", "peak shortening velocity (Lo/s)", 1.0),
    ("net_work_J_kg", "net muscle work (J/kg)", 1.0),
    ("thrust_impulse_N_s", "thrust impulse (mN s)", 1e3),
    ("peak_velocity_m_s", "peak velocity (m/s)", 1.0),
    ("distance_m", "distance (mm)", 1e3),
    ("efficiency", "efficiency", 1.0),
    ("stop_share", "stop's share of the muscle work (%)", 100.0),
]


def metric_value(run, col):
    """A metric of one run from summary.csv, SI; the stop's share derived from two."""
    if col == "stop_share":
        stop, work = run.get("stop_work_J", ""), run.get("muscle_work_J", "")
        if stop == "" or work == "" or float(work) == 0.0:
            return None
        return -float(stop) / float(work)
    x = run.get(col, "")
    return None if x == "" else float(x)


def read_run(path):
    return read_results(path)[0]


def groups(sweep, group):
    return group_runs(read_summary(sweep), group)


def labeller(names, group):
    def label(value):
        i = int(float(value))
        return names[i] if 0 <= i < len(names) else f"{group}={value}"
    return label


def table(by, label):
    rows = []
    for value, runs in by.items():
        ok = [r for r in runs if r["status"] == "ok"]
        row = OrderedDict(group=label(value), trials=len(ok), failed=len(runs) - len(ok))
        for col, _, factor in METRICS:
            xs = np.array([metric_value(r, col) * factor for r in ok if metric_value(r, col) is not None])
            row[col] = (xs.mean(), xs.std(ddof=1) if len(xs) > 1 else 0.0) if len(xs) else (math.nan, math.nan)
        rows.append(row)
    return rows


def write_tables(sections, out):
    csv_path = out.with_name(out.name + "-summary.csv")
    md_path = out.with_name(out.name + "-summary.md")

    def write_csv(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["section", "group", "trials", "failed"]
                       + [f"{h}{s}" for _, h, _ in METRICS for s in (" mean", " sd")])
            for title, rows in sections:
                for r in rows:
                    w.writerow([title, r["group"], r["trials"], r["failed"]]
                               + [f"{x:.6g}" for col, _, _ in METRICS for x in r[col]])

    replace_into(csv_path, write_csv)
    lines = []
    for title, rows in sections:
        lines += [f"### {title}", "", "| | trials | " + " | ".join(h for _, h, _ in METRICS) + " |",
                  "|---|---|" + "---|" * len(METRICS)]
        for r in rows:
            cells = [f"{r[c][0]:.4g} ± {r[c][1]:.2g}" for c, _, _ in METRICS]
            lines.append(f"| {r['group']} | {r['trials']} | " + " | ".join(cells) + " |")
        lines.append("")
    text = "\n".join(lines)
    replace_into(md_path, lambda tmp: Path(tmp).write_text(text))
    print(text)
    print(f"wrote {csv_path}\nwrote {md_path}")


def mean_curves(sweep, runs, columns):
    data = [read_run(sweep / f"run-{int(r['run']):04d}.csv") for r in runs if r["status"] == "ok"]
    if not data:
        return None, {}
    t0 = max(d["time"][0] for d in data)
    t1 = min(d["time"][-1] for d in data)
    n = max(len(d["time"]) for d in data)
    t = np.linspace(t0, t1, n)
    out = {}
    for col in columns:
        ys = np.array([np.interp(t, d["time"], d[col]) for d in data])
        out[col] = (ys.mean(axis=0), ys.std(axis=0, ddof=1) if len(ys) > 1 else np.zeros(n))
    return t, out


def figure(sweep, by, label, panels, title, out, t_max=0.2):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.5 * len(panels)), sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (value, runs) in enumerate(by.items()):
        t, curves = mean_curves(sweep, runs, [c for _, c, _ in panels])
        if t is None:
            continue
        keep = t <= t_max
        for ax, (ylabel, col, factor) in zip(axes[:, 0], panels):
            mean, sd = curves[col]
            colour = colours[k % len(colours)]
            ax.plot(t[keep], factor * mean[keep], color=colour, label=label(value), lw=1.3)
            ax.fill_between(t[keep], factor * (mean - sd)[keep], factor * (mean + sd)[keep],
                            color=colour, alpha=0.15, lw=0)
            ax.set_ylabel(ylabel)
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="grey", lw=0.5)
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time (s)  (activation 0.01-0.16 s)")
    fig.suptitle(title)
    fig.tight_layout()
    replace_into(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    print(f"wrote {out}")


KINEMATICS = [
    ("muscle force (N)", "frog.muscle.force", 1.0),
    ("shortening velocity (Lo/s)", "frog.muscle.shortening_velocity", 1.0),
    ("thrust (mN)", "frog.body.thrust", 1e3),
    ("body velocity (m/s)", "frog.body_velocity", 1.0),
]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sweep", help="the directory `cosim sweep experiments/swim.toml --out DIR` wrote")
    p.add_argument("--partial", help="the directory `cosim sweep experiments/swim_partial.toml --out DIR` wrote")
    p.add_argument("--out", required=True, help="prefix of the files written, e.g. results/swim")
    args = p.parse_args()
    sweep, out = Path(args.sweep), Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    feet = groups(sweep, FOOT_GROUP)
    foot_label = labeller(FEET, FOOT_GROUP)
    sections = [("Four feet (full muscle model)", table(feet, foot_label))]
    if args.partial:
        models = groups(Path(args.partial), MODEL_GROUP)
        model_label = labeller(MODELS, MODEL_GROUP)
        sections.append(("Partial muscle models, natural foot (AR 1.4)", table(models, model_label)))
    write_tables(sections, out)
    ntrials = max(len(r) for r in feet.values())
    figure(sweep, feet, foot_label, KINEMATICS,
           f"Swim with four feet (mean ± SD of {ntrials} trials)", out.with_name(out.name + "-feet.png"))
    figure(sweep, feet, foot_label, [
        ("FL gain", "frog.muscle.fl", 1.0),
        ("FV gain", "frog.muscle.fv", 1.0),
        ("FL / FV", "frog.muscle.fl_over_fv", 1.0),
    ], "Force-length and force-velocity gains, four feet", out.with_name(out.name + "-gains.png"), t_max=0.16)
    if args.partial:
        figure(Path(args.partial), models, model_label, KINEMATICS,
               "Partial muscle models on the natural foot", out.with_name(out.name + "-partial.png"))


if __name__ == "__main__":
    main()
