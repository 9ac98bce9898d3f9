#!/usr/bin/env bash
# Instructions per sample-step of the kernel, by callgrind: the workload
# (benches/workload.toml, 1 thread) alone and with each option of `cargo bench -p rollcli
# -- detailed`. Instruction counts are deterministic, so they compare two builds where
# wall times cannot: on a shared virtual machine the same run varies by ±50 %.
#
# Each run is 256 samples × 5000 steps; a run of 20 steps with the same options is
# subtracted (start-up, parsing, output), and the rest divided by the 256 × 4980
# sample-steps between them. (20 steps, not fewer: a study refuses a delay longer than
# its run, and the digital controller's is 10 steps.) valgrind runs AVX2 code at most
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
# The short run whose count is subtracted: start-up, parsing and output, and any option's
# set-up (a sea's components, a controller's delay line).
short_steps=20
# Instructions of one run of the workload ($config, default benches/workload.toml) with
# extra `--set`s ($@).
count() {
  valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" "$bin" sweep \
    "${config:-benches/workload.toml}" --set samples=$samples --threads 1 --isa "$isa" -q \
    -o "$work/out" --force "$@" 2>&1 |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}

echo "rollcli: $bin; --isa $isa; $samples samples × $steps steps, less a run of $short_steps steps"
printf '| option | instructions per sample-step |\n|---|---|\n'
# One row: option name $1, config $2 (empty: the workload), the `--set`s $3; the run of
# $short_steps steps with the same options is subtracted, so each option's own start-up is
# not counted. (The workload's dt is 1e-3.)
row() {
  local total start
  # shellcheck disable=SC2086
  total="$(config="$2" count --set sim.duration="$(awk -v n=$steps 'BEGIN { print n * 1e-3 }')" $3)"
  # shellcheck disable=SC2086
  start="$(config="$2" count --set sim.duration="$(awk -v n=$short_steps 'BEGIN { print n * 1e-3 }')" $3)"
  awk -v n="$1" -v t="$total" -v b="$start" -v s=$((samples * (steps - short_steps))) \
    'BEGIN { printf "| %s | %.0f |\n", n, (t - b) / s }'
}
# The options of `detailed` in benches/throughput.rs, as --set overrides: keep them in step.
while IFS='|' read -r name sets; do
  row "$name" "" "$sets"
done <<'OPTIONS'
the paper's workload|
no_feedforward|--set gains.0.law="no_feedforward"
digital_noise_delay|--set sim.control_period=0.005 --set controller.noise_alpha=0.01 --set controller.delay=0.01
rate_limit_reversal|--set actuator.rate_limit=1000.0 --set actuator.reversal_time=0.05
mechanism|--set actuator.model="mechanism"
jonswap_64|--set wave.spectrum="jonswap" --set wave.amplitude=0.5
OPTIONS

# The digital controller's parts, and the seas that draw normals at every step (beyond
# the bench's list). White noise has no amplitude or frequency: its config is the
# workload's with the [wave] table replaced.
while IFS='|' read -r name sets; do
  row "$name" "" "$sets"
done <<'PARTS'
digital sampling alone|--set sim.control_period=0.005
digital with noise|--set sim.control_period=0.005 --set controller.noise_alpha=0.01
digital with delay|--set sim.control_period=0.005 --set controller.delay=0.01
markov_sea_8|--set wave.spectrum="jonswap" --set wave.model="markov" --set wave.omega=0.9 --set wave.amplitude=0.5
PARTS
awk '/^\[wave\]/ { print "[wave]\nspectrum = \"white_noise\"\ns0 = 0.001\n"; skip = 1; next }
     /^\[/ { skip = 0 } !skip' benches/workload.toml > "$work/white_noise.toml"
printf 'law = "no_feedforward"\n' >> "$work/white_noise.toml"
row "white_noise (s0 = 0.001, no_feedforward)" "$work/white_noise.toml" ""
