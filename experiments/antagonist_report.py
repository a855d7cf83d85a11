"""The antagonist hinge's studies (fmus/antagonist/README.md, issue 7): tables and figures from
the four sweeps.

    cosim sweep experiments/antagonist_stiffness.toml    --out results/antagonist-stiffness
    cosim sweep experiments/antagonist_perturbation.toml --out results/antagonist-perturbation
    cosim sweep experiments/antagonist_lambda.toml       --out results/antagonist-lambda
    cosim sweep experiments/antagonist_optimise.toml --jobs 2 --out results/antagonist-optimise
    python3 experiments/antagonist_report.py --results results

reads results/antagonist-{stiffness,perturbation,lambda,optimise}/ and writes
  antagonist-stiffness.png      equilibrium angle and stiffness (measured from the
                                0.05 N m step, and analytic) vs co-activation, and
                                the equilibria of differential activation
  antagonist-perturbation.png   deflection after the transient load, per co-activation,
                                viscous and non-viscous muscles
  antagonist-lambda.png         angle, rate and thresholds of the lambda-model step and
                                ramp commands, per reflex damping gain mu
  antagonist-landscape-viscous.png, antagonist-landscape-nonviscous.png
                                fitness landscape slices: one panel per agonist duration
                                d1, antagonist delay t2 x duration d2; colour = mean
                                |angle - 45 deg| over the last 0.5 s, stars = settled
  antagonist-good-region.png    size of the good region with and without viscosity, for
                                the FMU's criterion and looser end-state tolerances
  antagonist-summary.md         the stiffness table, the fastest and the least-energy
                                strategies, the good-region sizes (printed too)
in the results folder. Every file is written to a temporary name and renamed.
"""

import argparse
import math
from pathlib import Path

import numpy as np

from cosim_results import read_results, read_summary, replace_into

DEG = math.pi / 180
# The optimisation's amplitudes (experiments/antagonist_optimise.toml).
A1, A2 = 0.6, 0.4
# The continuous fitness: mean |angle - target| over the last FIT_WINDOW s of the
# run; the graded good regions: fitness at most each of FIT_TOLERANCES (deg), and
# never beyond the joint range (+-80 deg). The FMU's own criterion (settled) is
# counted too.
FIT_WINDOW = 0.5
FIT_TOLERANCES = [1, 2, 5, 10]


def summary(sweep):
    path = sweep / "summary.csv"
    rows = read_summary(path)
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"{path}: {len(bad)} runs failed, e.g. run {bad[0]['run']}: {bad[0]['message']}")
    return rows


def read_run(sweep, run):
    return read_results(sweep / f"run-{int(run):04d}.csv")[0]


def f(r, k):
    return float(r[k])


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, out):
    replace_into(out, lambda tmp: fig.savefig(tmp, dpi=110))
    pyplot().close(fig)
    print(f"wrote {out}")


