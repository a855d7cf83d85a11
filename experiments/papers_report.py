"""The papers report: for each of the four studies this project reproduces, its
published headline results (experiments/papers.toml) beside ours under the paper's
protocol, and under the real-time protocol where it differs, with the relative
difference and a one-line reason for every difference over 10 %.

    python3 experiments/papers_report.py --results results --out results/papers

reads, from the results folder (the main job, scripts/run.sh, writes them):
  jump_paper-sweep/   the paper's jump with an ideal robot (experiments/jump_paper.toml)
  rh_paper-sweep/     the paper's jump through the simulated robot (rh_paper.toml)
  jump-sweep/, rh_1ms-sweep/, rh_50us-sweep/, rh_slowdown20-sweep/
                      the real-time protocol and the other robot set-ups
  swim-table2.json    the swim's Table 2 columns (experiments/swim_report.py)
  antagonist-optimise-summary.json
                      the pulse optimisation's counts (experiments/antagonist_report.py)
  musculotendon_gait-sweep/
and writes
  <out>.md            the report (printed too)
  <out>-stick.png     the jumper's pose sequence, a stick figure per substrate (the
                      paper's protocol, the trial started at the touch height)
  <out>-muscles.png   each muscle's force and power against its shortening velocity
                      during the push-off, per substrate
Every file is written to a temporary name and renamed. A difference over 10 % without
a reason in papers.toml stops the report with the list of what is missing.
"""

import argparse
import json
import math
import tomllib
from pathlib import Path

import numpy as np

import jump_report
from cosim_results import group_runs, read_results, read_summary, replace_into

HERE = Path(__file__).resolve().parent
SUBSTRATES = jump_report.SUBSTRATES
MUSCLES = ["hip", "knee", "ankle"]
# Leg segment lengths (m): thigh, shank, foot (fmus/jumper/README.md).
LENGTHS = (0.060, 0.060, 0.040)
# A difference above this (relative) needs a reason.
LIMIT = 0.10


def range_difference(value, low, high):
    """Relative distance of `value` from the range [low, high]: 0 inside, else signed
    against the nearer end; NaN (nothing to compare: no trial took off) stays NaN."""
    if math.isnan(value):
        return math.nan
    if value < low:
        return (value - low) / abs(low)
    if value > high:
        return (value - high) / abs(high)
    return 0.0


def leg_points(zb, q_hip, q_knee, q_ankle, lengths=LENGTHS):
    """Hip, knee, ankle and tip (x, z) of the jumper from its body height and folding
    angles (the hip on x = 0; segment directions from -z towards +x: phi1 = q_hip,
    phi2 = phi1 - q_knee, phi3 = phi2 + q_ankle). Written from the model's description,
    apart from the jumper's code: the report checks it against the FMU's tip outputs."""
    phi1 = np.asarray(q_hip)
    phi2 = phi1 - np.asarray(q_knee)
    phi3 = phi2 + np.asarray(q_ankle)
    x, z = np.zeros_like(phi1), np.asarray(zb, dtype=float)
    points = [(x, z)]
    for length, phi in zip(lengths, (phi1, phi2, phi3)):
        x = x + length * np.sin(phi)
        z = z - length * np.cos(phi)
        points.append((x, z))
    return points


class Report:
    def __init__(self, papers):
        self.papers = papers
        self.lines = []
        self.missing = []

    def add(self, *lines):
        self.lines.extend(lines)

    def reason(self, section, key, difference):
        """The reason for a difference over LIMIT (recorded as missing when there is none)."""
        if difference is None or (not math.isnan(difference) and abs(difference) <= LIMIT):
            return ""
        text = self.papers[section].get("reasons", {}).get(key)
        if text is None:
            self.missing.append(f"[{section}.reasons] \"{key}\" ({percent(difference)})")
            return "(no reason given)"
        return text


def percent(d):
    if math.isnan(d):
        return "no trial took off"
    return "in range" if d == 0 else f"{d:+.0%}"


def per_substrate(summary, metric):
    """Mean and SD of `metric` per substrate over the runs that took off (NaN where
    none did): jump_report's per-substrate table."""
    rows = jump_report.table(group_runs(summary, jump_report.GROUP), [metric])
    return {r["substrate"]: r[metric] for r in rows}


