#!/usr/bin/env bash
# The main job. It packages every FMU and, with the cosim master:
#  0. runs a reverse-haptics jump through the hardware adapter FMU against the robot
#     emulator on loopback (experiments/rh_emulator.toml: results, summary, plot,
#     per-step telemetry and the recording of what the robot sent), replays it
#     offline from the recording and checks that the results are byte-identical,
#     runs the jump again with 5 % of the replies dropped under the deadline policy
#     (experiments/rh_emulator_loss.toml), the swim through the aquarium rig's
#     adapter at 10 kHz (experiments/swim_emulator.toml), and writes
#     results/hardware-summary.md (the link's counters, round trip, lateness, step
#     and doStep percentiles, the real-time verdicts) and hardware-timing.png; and
#     runs the hardware jump once more with its live view watched from headless
#     Chromium (results/live-view-rh_emulator.png, .during.png: the page an
#     operator sees, docs/live-view.md);
#  1. runs the jump protocol with the jumper on a virtual rubber substrate
#     (experiments/jump.toml, its summary printed) and its sweep over the five
#     substrates x 5 trials, with the per-substrate summary table and plots of the
#     centre of mass, muscle work, energies and the substrate's energy; and the same
#     for the paper's protocol (experiments/jump_paper.toml: rate-free substrates
#     under the tip law; results/jump_paper-sweep/, jump_paper-*);
#  2. runs reverse haptics in simulation (the manipulator FMU between the jumper and
#     the substrate) at 1 ms, 50 us and slowed down 20x, the same sweep, and the
#     comparison with the ideal robot (results/rh-comparison.md, rh-com.png); and
#     the paper's protocol through the robot (rh_paper.toml);
#  3. the probe of every substrate (results/probe-curves.png, probe-summary.md);
#  4. the swim protocol with the frog and aquarium FMUs for four feet, the partial
#     muscle models and the damped foot (results/swim-summary.md with the paper's
#     Table 2, results/swim-table2.json, swim-*.png);
#  5. the antagonist hinge's studies (results/antagonist-summary.md, antagonist-*.png);
#  6. runs the EMG-driven musculotendon FMU over a gait-like stride
#     (experiments/musculotendon_gait.toml) and its sweep;
#  7. exports the jump and the gait as SSP 1.0 systems (results/*.ssp), runs them
#     and checks the results are byte-identical to the experiment files' runs;
#  8. sets the four papers' headline results beside ours (results/papers.md, with
#     the jumper's stick figures and the muscles' force-velocity figure);
# writing results, run summaries and plots under results/.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each stage's wall time, when it ends, and the whole job's at the end.
started=$SECONDS
stage_began=$SECONDS
stage() {
  echo "run.sh: $1: $((SECONDS - stage_began)) s" >&2
  stage_began=$SECONDS
}
bash scripts/setup.sh
stage "set-up"
cargo build -q --release -p cosim -p robot-emulator
cargo run -q --release -p fmu-package
stage "build and package"
cosim=./target/release/cosim
mkdir -p results

# The main job: a reverse-haptics jump on rubber through the hardware path, the
# hardware adapter FMU talking UDP on loopback to the built-in robot emulator (the
# manipulator and substrate models); against a real robot, change robot.host/port.
# The experiment starts the emulator itself ([[companions]]).
# A real-time run that did not keep real time (exit 4: more late steps than
# [realtime] max_missed, on a busy machine) is written in full and says so; the main
# job goes on and the hardware summary reports the verdict. Any other failure stops it.
realtime_run() {
  local code=0
  $cosim run "$@" || code=$?
  if [ "$code" -eq 4 ]; then
    echo "run.sh: $1 did not keep real time (see its verdict); going on" >&2
  elif [ "$code" -ne 0 ]; then
    exit "$code"
  fi
}
realtime_run experiments/rh_emulator.toml --summary-json results/rh_emulator-summary.json
.venv/bin/python experiments/plot_results.py results/rh_emulator.csv \
  --out results/rh_emulator.png --title "Reverse-haptics jump through the robot emulator (UDP, 1 ms)"
# Replay: the adapter swapped for its recording, offline (no emulator), same results.
$cosim run experiments/rh_emulator.toml -q --replay robot=results/rh_emulator.robot.recording.csv
if cmp results/rh_emulator.csv results/rh_emulator.replay.csv; then
  echo "replay: results/rh_emulator.replay.csv is byte-identical to the live run"
else
  echo "replay: the replay's results differ from the live run's" >&2
  exit 1
fi
# Faults: the jump with 5 % of the robot's replies dropped, under the deadline policy
# (a step waits half its period; a lost reply's channels follow their loss policy).
realtime_run experiments/rh_emulator_loss.toml -q --summary-json results/rh_emulator_loss-summary.json
# The swimming rig's loop through its adapter, 10 kHz.
realtime_run experiments/swim_emulator.toml -q --summary-json results/swim_emulator-summary.json
.venv/bin/python experiments/hardware_report.py results/rh_emulator.csv results/rh_emulator_loss.csv \
  results/swim_emulator.csv --out results/hardware
