"""The antagonist hinge's studies (fmus/antagonist/README.md): tables and figures from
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
                                |angle - 45 deg| over the last 0.5 s, stars = reached
                                and stopped (the paper's criterion), rings = settled
                                to the end (stricter), dots = at rest for an instant
  antagonist-good-region.png    size of the good region with and without viscosity:
                                the paper's criterion, the stricter one, the instant
                                and looser end-state tolerances
  antagonist-summary.md         the stiffness table, the fastest and the least-energy
                                strategies, the good-region sizes (printed too)
  antagonist-optimise-summary.json
                                the optimisation's protocol and counts per criterion,
                                viscous and non-viscous, and the patterns that reached
                                (for experiments/papers_report.py)
in the results folder. Every file is written to a temporary name and renamed.
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np

from cosim_results import read_results, read_summary, replace_into

DEG = math.pi / 180
# The optimisation's amplitudes, target and tolerances are not copied here: the
# sweep's metrics (a1, a2, target_rad, tolerance_rad, rate_tolerance_rad_s, dwell_s)
# carry them from experiments/antagonist_optimise.toml (protocol()).
# The continuous fitness: mean |angle - target| over the last FIT_WINDOW s of the
# run; the graded good regions: fitness at most each of FIT_TOLERANCES (deg), and
# never beyond the joint range (+-80 deg). The FMU's criteria (reached, settled,
# rested) are counted too.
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
    FIT_WINDOW s (deg, from the recorded hinge.reach.error), and the run's end time,
    keyed by run."""
    out = {}
    for r in rows:
        d = read_run(sweep, r["run"])
        last = d["time"] >= d["time"][-1] - FIT_WINDOW - 1e-9
        out[r["run"]] = (float(np.mean(np.abs(d["hinge.reach.error"][last]))) / DEG, float(d["time"][-1]))
    return out


def protocol(rows):
    """The protocol's constants from the runs' metrics (every run must agree): the
    amplitudes a1, a2, the target and band (deg), the rate tolerance (deg/s), the
    dwell (s)."""
    keys = {"a1": 1, "a2": 1, "target_rad": DEG, "tolerance_rad": DEG, "rate_tolerance_rad_s": DEG, "dwell_s": 1}
    out = {}
    for k, scale in keys.items():
        values = {f(r, k) for r in rows}
        if len(values) != 1:
            raise SystemExit(f"antagonist-optimise: the runs disagree on {k}: {sorted(values)}")
        out[k] = values.pop() / scale
    return out


def paper(r):
    """The antagonist-pair paper's criterion, as the FMU scores it (reach.reached):
    in band and slow without a break for the dwell at some point within the run,
    before ever leaving the joint range."""
    return f(r, "reached") == 1


def strict(r, fit, dwell):
    """The stricter criterion: settled (in band and slow from the settle time to the
    end, never beyond the range) for at least the dwell, so that it implies the
    paper's."""
    return f(r, "settled") == 1 and fit[r["run"]][1] - f(r, "settle_time_s") >= dwell - 1e-9


def rested(r):
    """At rest in band for an instant, turning points included (reach.rested)."""
    return f(r, "rested") == 1


def timed(r):
    return f(r, "hinge.pulse.d1") <= 0.5 and f(r, "hinge.pulse.d2") <= 0.5