def jump_section(report, results):
    paper = report.papers["jump"]
    sweeps = {
        "jump_paper": "the paper's protocol, ideal robot (jump_paper.toml)",
        "rh_paper": "the paper's protocol through the robot, 20x slowed down (rh_paper.toml)",
        "jump": "the real-time protocol, ideal robot (jump.toml)",
    }
    summaries = {k: read_summary(results / f"{k}-sweep") for k in sweeps}
    report.add(f"## Jump: {paper['study']}", "", f"The paper's protocol: {paper['protocol']}.", "")
    report.add(*[f"* `{k}`: {v}" for k, v in sweeps.items()], "")

    low, high = paper["peak_ground_force_N"]
    report.add(f"### Peak ground force (paper: {low:g}-{high:g} N)", "")
    report.add("| substrate | " + " | ".join(f"{k} (N) | difference" for k in sweeps) + " |",
               "|---|" + "---|---|" * len(sweeps))
    force = {k: per_substrate(s, "peak_ground_force_N") for k, s in summaries.items()}
    reasons = {}
    for name in SUBSTRATES:
        cells = []
        for k in sweeps:
            mean, sd = force[k][name]
            d = range_difference(mean, low, high)
            cells.append(f"{mean:.1f} ± {sd:.1f} | {percent(d)}")
            why = report.reason("jump", f"peak_ground_force.{k}", d)
            if why:
                reasons.setdefault(k, (why, []))[1].append(name)
        report.add(f"| {name} | " + " | ".join(cells) + " |")
    report.add("")
    for k, (why, names) in reasons.items():
        report.add(f"* `{k}` outside the range on {', '.join(names)}: {why}.")
    report.add("")

    report.add("### Jump height and muscle work at take-off", "")
    height = {k: per_substrate(s, "jump_height_m") for k, s in summaries.items()}
    work = {k: per_substrate(s, "work_total_J") for k, s in summaries.items()}
    report.add("| substrate | " + " | ".join(f"{k} height (m) | work (J)" for k in sweeps) + " |",
               "|---|" + "---|---|" * len(sweeps))
    for name in SUBSTRATES:
        cells = [f"{height[k][name][0]:.3f} | {work[k][name][0]:.3f}" for k in sweeps]
        report.add(f"| {name} | " + " | ".join(cells) + " |")
    report.add("")
    report.add("| finding | paper | " + " | ".join(sweeps) + " |", "|---|---|" + "---|" * len(sweeps))
    findings = []
    for k in sweeps:
        order = sorted(SUBSTRATES, key=lambda n: height[k][n][0])
        soft = np.mean([work[k][n][0] for n in paper["soft"]])
        hard = np.mean([work[k][n][0] for n in paper["hard"]])
        findings.append({
            f"{paper['highest']} jumps highest": (order[-1] == paper["highest"], f"highest: {order[-1]}"),
            f"{paper['among_lowest']} among the two lowest": (paper["among_lowest"] in order[:2],
                                                            f"lowest: {', '.join(order[:2])}"),
            "most take-off work on soft substrates": (soft > hard, f"soft {soft:.3f} J, hard {hard:.3f} J"),
        })
    for finding in findings[0]:
        cells = []
        for k, f in zip(sweeps, findings):
            holds, detail = f[finding]
            cells.append(("yes" if holds else "**no**") + f" ({detail})")
            if not holds:
                key = f"finding.{k}"
                why = report.papers["jump"].get("reasons", {}).get(key)
                if why is None:
                    report.missing.append(f"[jump.reasons] \"{key}\" (\"{finding}\" does not hold)")
        report.add(f"| {finding} | yes | " + " | ".join(cells) + " |")
    report.add("")
    for k, f in zip(sweeps, findings):
        if not all(holds for holds, _ in f.values()):
            report.add(f"* `{k}`: {report.papers['jump'].get('reasons', {}).get(f'finding.{k}', '(no reason given)')}.")
    report.add("")

    setups = {
        "rh_1ms": ("jump", "real time, 1 ms exchanges"),
        "rh_50us": ("jump", "real time, 50 us exchanges"),
        "rh_slowdown20": ("jump", "20x slowed down, 150/150/400 Hz servo, edge law"),
        "rh_paper": ("jump_paper", "the same under the tip law"),
    }
    limit = paper["tracking_error_m"]
    report.add(f"### Robot tracking (paper: within {limit * 1e3:g} mm)", "",
               "Means over each set-up's 25 runs; the difference compares the RMS error in contact with the "
               "paper's figure (the paper does not say whether it meant the RMS or the peak; the peaks are "
               "shown beside).", "",
               "| set-up | RMS tracking error (mm) | difference | peak (mm) | control ticks with a motor at its limit |",
               "|---|---|---|---|---|")
    notes = []
    changes = {}
    for k, (ideal, what) in setups.items():
        runs = [r for r in read_summary(results / f"{k}-sweep") if r["status"] == "ok"]
        rms = np.mean([float(r["rms_tracking_error_m"]) for r in runs])
        peak = np.mean([float(r["peak_tracking_error_m"]) for r in runs])
        sat = np.mean([float(r["motor_saturation_ticks"]) for r in runs])
        d = max(0.0, (rms - limit) / limit)
        report.add(f"| `{k}` ({what}) | {rms * 1e3:.3f} | {percent(d)} | {peak * 1e3:.3f} | {sat:.0f} |")
        why = report.reason("jump", f"tracking.{k}", d)
        if why:
            notes.append(f"* `{k}`: {why}.")
        ours = per_substrate(runs, "jump_height_m")
        changes[k] = {n: ours[n][0] / height[ideal][n][0] - 1 for n in SUBSTRATES}
    report.add("", *notes, "")
    report.add("### The jump through the robot against the ideal robot (jump height change)", "",
               "| substrate | " + " | ".join(f"`{k}` vs `{ideal}`" for k, (ideal, _) in setups.items()) + " |",
               "|---|" + "---|" * len(setups))
    notes = {}
    for n in SUBSTRATES:
        report.add(f"| {n} | " + " | ".join(f"{changes[k][n]:+.1%}" for k in setups) + " |")
        for k in setups:
            why = report.reason("jump", f"height_change.{k}", changes[k][n])
            if why:
                notes.setdefault(k, (why, []))[1].append(n)
    report.add("", *[f"* `{k}` on {', '.join(names)}: {why}." for k, (why, names) in notes.items()], "")
    return summaries


