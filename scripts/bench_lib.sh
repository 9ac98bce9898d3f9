# Shared by the benchmark scripts (scripts/*_bench.sh): source it from the repository's
# root. It sets $bin to the rollcli binary to measure and $work to a scratch directory
# removed on exit, and defines the helpers below.

# The binary: $ROLLCLI when set, else the release build (built first, niced, so a
# benchmark always measures the checkout's code).
if [ -n "${ROLLCLI:-}" ]; then
  bin="$ROLLCLI"
else
  nice -n 10 cargo build --release --locked -p rollcli --quiet
  bin="$PWD/target/release/rollcli"
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Prints the load average with a label (before, after): on a shared machine the numbers
# mean little without it.
print_load() {
  echo "load average $1: $(cut -d' ' -f1-3 /proc/loadavg)${2:+; $2}"
}

# Runs `rollcli sweep CONFIG` into OUT on THREADS threads, niced, and prints its wall time
# in seconds (one decimal).
timed_sweep() {
  local t0 t1
  t0=$(date +%s.%N)
  nice -n 10 "$bin" sweep "$1" -o "$2" --threads "$3" --quiet --force
  t1=$(date +%s.%N)
  python3 -c "print(round($t1 - $t0, 1))"
}

# One row of the rare-event tables from a [rare] run's summary.csv:
# rare_row SUMMARY TARGET PARAMETER WALL_SECONDS, the levels per run with LEVEL_DIGITS
# decimals (env, default 0).
rare_row() {
  python3 - "$@" <<'PY'
import csv, os, sys
summary, target, parameter, wall = sys.argv[1:5]
row = next(csv.DictReader(open(summary)))
p, lo, hi = (float(row[k]) for k in ("capsize_probability", "capsize_probability_low", "capsize_probability_high"))
steps, brute = int(row["sample_steps"]), float(row["brute_force_sample_steps"])
digits = int(os.environ.get("LEVEL_DIGITS", "0"))
levels = f"{float(row['levels_mean']):.{digits}f}"
print(f"| {target} | {parameter} | {p:.3e} | [{lo:.3e}, {hi:.3e}] | {row['runs']} | {levels} | {wall} | {steps:.3e} | {brute:.3e} | {brute / steps:.0f} |")
PY
}
