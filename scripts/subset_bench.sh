#!/usr/bin/env bash
# Benchmarks of subset simulation ([rare] method = "subset"), for the README (measured
# numbers, not tests): the wall time, the sample-steps and the sample-steps brute force
# would need for the same interval, to reach a capsize probability to ±20 % (95 %,
# Student-t over the runs: rare.relative_half_width = 0.2, runs in blocks of 8) at
# p ≈ 1e-6 and p ≈ 1e-9.
#
# The case is the Rice test's (tests/python/test_subset_rice.py): the linear closed loop
# α'' + 2 α' + 4 α = M(t) (β = 0.1, the no-feedforward law with k1 = 1.9, k2 = 3, an
# actuator that never saturates) in a random-amplitude Pierson–Moskowitz sea of 32
# components at ω_p = 1, dt = 0.04, a window (10, 40] after a burn-in of 10, N = 1000
# samples per level, p0 = 0.1, ρ = 0.95, the energy coordinate. The significant amplitudes
# put Rice's rate at p = 1e-6 and 1e-9 (amplitude_for in that test; the exact value is
# within a few per cent of it there).
#
# Usage: bash scripts/subset_bench.sh [THREADS]   (ROLLCLI=path: that binary)
set -euo pipefail
cd "$(dirname "$0")/.."
threads="${1:-2}"
# shellcheck source=scripts/bench_lib.sh
source scripts/bench_lib.sh
print_load before "$(nproc) cores; threads = $threads"
printf '| target | A_s | p | 95 %% interval | runs | levels/run | wall s | sample-steps | brute force sample-steps | ratio |\n'
printf '|---|---|---|---|---|---|---|---|---|---|\n'
for case in "1e-6 1.3053227585262397 400" "1e-9 1.0869729189911748 400"; do
  set -- $case
  cat > "$work/s.toml" <<TOML
seed = 1
samples = 1000
[sim]
dt = 0.04
duration = 40.0
capsize_threshold = 1.0
[plant]
beta = 0.1
[wave]
spectrum = "pierson_moskowitz"
model = "random_amplitude"
components = 32
amplitude = $2
omega = 1.0
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
[initial]
alpha = 0.0
[exposure]
burn_in = 10.0
[rare]
method = "subset"
runs = $3
block = 8
relative_half_width = 0.2
max_iterations = 50
[[gains]]
name = "pd"
k1 = 1.9
k2 = 3.0
law = "no_feedforward"
TOML
  wall="$(timed_sweep "$work/s.toml" "$work/out" "$threads")"
  LEVEL_DIGITS=1 rare_row "$work/out/summary.csv" "$1" "$(printf %.4f "$2")" "$wall"
done
print_load after