def range_gap(ours, paper):
    """Relative distance between our range and the paper's: 0 when they overlap, else
    the gap against the paper's nearer end, signed."""
    (lo, hi), (plo, phi) = ours, paper
    if hi < plo:
        return (hi - plo) / abs(plo)
    if lo > phi:
        return (lo - phi) / abs(phi)
    return 0.0


def swim_section(report, results):
    paper = report.papers["swim"]
    report.add(f"## Swim: {paper['study']}", "", f"The paper's protocol: {paper['protocol']}.", "")
    path = results / "swim-table2.json"
    if not path.exists():
        raise SystemExit(f"{path} missing: run experiments/swim_report.py first")
    table = json.loads(path.read_text())
    columns = table["columns"]
    published = table["paper"]["columns"]
    settings = table["settings"]

    def label(st):
        b = st["foot_damping_N_m_s_per_rad"]
        return "no foot damping (the paper's model)" if st["name"] == "undamped" else f"foot damping {b * 1e4:g}e-4 N m s/rad"

    scale = {"thrust_impulse_N_s": (1e3, "mN s"), "distance_m": (1e3, "mm")}
    report.add("Ranges over the four feet (trial means). `foot damping` is the rotary damping of the "
               "foot (the servo's friction) the aquarium can add; the paper's model has none.", "",
               "| column | paper | " + " | ".join(label(st) for st in settings) + " |",
               "|---|---|" + "---|" * len(settings))
    notes = []
    for key in table["table2_columns"]:
        factor, unit = scale.get(key, (1.0, columns[key]["unit"]))
        fmt = lambda r: f"{r[0] * factor:.3g}-{r[1] * factor:.3g}"
        theirs = published.get(key)
        cells = []
        for st in settings:
            r = st["range"][key]
            ours = (r["min"], r["max"])
            if theirs is None:
                cells.append(fmt(ours))
                continue
            d = range_gap(ours, (theirs["min"], theirs["max"]))
            cells.append(f"{fmt(ours)} ({percent(d)})")
            setting = "undamped" if st["name"] == "undamped" else "damped"
            why = report.reason("swim", f"{key}.{setting}", d)
            if why and (key, setting) not in [n[0] for n in notes]:
                notes.append(((key, setting), f"* {columns[key]['name']}, {setting}: {why}."))
        paper_cell = "not recorded" if theirs is None else fmt((theirs["min"], theirs["max"]))
        report.add(f"| {columns[key]['name']} ({unit}) | {paper_cell} | " + " | ".join(cells) + " |")
    report.add("", *[n for _, n in notes], "")
    b = table["bound"]
    report.add("The paper's Table 2 contradicts its own body equation: with no drag at all the peak speed is "
               f"at most the thrust impulse over m (1 + Ca) = {b['effective_mass_kg']:g} kg, "
               f"{b['peak_velocity_bound_m_s'][0]:.3f}-{b['peak_velocity_bound_m_s'][1]:.3f} m/s for its "
               f"{b['paper_thrust_impulse_N_s'][0] * 1e3:g}-{b['paper_thrust_impulse_N_s'][1] * 1e3:g} mN s, "
               f"where it reports {b['paper_peak_velocity_m_s'][0]:g}-{b['paper_peak_velocity_m_s'][1]:g} m/s "
               f"({b['reported_over_bound'][0]:.2f}-{b['reported_over_bound'][1]:.2f} times the bound; "
               f"they need {b['impulse_needed_N_s'][0] * 1e3:.2f}-{b['impulse_needed_N_s'][1] * 1e3:.2f} mN s). "
               "So no setting can match both its thrust impulse and its speeds; results/swim-summary.md has "
               "the arithmetic and every foot.", "")