def landscape(rows, fit, viscous, out, p):
    plt = pyplot()
    sel = [r for r in rows if r["hinge.viscosity"] == ("true" if viscous else "false")]
    d1s = sorted({f(r, "hinge.pulse.d1") for r in sel})
    t2s = sorted({f(r, "hinge.pulse.t2") for r in sel})
    d2s = sorted({f(r, "hinge.pulse.d2") for r in sel})
    ncol = 5
    nrow = math.ceil(len(d1s) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 3.0 * nrow), squeeze=False,
                             gridspec_kw={"hspace": 0.55})
    for k, d1 in enumerate(d1s):
        ax = axes[k // ncol, k % ncol]
        j_map = np.full((len(t2s), len(d2s)), np.nan)
        for r in sel:
            if f(r, "hinge.pulse.d1") != d1:
                continue
            i, j = t2s.index(f(r, "hinge.pulse.t2")), d2s.index(f(r, "hinge.pulse.d2"))
            j_map[i, j] = fit[r["run"]][0]
            if rested(r) and not paper(r):
                ax.plot(j, i, ".", color="white", ms=4)
            if paper(r):
                ax.plot(j, i, "r*", ms=9)
            if strict(r, fit, p["dwell_s"]):
                ax.plot(j, i, "o", mfc="none", mec="orange", ms=12, mew=1.5)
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
    cb.set_label(f"log10 mean |angle - {p['target_rad']:g} deg| over the last {FIT_WINDOW:g} s (deg)")
    kind = "viscous (FV3)" if viscous else "non-viscous (FV = 1)"
    fig.suptitle(f"Fitness landscape, {kind} muscles: a1 = {p['a1']:g}, a2 = {p['a2']:g}, target "
                 f"{p['target_rad']:g} deg within 2 s; colour: mean |error| over the last {FIT_WINDOW:g} s\n"
                 f"red star: reached and stopped (±{p['tolerance_rad']:g} deg, < {p['rate_tolerance_rad_s']:g} deg/s "
                 f"for {1e3 * p['dwell_s']:g} ms: the paper's criterion); orange ring: settled to the end; "
                 "white dot: at rest for an instant only (a turning point)", fontsize=9)
    save(fig, out / f"antagonist-landscape-{'viscous' if viscous else 'nonviscous'}.png")


def strategy(label, r, fit):
    stop = (f"stopped from {f(r, 'reach_time_s'):.3f} s for {f(r, 'longest_stop_s'):.3f} s" if paper(r)
            else f"longest stop {f(r, 'longest_stop_s'):.3f} s")
    return (f"* {label}: d1 = {r['hinge.pulse.d1']} s, t2 = {r['hinge.pulse.t2']} s, d2 = {r['hinge.pulse.d2']} s: "
            f"{stop}, {'settled' if f(r, 'settled') == 1 else 'not settled'} at 2 s, effort {f(r, 'effort_s'):.3f} s, "
            f"peak {f(r, 'peak_angle_rad') / DEG:.1f} deg, error at 2 s {f(r, 'final_error_rad') / DEG:+.2f} deg, "
            f"mean |error| over the last {FIT_WINDOW:g} s {fit[r['run']][0]:.2f} deg")


def pct(n, total):
    return f"{n} ({100 * n / total:.1f} %)" if n == 0 or 100 * n / total >= 0.1 else f"{n} ({100 * n / total:.2f} %)"


def optimise_study(sweep, out):
    rows = summary(sweep)
    fit = fitness(sweep, rows)
    p = protocol(rows)
    landscape(rows, fit, True, out, p)
    landscape(rows, fit, False, out, p)
    band = f"±{p['tolerance_rad']:g} deg of {p['target_rad']:g} deg"
    slow = f"slower than {p['rate_tolerance_rad_s']:g} deg/s"
    dwell_ms = f"{1e3 * p['dwell_s']:g} ms"
    lines = [f"Amplitudes a1 = {p['a1']:g}, a2 = {p['a2']:g} (the paper's). Two criteria of success, both failed "
             "by a run that ever goes beyond ±80 deg:", "",
             f"* **the paper's** (the one the antagonist-pair paper used): the joint reaches {p['target_rad']:g} deg "
             f"and stops there at any point within 2 s: within {band} and {slow} without a break for at least "
             f"{dwell_ms} (the dwell tells a stop from a turning point, where the rate passes through 0 while the "
             "antagonist reverses the joint); what the joint does afterwards does not count;",
             f"* **stricter**: settled, within {band} and {slow} from the settle time (at least {dwell_ms} "
             "before the end) to 2 s.", "",
             f"Also counted: at rest in band for an instant (the rate at most {p['rate_tolerance_rad_s']:g} deg/s at "
             "a communication point, or through 0 between two in band: turning points included). Continuous "
             f"fitness: mean |angle - {p['target_rad']:g} deg| over the last {FIT_WINDOW:g} s (deg). Fastest: "
             "least reach time (the start of the stop), ties broken by the fitness, then the effort; least effort: "
             "least effort among those that reached, ties broken by the reach time. Effort = integral (a_f + a_e) "
             "dt, a proxy for the metabolic energy. Timed: both pulses at most 0.5 s (the whole grid).", ""]
    sizes, longest = {}, {}
    digest = {"a1": p["a1"], "a2": p["a2"], "target_deg": p["target_rad"], "tolerance_deg": p["tolerance_rad"],
              "rate_tolerance_deg_s": p["rate_tolerance_rad_s"], "dwell_s": p["dwell_s"],
              "criteria": {"paper": "reached and stopped: in band and slow for the dwell at any point within 2 s "
                                    "(the paper's)",
                           "strict": "settled: in band and slow from the settle time (at least the dwell) to 2 s",
                           "rested": "at rest in band for an instant, turning points included"}}
    for viscous in ["true", "false"]:
        sel = [r for r in rows if r["hinge.viscosity"] == viscous]
        good = [r for r in sel if paper(r)]
        sizes[viscous] = ([len(good), sum(1 for r in sel if strict(r, fit, p["dwell_s"])),
                           sum(1 for r in sel if rested(r))]
                          + [sum(1 for r in sel if f(r, "left_range") == 0 and fit[r["run"]][0] <= tol)
                             for tol in FIT_TOLERANCES], len(sel))
        name = "viscous (FV3)" if viscous == "true" else "non-viscous (FV = 1)"
        left = sum(1 for r in sel if f(r, "left_range") == 1)
        stops = sorted((f(r, "longest_stop_s") for r in sel if not paper(r)), reverse=True)
        longest[viscous] = stops[0] if stops else 0.0
        digest["viscous" if viscous == "true" else "nonviscous"] = {
            "patterns": len(sel), "paper": sizes[viscous][0][0], "strict": sizes[viscous][0][1],
            "rested": sizes[viscous][0][2], "left_range": left, "longest_other_stop_s": longest[viscous],
            "reached": [{k: f(r, c) for k, c in [("d1_s", "hinge.pulse.d1"), ("t2_s", "hinge.pulse.t2"),
                                                  ("d2_s", "hinge.pulse.d2"), ("reach_time_s", "reach_time_s"),
                                                  ("longest_stop_s", "longest_stop_s"), ("effort_s", "effort_s")]}
                        | {"settled": strict(r, fit, p["dwell_s"])} for r in good]}
        lines.append(f"**{name}**: {len(good)} of {len(sel)} patterns reach and stop at {p['target_rad']:g} deg "
                     f"(the paper's criterion), {sum(1 for r in good if timed(r))} of them timed; "
                     f"{sizes[viscous][0][1]} stay settled to 2 s; {sizes[viscous][0][2]} are at rest in band for an "
                     f"instant; {left} leave the ±80 deg range. Longest stop of the others: "
                     f"{1e3 * longest[viscous]:.0f} ms.")
        if good:
            fast = min(good, key=lambda r: (f(r, "reach_time_s"), fit[r["run"]][0], f(r, "effort_s")))
            ties = sum(1 for r in good if f(r, "reach_time_s") == f(fast, "reach_time_s"))
            cheap = min(good, key=lambda r: (f(r, "effort_s"), f(r, "reach_time_s")))
            lines.append(strategy(f"fastest ({ties} tied on the reach time)", fast, fit))
            lines.append(strategy("least effort", cheap, fit))
        best = min(sel, key=lambda r: (fit[r["run"]][0], f(r, "effort_s")))
        lines.append(strategy("best fitness", best, fit))
        if good:
            lines += ["", "| d1 (s) | t2 (s) | d2 (s) | stopped from (s) | for (s) | settled at 2 s | effort (s) | "
                      "peak (deg) | error at 2 s (deg) |", "|---|---|---|---|---|---|---|---|---|"]
            for r in sorted(good, key=lambda r: (f(r, "reach_time_s"), fit[r["run"]][0], f(r, "effort_s")))[:12]:
                lines.append(f"| {r['hinge.pulse.d1']} | {r['hinge.pulse.t2']} | {r['hinge.pulse.d2']} | "
                             f"{f(r, 'reach_time_s'):.3f} | {f(r, 'longest_stop_s'):.3f} | "
                             f"{'yes' if f(r, 'settled') == 1 else 'no'} | {f(r, 'effort_s'):.3f} | "
                             f"{f(r, 'peak_angle_rad') / DEG:.1f} | {f(r, 'final_error_rad') / DEG:+.2f} |")
        lines.append("")
    n = {v: sizes[v][1] for v in sizes}
    lines += ["| muscles | reached and stopped within 2 s (the paper's criterion) | settled to 2 s (stricter) | "
              "at rest for an instant (turning points included) |", "|---|---|---|---|"]
    for v, name in [("true", "viscous (FV3)"), ("false", "non-viscous (FV = 1)")]:
        c = sizes[v][0]
        lines.append(f"| {name} | {pct(c[0], n[v])} | {pct(c[1], n[v])} | {pct(c[2], n[v])} |")
    lines += ["", "| end state: mean abs error over the last "
              f"{FIT_WINDOW:g} s, never beyond ±80 deg | viscous | non-viscous |", "|---|---|---|"]
    for k, tol in enumerate(FIT_TOLERANCES):
        lines.append(f"| <= {tol:g} deg | {pct(sizes['true'][0][3 + k], n['true'])} | "
                     f"{pct(sizes['false'][0][3 + k], n['false'])} |")
    (rv, sv, iv), (rn, sn, inn) = sizes["true"][0][:3], sizes["false"][0][:3]
    verdict = (f"Timed pulses can reach and stop the joint (the paper's phasic-pulse result), "
               f"{'more often with viscosity than without' if rv > rn else 'not more often with viscosity'}, "
               f"but on this grid the good region is a needle ({100 * rv / n['true']:.2f} % of the "
               f"patterns viscous, {100 * rn / n['false']:.2f} % non-viscous)." if rv + rn > 0 else
               "No timed pattern reaches and stops the joint: the paper's phasic-pulse result does not appear.")
    lines += ["", f"The paper counted the first criterion. Under it, of {n['true']} timed patterns, {rv} succeed with "
              f"viscous muscles and {rn} without; under the stricter one {sv} and {sn}. {verdict} "
              f"Counting an instant at rest in band as a stop, turning points included, would give {iv} vs {inn}: "
              f"{iv - rv} and {inn - rn} of those never stay stopped for {dwell_ms} (at most "
              f"{1e3 * longest['true']:.0f} and {1e3 * longest['false']:.0f} ms): the joint turns back."]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = ["paper's:\nreached,\nstopped", "stricter:\nsettled\nto 2 s", "at rest for\nan instant"] + \
        [f"end error\n<= {t:g} deg" for t in FIT_TOLERANCES]
    x = np.arange(len(labels))
    for off, v, label in [(-0.2, "true", "viscous (FV3)"), (0.2, "false", "non-viscous (FV = 1)")]:
        counts, total = sizes[v]
        bars = ax.bar(x + off, [100 * c / total for c in counts], width=0.4, label=label)
        for b, c in zip(bars, counts):
            ax.annotate(str(c), (b.get_x() + b.get_width() / 2, b.get_height()), ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("good region (% of the grid)")
    ax.set_title(f"Reaching {p['target_rad']:g} deg and stopping within 2 s, a1 = {p['a1']:g}, a2 = {p['a2']:g}: "
                 "size of the good region (counts on the bars)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    save(fig, out / "antagonist-good-region.png")
    js = out / "antagonist-optimise-summary.json"
    replace_into(js, lambda tmp: Path(tmp).write_text(json.dumps(digest, indent=1) + "\n"))
    print(f"wrote {js}")
    return lines, p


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
    lines, p = optimise_study(out / "antagonist-optimise", out)
    text += ["", f"## Control-signal optimisation (square pulses, a1 = {p['a1']:g}, a2 = {p['a2']:g})", ""]
    text += lines
    body = "\n".join(text) + "\n"
    md = out / "antagonist-summary.md"
    replace_into(md, lambda tmp: Path(tmp).write_text(body))
    print(body)
    print(f"wrote {md}")


if __name__ == "__main__":
    main()
