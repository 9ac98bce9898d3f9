#!/usr/bin/env bash
# Checks that a change leaves every result unchanged: runs every example and the
# benchmark workload with two rollcli binaries and compares their output files byte for
# byte (summary.csv, samples.csv, trajectories.mcap; run.json holds wall times, so only
# its study hash is compared). Studies the base refuses (they use options it does not
# have) are skipped and listed.
#
#   scripts/same_outputs.sh BASE [NEW]
#
# BASE and NEW are rollcli binaries, or git revisions (built into a scratch worktree).
# NEW defaults to this checkout's target/release/rollcli (built if missing). Exit 0 when
# every file is identical, 1 with the list of differences otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"
[ $# -ge 1 ] || { echo "usage: $0 BASE [NEW]" >&2; exit 2; }
scratch=$(mktemp -d)
trap 'git -C "$repo" worktree remove --force "$scratch/tree" >/dev/null 2>&1 || true; rm -rf "$scratch"' EXIT

binary() {
  if [ -x "$1" ] && [ -f "$1" ]; then
    echo "$1"
    return
  fi
  git -C "$repo" worktree add --detach "$scratch/tree" "$1" >/dev/null 2>&1
  (cd "$scratch/tree" && CARGO_TARGET_DIR="$repo/target/same-outputs" \
    cargo build --release --locked -q -p rollcli >&2)
  cp "$repo/target/same-outputs/release/rollcli" "$scratch/rollcli-base"
  git -C "$repo" worktree remove --force "$scratch/tree" >/dev/null
  echo "$scratch/rollcli-base"
}

base=$(binary "$1")
if [ $# -ge 2 ]; then
  new=$(binary "$2")
else
  cargo build --release --locked -q -p rollcli
  new="$repo/target/release/rollcli"
fi

studies=(examples/*.toml benches/workload.toml)
status=0
for study in "${studies[@]}"; do
  name=$(basename "$study" .toml)
  # A study that uses options the base does not have cannot be compared (it is new).
  if ! "$base" validate "$study" >/dev/null 2>&1; then
    echo "skipped $name: the base refuses it (options it does not have)"
    continue
  fi
  for which in base new; do
    exe=$base
    [ "$which" = new ] && exe=$new
    "$exe" sweep "$study" -o "$scratch/$which/$name" --samples --trajectories --quiet --force
  done
  for f in summary.csv samples.csv trajectories.mcap; do
    if ! cmp -s "$scratch/base/$name/$f" "$scratch/new/$name/$f"; then
      echo "DIFFERS: $name/$f"
      status=1
    fi
  done
  hash() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["config_hash"])' "$1"; }
  if [ "$(hash "$scratch/base/$name/run.json")" != "$(hash "$scratch/new/$name/run.json")" ]; then
    echo "DIFFERS: $name/run.json config_hash"
    status=1
  fi
  echo "checked $name"
done
[ $status -eq 0 ] && echo "every output file is identical (every study the base can run)"
exit $status
