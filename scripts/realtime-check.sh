#!/usr/bin/env bash
# The real-time checks: the tests whose figures are the wall clock's, left out of
# the test suite (#[ignore]) because a busy machine fails them without anything
# being wrong. Run them on a quiet machine (nothing else CPU-bound), e.g. after a
# change to the pacers, the adapter or the emulator's real-time loop:
#  * both rigs on the robot emulator's own real-time clock (its 10 kHz loop on the
#    wall clock) agree with their simulations, and the emulator's loop kept time;
#  * the emulator's watchdog stops the robot within its time plus one slice.
# What these tests check that holds under load (lock-step agreement, losses held
# against what the emulator injected, replay byte-identical, the watchdog never
# early) is in the suite; real-time figures (lateness, round trips) are in the
# benchmarks (docs/benchmarks.md) and in every paced run's summary.
# Extra arguments go to the test binary (e.g. --nocapture prints the figures).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build -q -p robot-emulator --tests
cargo run -q -p fmu-package
cargo test -p robot-emulator --test hardware_loop -- --ignored --test-threads 1 realtime_ "$@"