def antagonist_section(report, results):
    paper = report.papers["antagonist"]
    report.add(f"## Antagonist hinge: {paper['study']}", "", f"The paper's protocol: {paper['protocol']}.",
               f"The paper's finding: {paper['finding']}.", "")
    path = results / "antagonist-optimise-summary.json"
    if not path.exists():
        raise SystemExit(f"{path} missing: run experiments/antagonist_report.py first")
    counts = json.loads(path.read_text())
    if (counts["a1"], counts["a2"]) != tuple(paper["amplitudes"]):
        raise SystemExit(f"{path}: the sweep ran a1, a2 = {counts['a1']}, {counts['a2']}, not the paper's {paper['amplitudes']}")
    report.add(f"Ours (experiments/antagonist_optimise.toml, the paper's amplitudes; stopped = within "
               f"{counts['tolerance_deg']:g} deg of {counts['target_deg']:g} deg and slower than "
               f"{counts['rate_tolerance_deg_s']:g} deg/s for {counts['dwell_s'] * 1e3:g} ms):", "",
               "| muscles | timed pulse patterns | reach and stop within 2 s (the paper's criterion) | "
               "settled to the end (stricter) | at rest for an instant (turning points too) |",
               "|---|---|---|---|---|")
    for key, name in (("viscous", "viscous (FV3)"), ("nonviscous", "non-viscous (FV = 1)")):
        c = counts[key]
        share = lambda n: f"{n} ({n / c['patterns']:.1%})"
        report.add(f"| {name} | {c['patterns']} | {share(c['paper'])} | {share(c['strict'])} | {share(c['rested'])} |")
    report.add("")
    viscous = counts["viscous"]
    found = viscous["paper"] > 0
    report.add(f"* Timed pulses that reach and stop: {'yes' if found else '**no**'} with viscous muscles "
               f"({viscous['paper']} of {viscous['patterns']}), "
               f"{counts['nonviscous']['paper']} without viscosity.")
    for r in viscous["reached"]:
        report.add(f"  * d1 {r['d1_s']:g} s, antagonist from {r['t2_s']:g} s for {r['d2_s']:g} s: "
                   f"stopped from {r['reach_time_s']:.3f} s for {r['longest_stop_s']:.3f} s")
    why = paper.get("reasons", {}).get("phasic_pulses")
    if why is None:
        report.missing.append('[antagonist.reasons] "phasic_pulses" (the paper finds timed pulses that reach and stop; '
                              f"{viscous['paper'] / viscous['patterns']:.1%} of ours do)")
    else:
        report.add(f"* Why so few: {why}.")
    # The paper's other two findings, from the stiffness and perturbation sweeps.
    stiff = [r for r in read_summary(results / "antagonist-stiffness") if r["status"] == "ok"
             and r["hinge.u_flexor"] == r["hinge.u_extensor"]]
    co = np.array([float(r["hinge.u_flexor"]) for r in stiff])
    k = np.array([float(r["stiffness_measured_Nm_rad"]) for r in stiff])
    rest = max(abs(float(r["rest_angle_rad"])) for r in stiff)
    slope = float(np.polyfit(co, k, 1)[0])
    linear = float(np.max(np.abs(k - slope * co)) / np.max(k))
    report.add(f"* Co-activation stiffens the joint without moving its equilibrium: over co-activations "
               f"{co.min():g}-{co.max():g} the rest angle stays at mid-range (largest offset {np.degrees(rest):.1e} deg) "
               f"and the stiffness is {slope:.3g} N m/rad per unit co-activation (off a line through 0 by at most "
               f"{linear * 100:.2g} % of the largest).")
    pert = [r for r in read_summary(results / "antagonist-perturbation") if r["status"] == "ok"]
    for viscous, name in (("true", "viscous"), ("false", "non-viscous")):
        runs = sorted((float(r["hinge.u_flexor"]), int(float(r["crossings"])))
                      for r in pert if r["hinge.viscosity"] == viscous)
        report.add(f"* Perturbation, {name} muscles: crossings of the rest angle per co-activation "
                   + ", ".join(f"{a:g}: {c}" for a, c in runs) + ".")
    report.add("")