# The live view of the hardware run, as the operator sees it: the same jump through
# the robot emulator, its page in headless Chromium from the first step (the run
# waits for it), screenshots half-way and at the end. Its results go beside, so
# the replay check above keeps its own. On these 2 CPUs the browser's drawing
# competes with the run (docs/benchmarks.md, "The live view"): it runs at nice 19,
# and a run it spoiled (a loss limit hit) is reported, not the end of the job.
mkdir -p results/live
code=0
.venv/bin/python experiments/live_screenshot.py results/live-view-rh_emulator.png --nice 19 -- \
  $cosim run experiments/rh_emulator.toml -q --live --live-wait 60 -o results/live/rh_emulator.csv || code=$?
case "$code" in
  0) ;;
  4) echo "run.sh: the live-view run did not keep real time (its verdict above); going on" >&2 ;;
  *) echo "run.sh: the live-view run failed (exit $code; see above): no screenshot of it; going on" >&2 ;;
esac

stage "the hardware path"

$cosim run experiments/jump.toml
.venv/bin/python experiments/plot_results.py results/jump.csv \
  --out results/jump.png --title "Jump on rubber (jumper + substrate FMUs)"
$cosim sweep experiments/jump.toml --out results/jump-sweep
# Per-substrate means of the 5 trials (table) and the four figures.
.venv/bin/python experiments/jump_report.py results/jump-sweep --out results/jump
# The paper's protocol (rate-free substrates under the tip law), the same report.
$cosim sweep experiments/jump_paper.toml --out results/jump_paper-sweep
.venv/bin/python experiments/jump_report.py results/jump_paper-sweep --out results/jump_paper

stage "the jump protocol"

# Reverse haptics in simulation: jumper -> manipulator -> substrate -> force sensor
# -> jumper, at the rig's 1 ms, its 50 us target, and slowed down 20x as the rig ran;
# side by side with the ideal robot.
$cosim run experiments/rh_1ms.toml
for setup in rh_1ms rh_50us rh_slowdown20 rh_paper; do
  $cosim sweep experiments/$setup.toml --out results/$setup-sweep
done
(cd experiments && ../.venv/bin/python rh_report.py --out ../results/rh \
  ideal=../results/jump-sweep 1ms=../results/rh_1ms-sweep \
  50us=../results/rh_50us-sweep slowdown20=../results/rh_slowdown20-sweep)

stage "reverse haptics in simulation"

# The probe: the robot's force-depth curve of each substrate against its table.
probes=""
for p in "0 5.2 rubber" "1 16.2 cardboard" "2 6.6 foam" "3 26.2 turf" "4 62.2 sponge"; do
  set -- $p
  $cosim run experiments/probe.toml -q --set ground.preset=$1 --set stop=$2 -o results/probe-$3.csv
  probes="$probes results/probe-$3.csv"
done
.venv/bin/python experiments/probe_report.py $probes --out results/probe

stage "the probe"

# Bio-robotic swimming in simulation: the frog (plantaris + virtual body) and the
# virtual aquarium, four feet x 3 trials and the partial muscle models.
$cosim run experiments/swim.toml
$cosim sweep experiments/swim.toml --out results/swim-sweep
$cosim sweep experiments/swim_partial.toml --out results/swim-partial
# The paper's Table 2 against a foot with rotary damping (the servo's friction).
$cosim run experiments/swim_damped.toml -q
$cosim sweep experiments/swim_damped.toml --out results/swim-damped
.venv/bin/python experiments/swim_report.py results/swim-sweep --partial results/swim-partial \
  --damped results/swim-damped --out results/swim

stage "swimming"

# The antagonist hinge: stiffness, perturbation, lambda model, pulse optimisation.
for study in stiffness perturbation lambda optimise; do
  $cosim sweep experiments/antagonist_$study.toml --jobs 2 --out results/antagonist-$study
done
.venv/bin/python experiments/antagonist_report.py --results results

stage "the antagonist hinge"

$cosim run experiments/musculotendon_gait.toml
.venv/bin/python experiments/plot_results.py results/musculotendon_gait_cosim.csv \
  --out results/musculotendon_gait.png --title "EMG-driven lower-leg muscle forces over one stride"
$cosim sweep experiments/musculotendon_gait.toml --out results/musculotendon_gait-sweep
cat results/musculotendon_gait-sweep/summary.csv
stage "the gait"

# The jump and the gait as SSP 1.0 systems (docs/ssp.md): exported self-contained
# (their step and table sources as signals FMU instances), run from the .ssp, and
# the results compared with the experiment files' runs above: byte-identical.
for name in jump musculotendon_gait; do
  $cosim ssp export experiments/$name.toml -q -o results/$name.ssp
  ref=results/$name.csv
  [ $name = musculotendon_gait ] && ref=results/musculotendon_gait_cosim.csv
  $cosim run results/$name.ssp -q -o results/$name-from-ssp.csv
  if cmp -s "$ref" results/$name-from-ssp.csv; then
    echo "ssp: results/$name-from-ssp.csv (run from results/$name.ssp) is byte-identical to $ref"
  else
    echo "ssp: the run of results/$name.ssp differs from $ref" >&2
    exit 1
  fi
done
stage "SSP export and import"

# The four papers' headline results beside ours (results/papers.md, papers-*.png).
.venv/bin/python experiments/papers_report.py --results results --out results/papers

stage "the papers report"
echo "run.sh: done in $((SECONDS - started)) s; results/ holds $(du -sh results | cut -f1)" >&2
