#!/usr/bin/env bash
# Mutation testing of rollcore with cargo-mutants: each mutant is one small edit of the
# code (an operator swapped, a return value replaced, a condition negated); the suite
# should fail on every mutant that changes behaviour. Survivors are either killed by a
# new test or listed, with the reason they are equivalent, in tests/mutants-equivalent.txt.
#
# The tests run against each mutant are rollcore's unit and doc tests and the integration
# tests (`tests/`, run as rollcli's test target), built with the dev profile, which is
# optimised (the oracles integrate millions of steps). rollcore has 6 463 mutants
# (`cargo mutants --list --package rollcore`), each a rebuild of rollcore's test targets
# (about 16 min on 2 cores) plus the suite: the whole run takes thousands of CPU hours,
# so it runs in shards that add up to the whole:
#
#   MUTANTS_SHARD=0/40 bash scripts/mutants.sh      # one fortieth, round-robin
#   MUTANTS_FILE='crates/rollcore/src/results/stats.rs' bash scripts/mutants.sh
#
# Environment: MUTANTS_SHARD (k/n, default all), MUTANTS_FILE (a glob, default all of
# rollcore), MUTANTS_JOBS (parallel builds, default 1: each build already uses every
# core), MUTANTS_OUT (default target/mutants), MUTANTS_TIMEOUT (seconds per test run,
# default 1800, three times the suite), MUTANTS_IN_PLACE=1 (mutate this checkout,
# restored after each mutant, instead of a copy). Results: $MUTANTS_OUT/mutants.out/
# (caught.txt, missed.txt, unviable.txt, timeout.txt, outcomes.json). The script prints
# the four counts and exits 1 when a missed mutant is not listed as equivalent.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! cargo mutants --version >/dev/null 2>&1; then
  cargo install --locked cargo-mutants
fi

out="${MUTANTS_OUT:-target/mutants}"
mkdir -p "$out"
# The integration tests take about 9 min on 2 cores: the timeout is set, not derived from
# a baseline that cargo-mutants runs on rollcore's unit tests alone.
args=(--package rollcore --test-package rollcore,rollcli
  --timeout "${MUTANTS_TIMEOUT:-1800}" --build-timeout 1800 --output "$out")
if [ "${MUTANTS_IN_PLACE:-0}" = 1 ]; then
  # Mutates this checkout (restored after each mutant) and keeps its target directory
  # warm; use it in a checkout of its own. One mutant at a time.
  args+=(--in-place)
else
  args+=(--jobs "${MUTANTS_JOBS:-1}")
fi
if [ -n "${MUTANTS_SHARD:-}" ]; then
  args+=(--shard "$MUTANTS_SHARD" --sharding round-robin)
fi
if [ -n "${MUTANTS_FILE:-}" ]; then
  args+=(--file "$MUTANTS_FILE")
fi

# cargo-mutants exits 2 when mutants were missed, 3 on timeouts: the counts below decide.
status=0
cargo mutants "${args[@]}" || status=$?
if [ "$status" -ne 0 ] && [ "$status" -ne 2 ] && [ "$status" -ne 3 ]; then
  echo "cargo mutants failed (exit $status)" >&2
  exit "$status"
fi

res="$out/mutants.out"
count() { if [ -f "$res/$1" ]; then grep -c . "$res/$1" || true; else echo 0; fi; }
echo "caught $(count caught.txt), missed $(count missed.txt), unviable $(count unviable.txt), timeout $(count timeout.txt)"

# Every missed mutant must be listed as equivalent (the line of missed.txt, then " # why").
unexplained=0
if [ -f "$res/missed.txt" ]; then
  while IFS= read -r m; do
    [ -z "$m" ] && continue
    if ! grep -qF -- "$m #" tests/mutants-equivalent.txt 2>/dev/null; then
      echo "missed, not explained: $m"
      unexplained=$((unexplained + 1))
    fi
  done <"$res/missed.txt"
fi
if [ "$unexplained" -gt 0 ]; then
  echo "$unexplained missed mutant(s) need a test or a reason in tests/mutants-equivalent.txt" >&2
  exit 1
fi