def stiffness_study(sweep, out):
    rows = summary(sweep)
    co = [r for r in rows if r["hinge.u_flexor"] == r["hinge.u_extensor"]]
    diff = [r for r in rows if r["hinge.u_flexor"] != r["hinge.u_extensor"]]
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    a = [f(r, "hinge.u_flexor") for r in co]
    ax[0].plot(a, [f(r, "rest_angle_rad") / DEG for r in co], "o-")
    ax[0].set_xlabel("co-activation u_flexor = u_extensor")
    ax[0].set_ylabel("equilibrium angle (deg)")
    ax[0].set_ylim(-5, 5)
    ax[0].set_title("co-activation: equilibrium stays at 0")
    ax[1].plot(a, [f(r, "stiffness_measured_Nm_rad") for r in co], "o", label="measured (0.05 N m step)")
    ax[1].plot(a, [f(r, "stiffness_analytic_Nm_rad") for r in co], "-", label="analytic")
    ax[1].set_xlabel("co-activation")
    ax[1].set_ylabel("joint stiffness (N m/rad)")
    ax[1].legend(fontsize=8)
    ax[1].set_title("co-activation raises stiffness")
    labels = [f"{r['hinge.u_flexor']}/{r['hinge.u_extensor']}" for r in diff]
    ax[2].bar(range(len(diff)), [f(r, "rest_angle_rad") / DEG for r in diff])
    ax[2].set_xticks(range(len(diff)), labels, fontsize=8)
    ax[2].set_xlabel("u_flexor / u_extensor")
    ax[2].set_ylabel("equilibrium angle (deg)")
    ax[2].set_title("differential activation moves it")
    for x in ax:
        x.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, out / "antagonist-stiffness.png")
    lines = ["| u_flexor | u_extensor | equilibrium (deg) | deflection (deg) | K measured (N m/rad) | K analytic (N m/rad) | difference | damping ratio |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        km, ka = f(r, "stiffness_measured_Nm_rad"), f(r, "stiffness_analytic_Nm_rad")
        lines.append(f"| {r['hinge.u_flexor']} | {r['hinge.u_extensor']} | {f(r, 'rest_angle_rad') / DEG:.2f} | "
                     f"{f(r, 'deflection_rad') / DEG:.3f} | {km:.4g} | {ka:.4g} | {100 * (km / ka - 1):+.3f} % | "
                     f"{f(r, 'damping_ratio'):.2f} |")
    return lines


def perturbation_study(sweep, out):
    rows = summary(sweep)
    plt = pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True, sharey=True)
    for r in rows:
        viscous = r["hinge.viscosity"] == "true"
        d = read_run(sweep, r["run"])
        ax[0 if viscous else 1].plot(d["time"], d["hinge.perturbation.deflection"] / DEG,
                                     label=f"co-activation {r['hinge.u_flexor']}")
    for x, title in zip(ax, ["viscous muscles (FV3)", "non-viscous muscles (FV = 1)"]):
        x.axvspan(0.5, 0.7, color="grey", alpha=0.2, lw=0)
        x.axhline(0, color="k", lw=0.5)
        x.set_ylabel("deflection (deg)")
        x.set_title(title + ": 0.5 N m load from 0.5 to 0.7 s (shaded)", fontsize=10)
        x.grid(alpha=0.3)
        x.legend(fontsize=8)
    ax[1].set_xlabel("time (s)")
    fig.tight_layout()
    save(fig, out / "antagonist-perturbation.png")
    lines = ["Damping ratio at mid-range 3.39 sqrt(a) (viscous): overdamped above a = 0.087.", "",
             "| viscosity | co-activation | zeta | peak deflection (deg) | overshoot past rest (deg) | crossings of rest | deflection at 4 s (deg) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        zeta = 3.39 * math.sqrt(f(r, "hinge.u_flexor")) if r["hinge.viscosity"] == "true" else 0.0
        lines.append(f"| {r['hinge.viscosity']} | {r['hinge.u_flexor']} | {zeta:.2f} | {f(r, 'peak_deflection_rad') / DEG:.2f} | "
                     f"{max(0.0, -f(r, 'return_overshoot_rad')) / DEG:.2f} | {int(f(r, 'crossings'))} | "
                     f"{f(r, 'final_deflection_rad') / DEG:.3f} |")
    return lines


def lambda_study(sweep, out):
    rows = summary(sweep)
    plt = pyplot()
    fig, ax = plt.subplots(3, 2, figsize=(11, 7.5), sharex=True)
    for r in rows:
        d = read_run(sweep, r["run"])
        for j, inst in enumerate(["step", "ramp"]):
            mu = r[f"{inst}.lambda.mu"]
            ax[0, j].plot(d["time"], d[f"{inst}.angle"] / DEG, label=f"mu = {mu} s")
            ax[1, j].plot(d["time"], d[f"{inst}.rate"], label=f"mu = {mu} s")
            if r is rows[-1]:
                ax[2, j].plot(d["time"], d[f"{inst}.lambda_flexor"] * 1e3, label="lambda flexor")
                ax[2, j].plot(d["time"], d[f"{inst}.lambda_extensor"] * 1e3, label="lambda extensor")
    for j, inst in enumerate(["step", "ramp"]):
        ax[0, j].set_title(f"lambda {inst} command at 0.2 s", fontsize=10)
        ax[0, j].set_ylabel("angle (deg)")
        ax[1, j].set_ylabel("rate (rad/s)")
        ax[2, j].set_ylabel("threshold (mm)")
        ax[2, j].set_xlabel("time (s)")
        for i in range(3):
            ax[i, j].grid(alpha=0.3)
            ax[i, j].legend(fontsize=7)
    fig.tight_layout()
    save(fig, out / "antagonist-lambda.png")
    lines = ["| command | mu (s) | final angle (deg) | peak angle (deg) | overshoot (deg) | peak rate (rad/s) | at (s) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        for inst in ["step", "ramp"]:
            fin, peak = f(r, f"{inst}_final_rad") / DEG, f(r, f"{inst}_peak_rad") / DEG
            lines.append(f"| {inst} | {r[f'{inst}.lambda.mu']} | {fin:.2f} | {peak:.2f} | {peak - fin:.2f} | "
                         f"{f(r, f'{inst}_peak_rate_rad_s'):.2f} | {f(r, f'{inst}_time_of_peak_rate_s'):.3f} |")
    return lines


def fitness(sweep, rows):
    """The continuous fitness of each run: mean |angle - target| over the last
    FIT_WINDOW s (deg, from the recorded hinge.reach.error), keyed by run."""
    out = {}
    for r in rows:
        d = read_run(sweep, r["run"])
        last = d["time"] >= d["time"][-1] - FIT_WINDOW - 1e-9
        out[r["run"]] = float(np.mean(np.abs(d["hinge.reach.error"][last]))) / DEG
    return out


def timed(r):
    return f(r, "hinge.pulse.d1") <= 0.5 and f(r, "hinge.pulse.d2") <= 0.5


def landscape(rows, fit, viscous, out):
    plt = pyplot()
    sel = [r for r in rows if r["hinge.viscosity"] == ("true" if viscous else "false")]
    d1s = sorted({f(r, "hinge.pulse.d1") for r in sel})
    t2s = sorted({f(r, "hinge.pulse.t2") for r in sel})
    d2s = sorted({f(r, "hinge.pulse.d2") for r in sel})
    ncol = 5
    nrow = math.ceil(len(d1s) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 2.8 * nrow), squeeze=False)
    for k, d1 in enumerate(d1s):
        ax = axes[k // ncol, k % ncol]
        j_map = np.full((len(t2s), len(d2s)), np.nan)
        for r in sel:
            if f(r, "hinge.pulse.d1") != d1:
                continue
            i, j = t2s.index(f(r, "hinge.pulse.t2")), d2s.index(f(r, "hinge.pulse.d2"))
            j_map[i, j] = fit[r["run"]]
            if f(r, "settled") == 1:
                ax.plot(j, i, "r*", ms=7)
        im = ax.imshow(np.log10(np.maximum(j_map, 0.1)), origin="lower", cmap="viridis", vmin=-1, vmax=2.2,
                       aspect="auto")
        ax.set_xticks(range(len(d2s)), [f"{x:g}" for x in d2s], fontsize=6, rotation=90)
        ax.set_yticks(range(len(t2s)), [f"{x:g}" for x in t2s], fontsize=6)
        ax.set_title(f"d1 = {d1:g} s", fontsize=9)
        if k % ncol == 0:
            ax.set_ylabel("antagonist delay t2 (s)", fontsize=8)
        if k // ncol == nrow - 1:
            ax.set_xlabel("antagonist duration d2 (s)", fontsize=8)
    for k in range(len(d1s), nrow * ncol):
        axes[k // ncol, k % ncol].axis("off")
    cb = fig.colorbar(im, ax=axes, shrink=0.6)
    cb.set_label(f"log10 mean |angle - 45 deg| over the last {FIT_WINDOW:g} s (deg)")
    kind = "viscous (FV3)" if viscous else "non-viscous (FV = 1)"
    fig.suptitle(f"Fitness landscape, {kind} muscles: a1 = {A1}, a2 = {A2}, target 45 deg within 2 s\n"
                 "colour: mean |error| over 1.5-2 s (darker = better); red star: settled (±2 deg, <2 deg/s to 2 s)",
                 fontsize=10)
    save(fig, out / f"antagonist-landscape-{'viscous' if viscous else 'nonviscous'}.png")


def strategy(label, r, fit):
    return (f"* {label}: d1 = {r['hinge.pulse.d1']} s, t2 = {r['hinge.pulse.t2']} s, d2 = {r['hinge.pulse.d2']} s: "
            f"settled from {f(r, 'settle_time_s'):.3f} s, effort {f(r, 'effort_s'):.3f} s, "
            f"peak {f(r, 'peak_angle_rad') / DEG:.1f} deg, error at 2 s {f(r, 'final_error_rad') / DEG:+.2f} deg, "
            f"mean |error| over the last {FIT_WINDOW:g} s {fit[r['run']]:.2f} deg")


def optimise_study(sweep, out):
    rows = summary(sweep)
    fit = fitness(sweep, rows)
    landscape(rows, fit, True, out)
    landscape(rows, fit, False, out)
    sizes = {}
    lines = [f"Continuous fitness: mean |angle - 45 deg| over the last {FIT_WINDOW:g} s (deg). "
             "Settled: in ±2 deg and slower than 2 deg/s from the settle time to 2 s, never beyond ±80 deg. "
             "Fastest: least settle time, ties broken by the fitness, then the effort; least effort: least "
             "effort among the settled, ties broken by the settle time. Effort = integral (a_f + a_e) dt, a proxy "
             "for the metabolic energy (the net active work is 0 from rest to rest, minus what the viscosity "
             "absorbed). Timed: both pulses at most 0.5 s (grid d1 <= 0.15 s, d2 <= 0.25 s); held: d1 or d2 = 2 s.", ""]
    for viscous in ["true", "false"]:
        sel = [r for r in rows if r["hinge.viscosity"] == viscous]
        good = [r for r in sel if f(r, "settled") == 1]
        counts = [len(good)] + [sum(1 for r in sel if f(r, "left_range") == 0 and fit[r["run"]] <= tol)
                                for tol in FIT_TOLERANCES]
        sizes[viscous] = (counts, len(sel))
        name = "viscous (FV3)" if viscous == "true" else "non-viscous (FV = 1)"
        tg = [r for r in good if timed(r)]
        left = sum(1 for r in sel if f(r, "left_range") == 1)
        lines.append(f"**{name}**: {len(good)} of {len(sel)} grid points reach and stop at 45 deg "
                     f"({100 * len(good) / len(sel):.1f} %), {len(tg)} of them timed; {left} leave the ±80 deg range.")
        if good:
            key_fast = lambda r: (f(r, "settle_time_s"), fit[r["run"]], f(r, "effort_s"))
            fast = min(good, key=key_fast)
            ties = sum(1 for r in good if f(r, "settle_time_s") == f(fast, "settle_time_s"))
            cheap = min(good, key=lambda r: (f(r, "effort_s"), f(r, "settle_time_s")))
            lines.append(strategy(f"fastest ({ties} tied on the settle time)", fast, fit))
            lines.append(strategy("least effort", cheap, fit))
        for group, pool in [("timed", [r for r in sel if timed(r)]), ("held", [r for r in sel if not timed(r)])]:
            best = min(pool, key=lambda r: (fit[r["run"]], f(r, "effort_s")))
            lines.append(strategy(f"best fitness, {group}", best, fit))
        if good:
            lines += ["", "| d1 (s) | t2 (s) | d2 (s) | settle time (s) | effort (s) | peak (deg) | error at 2 s (deg) |",
                      "|---|---|---|---|---|---|---|"]
            for r in sorted(good, key=lambda r: (f(r, "settle_time_s"), fit[r["run"]], f(r, "effort_s")))[:12]:
                lines.append(f"| {r['hinge.pulse.d1']} | {r['hinge.pulse.t2']} | {r['hinge.pulse.d2']} | "
                             f"{f(r, 'settle_time_s'):.3f} | {f(r, 'effort_s'):.3f} | {f(r, 'peak_angle_rad') / DEG:.1f} | "
                             f"{f(r, 'final_error_rad') / DEG:+.2f} |")
        lines.append("")
    lines.append("| criterion | viscous | non-viscous |")
    lines.append("|---|---|---|")
    names = ["settled (±2 deg, < 2 deg/s from the settle time to 2 s)"] + \
        [f"mean abs error over the last {FIT_WINDOW:g} s <= {t:g} deg" for t in FIT_TOLERANCES]
    for k, name in enumerate(names):
        cells = [f"{sizes[v][0][k]} ({100 * sizes[v][0][k] / sizes[v][1]:.1f} %)" for v in ["true", "false"]]
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    x = np.arange(len(names))
    for off, v, label in [(-0.2, "true", "viscous (FV3)"), (0.2, "false", "non-viscous (FV = 1)")]:
        counts, n = sizes[v]
        ax.bar(x + off, [100 * c / n for c in counts], width=0.4, label=label)
    ax.set_xticks(x, ["settled"] + [f"<= {t:g} deg" for t in FIT_TOLERANCES], fontsize=8)
    ax.set_ylabel("good region (% of the grid)")
    ax.set_title("Reaching 45 deg and stopping by 2 s: size of the good region", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    save(fig, out / "antagonist-good-region.png")
    return lines


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", default="results", help="folder holding the four sweeps; the report goes there too")
    args = p.parse_args()
    out = Path(args.results)
    text = ["# Antagonist hinge: study results", "",
            "Generated by experiments/antagonist_report.py from the sweeps of experiments/antagonist_*.toml.", "",
            "## Equilibrium and stiffness (0.05 N m torque step)", ""]
    text += stiffness_study(out / "antagonist-stiffness", out)
    text += ["", "## Perturbation rejection (0.5 N m for 0.2 s)", ""]
    text += perturbation_study(out / "antagonist-perturbation", out)
    text += ["", "## Lambda model: step and ramp to 45 deg", ""]
    text += lambda_study(out / "antagonist-lambda", out)
    text += ["", f"## Control-signal optimisation (square pulses, a1 = {A1}, a2 = {A2})", ""]
    text += optimise_study(out / "antagonist-optimise", out)
    body = "\n".join(text) + "\n"
    md = out / "antagonist-summary.md"
    replace_into(md, lambda tmp: Path(tmp).write_text(body))
    print(body)
    print(f"wrote {md}")


if __name__ == "__main__":
    main()
