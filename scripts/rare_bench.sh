#!/usr/bin/env bash
# Benchmarks of the rare-event options, for the README (measured numbers, not tests):
#
# 1. Ship-hours simulated per second on THREADS threads (default 2), in exposure mode,
#    for a regular, a white-noise, a Markov (order 8) and a 64-component random-phase
#    sea, with a natural roll period of 10 s (one plant time unit is 10/(2π) s). The
#    ship-hours are the whole simulated time, burn-in included: samples × duration.
# 2. The cost of one answer: the capsize probability p to ±20 % (95 %) at p = 1e-2,
#    1e-3 and 1e-4, with the sequential sampler (relative half-width 0.2, blocks of 64)
#    and with a fixed sample size chosen in advance, the normal-approximation size
#    n = (1.96/0.2)² (1 − p)/p. The case has a known p: calm water, stabilizer off,
#    β = 0.1, α'(0) = 0 and α(0) ~ U(0, b) with b = 1/(1 − p). The hilltop α = 1 is an
#    equilibrium of RK4 too, and on the line α' = 0 its stable manifold separates the
#    starts exactly there, so a sample capsizes iff α(0) > 1: p = (b − 1)/b exactly.
#
# Each run is timed as the wall time of `rollcli sweep` (best of REPEATS, default 3).
# The machine's load average is printed first: on a shared machine, state it with the
# numbers. Everything runs under `nice -n 10`; the whole script takes a few minutes.
#
# Usage: bash scripts/rare_bench.sh [THREADS] [REPEATS]   (ROLLCLI=path: that binary)
set -euo pipefail
cd "$(dirname "$0")/.."
threads="${1:-2}"
repeats="${2:-3}"

# ROLLCLI names a binary to use instead of building the release one.
# shellcheck source=scripts/bench_lib.sh
source scripts/bench_lib.sh
print_load before "$(nproc) cores; threads = $threads"

# Best wall time in seconds of `rollcli sweep $1 -o $2` over the repeats.
best_time() {
  local best="" t0 t1 t
  for _ in $(seq "$repeats"); do
    rm -rf "$2"
    t0=$(date +%s.%N)
    nice -n 10 "$bin" sweep "$1" -o "$2" --threads "$threads" --quiet
    t1=$(date +%s.%N)
    t=$(python3 -c "print($t1 - $t0)")
    best=$(python3 -c "print(min(float('${best:-inf}'), $t))")
  done
  echo "$best"
}

# Reads column $2 of the first row of summary.csv in $1.
field() {
  python3 -c "import csv,sys; print(next(csv.DictReader(open(sys.argv[1])))[sys.argv[2]])" \
    "$1/summary.csv" "$2"
}

samples=1024
duration=2000.0
echo
echo "## Ship-hours per second (exposure mode, $samples records of $duration time units, dt = 0.04, T_n = 10 s)"
echo
echo "| sea | sample-steps | ship-hours | wall s | ship-hours/s |"
echo "|---|---|---|---|---|"
for sea in regular white_noise markov components64; do
  case $sea in
    regular) wave='amplitude = 0.05
omega = 0.9' ;;
    white_noise) wave='spectrum = "white_noise"
s0 = 0.001' ;;
    markov) wave='spectrum = "jonswap"
model = "markov"
amplitude = 0.1
omega = 0.85
gamma = 3.3' ;;
    components64) wave='spectrum = "jonswap"
amplitude = 0.1
omega = 0.85
gamma = 3.3
components = 64' ;;
  esac
  cat >"$work/$sea.toml" <<EOF
seed = 1
samples = $samples
[sim]
dt = 0.04
duration = $duration
[plant]
beta = 0.1
[wave]
$wave
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
[ship]
roll_period = 10.0
[exposure]
burn_in = 20.0
[[gains]]
name = "linear"
k1 = 0.3
k2 = 0.0
law = "no_feedforward"
EOF
  t=$(best_time "$work/$sea.toml" "$work/out-$sea")
  python3 - "$sea" "$samples" "$duration" "$t" "$(field "$work/out-$sea" capsizes_exposed)" <<'EOF'
import math, sys
sea, n, duration, t, k = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
assert k == "0", f"{sea}: {k} capsizes: the records did not run to the end"
steps = n * round(duration / 0.04)
hours = n * duration * 10.0 / (2 * math.pi) / 3600.0
print(f"| {sea} | {steps:.3g} | {hours:.1f} | {t:.2f} | {hours / t:.0f} |")
EOF
done

echo
echo "## Cost of p to ±20 % (95 %): sequential against a fixed size chosen in advance"
echo
echo "| p | sampler | samples | capsizes | p̂ | CP 95 % half-width / p̂ | stop | wall s |"
echo "|---|---|---|---|---|---|---|---|"
for p in 1e-2 1e-3 1e-4; do
  b=$(python3 -c "print(repr(1.0 / (1.0 - $p)))")
  fixed=$(python3 -c "import math; print(math.ceil((1.96 / 0.2) ** 2 * (1 - $p) / $p))")
  for mode in sequential fixed; do
    if [ "$mode" = sequential ]; then
      budget=$((1 << 21))
      sampling='[sampling]
relative_half_width = 0.2
block = 64'
    else
      # One block of the whole size: no target, so it stops at the budget (stop
      # reason `fixed`), and summary.csv carries the same Clopper-Pearson columns.
      budget=$fixed
      sampling="[sampling]
block = $fixed"
    fi
    cat >"$work/p-$p-$mode.toml" <<EOF
seed = 1
samples = $budget
[sim]
dt = 0.1
duration = 40.0
capsize_threshold = 1.05
[plant]
beta = 0.1
[wave]
amplitude = 0.0
omega = 1.0
[initial]
alpha = { dist = "uniform", low = 0.0, high = $b }
rate = 0.0
[controller]
law = "off"
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
$sampling
EOF
    t=$(best_time "$work/p-$p-$mode.toml" "$work/out-p-$p-$mode")
    d="$work/out-p-$p-$mode"
    python3 - "$p" "$mode" "$t" "$(field "$d" n)" "$(field "$d" capsized)" \
      "$(field "$d" capsize_cp_low)" "$(field "$d" capsize_cp_high)" "$(field "$d" stop_reason)" <<'EOF'
import sys
p, mode, t, n, k, lo, hi, stop = sys.argv[1:9]
n, k = int(n), int(k)
ph = k / n
width = f"{(float(hi) - float(lo)) / 2 / ph:.3f}" if k else "inf"
print(f"| {p} | {mode} | {n} | {k} | {ph:.4g} | {width} | {stop} | {float(t):.2f} |")
EOF
  done
done
echo
print_load after
