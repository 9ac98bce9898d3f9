#!/usr/bin/env bash
# Instructions per sample-step of the kernel, by callgrind: the workload
# (benches/workload.toml, 1 thread) alone and with each option of `cargo bench -p rollcli
# -- detailed`. Instruction counts are deterministic, so they compare two builds where
# wall times cannot: on a shared virtual machine the same run varies by ±50 %.
#
# Each run is 256 samples × 5000 steps; a run of 2 steps is subtracted (start-up, parsing,
# output), and the rest divided by the 256 × 4998 sample-steps between them. valgrind runs AVX2 code at most
# (not AVX-512), so the default instruction set is AVX2 (--isa to change it: scalar,
# baseline, avx2).
#
# Usage: bash benches/instructions.sh [ROLLCLI_BINARY] [--isa ISA]
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-target/release/rollcli}"
isa=avx2
if [ "${2:-}" = "--isa" ]; then
  isa="${3:?--isa needs a value}"
fi
command -v valgrind > /dev/null || { echo "benches/instructions.sh needs valgrind" >&2; exit 1; }
[ -x "$bin" ] || { echo "no rollcli binary at $bin (cargo build --release -p rollcli)" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

samples=256
steps=5000
# Instructions of one run of the workload with extra `--set`s ($@).
count() {
  valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" "$bin" sweep \
    benches/workload.toml --set samples=$samples --threads 1 --isa "$isa" -q \
    -o "$work/out" --force "$@" 2>&1 |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}

base="$(count --set sim.duration=0.002)"
echo "rollcli: $bin; --isa $isa; $samples samples × $steps steps; start-up $base instructions"
printf '| option | instructions per sample-step |\n|---|---|\n'
# The options of `detailed` in benches/throughput.rs, as --set overrides: keep them in step.
while IFS='|' read -r name sets; do
  # shellcheck disable=SC2086
  total="$(count --set sim.duration=5.0 $sets)"
  awk -v n="$name" -v t="$total" -v b="$base" -v s=$((samples * (steps - 2))) \
    'BEGIN { printf "| %s | %.0f |\n", n, (t - b) / s }'
done <<'OPTIONS'
the paper's workload|
no_feedforward|--set gains.0.law="no_feedforward"
digital_noise_delay|--set sim.control_period=0.005 --set controller.noise_alpha=0.01 --set controller.delay=0.01
rate_limit_reversal|--set actuator.rate_limit=1000.0 --set actuator.reversal_time=0.05
mechanism|--set actuator.model="mechanism"
jonswap_64|--set wave.spectrum="jonswap" --set wave.amplitude=0.5
OPTIONS
