#!/usr/bin/env bash
# Benchmarks of adaptive multilevel splitting ([rare]), for the README (measured numbers,
# not tests): the wall time, the sample-steps and the sample-steps brute force would need
# for the same interval, to reach a capsize probability to ±20 % (95 %, Student-t over the
# runs: rare.relative_half_width = 0.2, runs in blocks of 8) at p ≈ 1e-6 and p ≈ 1e-9.
#
# The case: the escape equation with the stabilizer off, β = 0.1, white noise at
# ΔU/kT = 17.2 and 24.1 (S0 = 0.1 / (6π ΔU/kT)), from rest, a burn-in of 50 and a window
# of 200 time units, dt = 0.05, N = 100 replicas, k = 10, the energy coordinate.
# Kramers–Mel'nikov–Meshkov (scripts/literature/kramers_escape.py) puts p near 1e-6 and
# 1e-9 there.
#
# Usage: bash scripts/splitting_bench.sh [THREADS]   (ROLLCLI=path: that binary)
set -euo pipefail
cd "$(dirname "$0")/.."
threads="${1:-2}"
# shellcheck source=scripts/bench_lib.sh
source scripts/bench_lib.sh
print_load before "$(nproc) cores; threads = $threads"
printf '| target | S0 | p | 95 %% interval | runs | levels/run | wall s | sample-steps | brute force sample-steps | ratio |\n'
printf '|---|---|---|---|---|---|---|---|---|---|\n'
for case in "1e-6 3.08e-4 400" "1e-9 2.2e-4 800"; do
  set -- $case
  cat > "$work/s.toml" <<TOML
seed = 1
samples = 100
[sim]
dt = 0.05
duration = 250.0
[plant]
beta = 0.1
[wave]
spectrum = "white_noise"
s0 = $2
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
[initial]
alpha = 0.0
[exposure]
burn_in = 50.0
[rare]
runs = $3
block = 8
kill = 10
relative_half_width = 0.2
[[gains]]
name = "off"
k1 = 0.0
k2 = 0.0
law = "off"
TOML
  wall="$(timed_sweep "$work/s.toml" "$work/out" "$threads")"
  LEVEL_DIGITS=0 rare_row "$work/out/summary.csv" "$1" "$2" "$wall"
done
print_load after