def musculotendon_section(report, results):
    paper = report.papers["musculotendon"]
    report.add(f"## EMG-driven musculotendon: {paper['study']}", "", f"The protocol: {paper['protocol']}.", "")
    runs = [r for r in read_summary(results / "musculotendon_gait-sweep") if r["status"] == "ok"]
    keys = [k for k in runs[0] if k not in ("run", "replicate", "status", "wall_s", "message")]
    report.add("The repository holds no published number of this study to set beside ours; its muscle "
               "relations are checked against reference values in fmus/muscle's tests. Our stride "
               f"({len(runs)} runs of experiments/musculotendon_gait.toml):", "",
               "| run | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys))
    for r in runs:
        report.add(f"| {r['run']} | " + " | ".join(f"{float(r[k]):.4g}" for k in keys) + " |")
    report.add("")


def middle_trials(summary):
    """Per substrate, the run started at the touch height: the middle one of its trials."""
    return {jump_report.label(v): runs[len(runs) // 2] for v, runs in group_runs(summary, jump_report.GROUP).items()}


def stick_figure(results, summary, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweep = results / "jump_paper-sweep"
    trials = middle_trials(summary)
    fig, axes = plt.subplots(1, len(trials), figsize=(3.0 * len(trials), 4.2), sharey=True)
    worst = 0.0
    for ax, (name, run) in zip(axes, trials.items()):
        c, _ = read_results(sweep / f"run-{int(run['run']):04d}.csv")
        points = leg_points(c["jumper.body.height"], c["jumper.hip.angle"], c["jumper.knee.angle"], c["jumper.ankle.angle"])
        tip_x, tip_z = points[-1]
        # The tip from the angles against the FMU's own tip outputs, with the hip on x = 0.
        worst = max(worst, float(np.max(np.abs(tip_x - c["jumper.tip.x"]))), float(np.max(np.abs(tip_z - c["jumper.tip.z"]))))
        t_off = float(run["takeoff_time_s"])
        frames = [k for k, t in enumerate(c["time"]) if 0.05 <= t <= t_off + 0.02]
        frames = frames[:: max(1, len(frames) // 12)]
        for j, k in enumerate(frames):
            shade = 0.8 - 0.7 * j / max(1, len(frames) - 1)
            xs = [p[0][k] for p in points]
            zs = [p[1][k] for p in points]
            ax.plot(xs, zs, "-o", color=str(shade), markersize=2, linewidth=1.2)
        ax.axhline(0.0, color="saddlebrown", linewidth=1)
        ax.set_title(f"{name}\ntake-off {t_off:.3f} s")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("z (m)")
    fig.suptitle("The jumper's pose every few ms from the stimulus to take-off (paper's protocol; light to dark)")
    fig.tight_layout()
    if worst > 1e-9:
        raise SystemExit(f"the stick figure's kinematics disagree with the jumper's tip outputs by {worst:.3g} m")
    replace_into(out, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def muscle_figure(results, summary, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweep = results / "jump_paper-sweep"
    trials = middle_trials(summary)
    fig, axes = plt.subplots(2, len(MUSCLES), figsize=(4.0 * len(MUSCLES), 6.5), squeeze=False)
    for name, run in trials.items():
        c, _ = read_results(sweep / f"run-{int(run['run']):04d}.csv")
        t_off = float(run["takeoff_time_s"])
        push = (c["time"] >= 0.05) & (c["time"] <= t_off)
        for j, m in enumerate(MUSCLES):
            v = c[f"jumper.{m}_extensor.shortening_velocity"][push]
            # Points, not lines: a joint limit reverses a muscle's velocity within one
            # recorded row, and a line would draw a force the muscle never had.
            axes[0][j].plot(v, c[f"jumper.{m}_extensor.force"][push], ".", markersize=3, label=name)
            axes[1][j].plot(v, c[f"jumper.{m}_extensor.power"][push], ".", markersize=3, label=name)
    for j, m in enumerate(MUSCLES):
        axes[0][j].set_title(f"{m} extensor")
        axes[0][j].set_ylabel("force (N)")
        axes[1][j].set_ylabel("power (W)")
        axes[1][j].set_xlabel("shortening velocity (l0/s)")
    axes[0][0].legend(fontsize=8, markerscale=3)
    fig.suptitle("Muscle force and power against shortening velocity (negative: lengthening), stimulus to take-off,\n"
                 "one row per ms (the paper's protocol)")
    fig.tight_layout()
    replace_into(out, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, default=HERE.parent / "results")
    ap.add_argument("--papers", type=Path, default=HERE / "papers.toml")
    ap.add_argument("--out", type=Path, default=None, help="output prefix (default <results>/papers)")
    args = ap.parse_args()
    out = args.out or args.results / "papers"
    report = Report(tomllib.loads(args.papers.read_text()))
    report.add("# The papers beside this project's results", "",
               "Written by experiments/papers_report.py from the main job's results and the published values "
               "in experiments/papers.toml. A difference is relative to the paper's value (or the nearer end "
               f"of its range); every one over {LIMIT:.0%} has its reason below the table.", "")
    summaries = jump_section(report, args.results)
    swim_section(report, args.results)
    antagonist_section(report, args.results)
    musculotendon_section(report, args.results)
    if report.missing:
        raise SystemExit("papers.toml gives no reason for:\n  " + "\n  ".join(report.missing))
    stick = out.with_name(out.name + "-stick.png")
    muscles = out.with_name(out.name + "-muscles.png")
    stick_figure(args.results, summaries["jump_paper"], stick)
    muscle_figure(args.results, summaries["jump_paper"], muscles)
    report.add("## Figures", "", f"* `{stick.name}`: the jumper's pose sequence per substrate.",
               f"* `{muscles.name}`: the muscles' force and power against shortening velocity.", "")
    text = "\n".join(report.lines) + "\n"
    md = out.with_name(out.name + ".md")
    replace_into(md, lambda tmp: Path(tmp).write_text(text))
    print(text)
    print(f"wrote {md}\nwrote {stick}\nwrote {muscles}")


if __name__ == "__main__":
    main()
