#!/usr/bin/env bash
# Time-bounded fuzzing of study-file parsing and validation.
#
# With nightly Rust and cargo-fuzz (`cargo install cargo-fuzz`): libFuzzer runs the target
# fuzz/fuzz_targets/config.rs for FUZZ_SECONDS (default 60), seeded with examples/*.toml and
# tests/bad_configs/*.toml, with the dictionary fuzz/config.dict. A crash leaves its input in
# fuzz/artifacts/config/ and fails the script.
#
# Otherwise (or with FUZZ_MODE=fallback): the stable-Rust fallback, the property test
# props::fuzz::fuzz_fallback_mutated_study_files_never_panic of tests/props.rs, which feeds
# mutations of the same files through the same harness (fuzz/harness.rs), round after round
# of PROPTEST_CASES inputs (default 2000) until FUZZ_SECONDS have passed.
#
# FUZZ_INSTALL=1 installs cargo-fuzz (cargo install) first when nightly is there without it
# (about 2 minutes). Either way the last lines say which ran, for how long, on how many
# inputs. The fallback fails when its test did not run (0 tests selected) or fed nothing.
set -euo pipefail
cd "$(dirname "$0")/.."

FUZZ_SECONDS="${FUZZ_SECONDS:-60}"
FUZZ_MODE="${FUZZ_MODE:-auto}"

have_cargo_fuzz() {
  cargo +nightly --version >/dev/null 2>&1 && cargo +nightly fuzz --version >/dev/null 2>&1
}

if [ "${FUZZ_INSTALL:-0}" = 1 ] && [ "$FUZZ_MODE" != fallback ] && ! have_cargo_fuzz \
  && cargo +nightly --version >/dev/null 2>&1; then
  cargo install --locked cargo-fuzz
fi

if [ "$FUZZ_MODE" != fallback ] && have_cargo_fuzz; then
  corpus=fuzz/corpus/config
  mkdir -p "$corpus"
  for f in examples/*.toml tests/bad_configs/*.toml; do
    cp "$f" "$corpus/seed-$(basename "$(dirname "$f")")-$(basename "$f")"
  done
  echo "fuzz.sh: cargo-fuzz (libFuzzer, $(cargo +nightly --version)) for ${FUZZ_SECONDS} s" >&2
  cargo +nightly fuzz run config "$corpus" -- \
    -max_total_time="$FUZZ_SECONDS" -dict=fuzz/config.dict \
    -rss_limit_mb=2048 -timeout=30 -max_len=16384 -print_final_stats=1
  echo "fuzz.sh: cargo-fuzz ran ${FUZZ_SECONDS} s without a crash; corpus: $(ls "$corpus" | wc -l) files" >&2
else
  if [ "$FUZZ_MODE" = fallback ]; then
    why="FUZZ_MODE=fallback"
  else
    why="no nightly cargo with cargo-fuzz"
  fi
  echo "fuzz.sh: $why; running the stable proptest fallback for ${FUZZ_SECONDS} s" >&2
  # --workspace, as scripts/test.sh: the same feature set, so nothing is rebuilt; --test
  # tests: only the integration tests hold the fallback. A renamed or filtered-out test
  # would run nothing and pass, so the output must show exactly this test passing, and
  # the inputs it fed the harness.
  test_name=props::fuzz::fuzz_fallback_mutated_study_files_never_panic
  log="$(mktemp)"
  trap 'rm -f "$log"' EXIT
  ROLLSTAB_FUZZ_SECONDS="$FUZZ_SECONDS" PROPTEST_CASES="${PROPTEST_CASES:-2000}" \
    cargo test --workspace --locked --test tests -- "$test_name" --exact --nocapture 2>&1 \
    | tee "$log"
  if ! grep -q "^running 1 test$" "$log" || ! grep -q "^test result: ok\. 1 passed" "$log"; then
    echo "fuzz.sh: the fallback test $test_name did not run and pass" >&2
    exit 1
  fi
  inputs="$(sed -n 's/^fuzz fallback: \([0-9]*\) inputs.*/\1/p' "$log" | tail -1)"
  if [ -z "$inputs" ] || [ "$inputs" -eq 0 ]; then
    echo "fuzz.sh: the fallback fed no input to the harness" >&2
    exit 1
  fi
  echo "fuzz.sh: the proptest fallback ran $inputs inputs without a panic" >&2
fi
