#!/usr/bin/env bash
# Soak test of checkpoints and resume: a sweep is stopped again and again at random
# moments by a random one of SIGKILL, SIGTERM, SIGINT and SIGHUP, and resumed each
# time; every run that completes, and the last, must give files byte-identical to an
# uninterrupted run.
#
#   scripts/soak.sh            # at least SOAK_CYCLES (default 60) signals that land
#                              # mid-run, within SOAK_SECONDS (default 900)
#
# SOAK_SEED (default 1) makes the moments and signals reproducible. The study is the
# 16-cell one of tests/reliability.rs, scaled up so that a run takes about a second;
# checkpoints come every 50 ms (ROLLCLI_CHECKPOINT_SECONDS) and pieces are of 4 cells
# (ROLLCLI_SAMPLES_IN_FLIGHT), so that a signal lands between, inside and after them.
# Exit 0 with a summary line, 1 at the first difference (its files are kept).
set -euo pipefail
cd "$(dirname "$0")/.."

CYCLES="${SOAK_CYCLES:-60}"
SECONDS_MAX="${SOAK_SECONDS:-900}"
RANDOM="${SOAK_SEED:-1}"

cargo build --release --locked -q -p rollcli
bin="$PWD/target/release/rollcli"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

cat > study.toml <<'EOF'
seed = 11
samples = 256
design = "latin"
[sim]
dt = 0.002
duration = 6.0
settling_band = 0.02
[plant]
beta = { dist = "uniform", low = 0.2, high = 0.6 }
[wave]
amplitude = { from = 0.0, to = 0.3, steps = 16 }
omega = 2.0
phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 0.08
[initial]
alpha = { dist = "uniform", low = -0.5, high = 0.5 }
[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
[[gains]]
name = "weak"
k1 = 0.1
k2 = 0.0
[output]
samples = true
trajectories = true
record_every = 50
EOF

export ROLLCLI_CHECKPOINT_SECONDS=0.05 ROLLCLI_SAMPLES_IN_FLIGHT=1024
files=(summary.csv samples.csv trajectories.mcap)

start=$(date +%s.%N)
"$bin" sweep study.toml -o clean --quiet
whole=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.3f", b - a }')
echo "soak: an uninterrupted run takes ${whole} s" >&2

same() {
  for f in "${files[@]}"; do
    if ! cmp -s "clean/$f" "$1/$f"; then
      echo "soak: $f differs after $landed signals (kept in $work/$1)" >&2
      trap - EXIT
      exit 1
    fi
  done
}

signals=(KILL TERM INT HUP)
declare -A by_signal=([KILL]=0 [TERM]=0 [INT]=0 [HUP]=0)
landed=0 completed=0 began=$(date +%s)
while [ "$landed" -lt "$CYCLES" ]; do
  if [ $(( $(date +%s) - began )) -gt "$SECONDS_MAX" ]; then
    echo "soak: only $landed of $CYCLES signals landed in ${SECONDS_MAX} s" >&2
    exit 1
  fi
  sig=${signals[$((RANDOM % 4))]}
  # A moment within the first 60 % of a whole run (the run left after a resume is
  # shorter, so some signals come after it finished: that run is then checked).
  wait_s=$(awk -v w="$whole" -v r="$RANDOM" 'BEGIN { printf "%.3f", w * 0.6 * r / 32767 }')
  "$bin" sweep study.toml -o out --resume --quiet 2>/dev/null &
  pid=$!
  sleep "$wait_s"
  if kill -0 "$pid" 2>/dev/null && kill -s "$sig" "$pid" 2>/dev/null; then
    landed=$((landed + 1))
    by_signal[$sig]=$((by_signal[$sig] + 1))
  fi
  code=0
  wait "$pid" || code=$?
  case "$code" in
    0)
      same out
      completed=$((completed + 1))
      rm -rf out
      ;;
    130 | 143 | 129 | 137) ;;
    *)
      echo "soak: the sweep exited $code after SIG$sig" >&2
      exit 1
      ;;
  esac
  # A final file exists only complete.
  for f in summary.csv samples.csv; do
    if [ -f "out/$f" ] && ! cmp -s "clean/$f" "out/$f"; then
      echo "soak: out/$f is incomplete after SIG$sig" >&2
      trap - EXIT
      exit 1
    fi
  done
done
"$bin" sweep study.toml -o out --resume --quiet
same out
echo "soak: $landed signals landed mid-run (SIGKILL ${by_signal[KILL]}, SIGTERM ${by_signal[TERM]}, SIGINT ${by_signal[INT]}, SIGHUP ${by_signal[HUP]}), $((completed + 1)) runs completed, every one byte-identical to the uninterrupted run"
