#!/usr/bin/env bash
# Runs the throughput workload (benches/workload.toml) with rollcli and with the numba peer
# (benches/peers/numba_workload.py), same samples and threads, and prints both figures.
#
#   bash benches/peers/compare.sh                 # 65 536 samples, 2 threads
#   SAMPLES=16384 THREADS=1 bash benches/peers/compare.sh
#
# Builds rollcli (cargo build --release -p rollcli) and installs numba and numpy into the
# repository's .venv when they are missing. Close other work first: both figures are
# wall-clock throughput, and the script reports how much CPU other processes used during
# each run (benches/peers/busy.py).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$repo"

SAMPLES="${SAMPLES:-65536}"
THREADS="${THREADS:-2}"
case "$SAMPLES$THREADS" in
  *[!0-9]*) echo "compare.sh: SAMPLES and THREADS must be positive integers" >&2; exit 2 ;;
esac

echo "== building rollcli" >&2
cargo build --release --quiet -p rollcli

if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv" >&2
  python3 -m venv .venv
fi
if ! .venv/bin/python -c "import numba, numpy" 2>/dev/null; then
  echo "== installing numba and numpy into .venv" >&2
  .venv/bin/pip install --quiet --disable-pip-version-check numba numpy
fi

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
busy=(.venv/bin/python benches/peers/busy.py)

echo "== load before the runs: $(uptime | sed 's/.*load average/load average/') ($(nproc) cores)"

echo "== rollcli sweep ($SAMPLES samples, $THREADS threads)"
"${busy[@]}" "busy during rollcli" \
  target/release/rollcli sweep benches/workload.toml -o "$tmp/sweep" --quiet \
  --threads "$THREADS" --set "samples=$SAMPLES" | tee "$tmp/busy.txt"
read -r roll_rate roll_wall roll_isa < <(.venv/bin/python - "$tmp/sweep/run.json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
print(r["sample_steps_per_second"], r["wall_seconds"], r.get("isa", "?"))
EOF
)
echo "rollcli: $roll_rate sample-steps/s (wall $roll_wall s, isa $roll_isa)"

echo "== numba ($SAMPLES samples, $THREADS threads)"
"${busy[@]}" "busy during numba" .venv/bin/python benches/peers/numba_workload.py \
  --samples "$SAMPLES" --threads "$THREADS" | tee -a "$tmp/busy.txt"
numba_line="$(grep '^numba: ' "$tmp/busy.txt")"
numba_rate="$(echo "$numba_line" | awk '{print $2}')"
numba_wall="$(echo "$numba_line" | sed -E 's/.* in ([0-9.]+) s.*/\1/')"

echo "== load after the runs: $(uptime | sed 's/.*load average/load average/')"
echo
.venv/bin/python - "$SAMPLES" "$THREADS" "$roll_rate" "$roll_wall" "$numba_rate" "$numba_wall" <<'EOF'
import sys
samples, threads = int(sys.argv[1]), int(sys.argv[2])
roll, roll_wall, numba, numba_wall = map(float, sys.argv[3:])
print(f"workload: benches/workload.toml, {samples} samples x 20000 steps, {threads} threads")
print(f"| {'implementation':<36} | {'sample-steps/s':>14} | {'wall s':>8} |")
print(f"|{'-' * 38}|{'-' * 16}|{'-' * 10}|")
print(f"| {'rollcli sweep (whole process)':<36} | {roll:>14.3e} | {roll_wall:>8.3f} |")
print(f"| {'numba, parallel, libm sin (kernel)':<36} | {numba:>14.3e} | {numba_wall:>8.3f} |")
print(f"rollcli / numba = {roll / numba:.1f}x")
EOF
grep "^busy during" "$tmp/busy.txt"
