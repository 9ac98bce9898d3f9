#!/usr/bin/env bash
# Runs every test of rollstab: Rust unit, integration and doc tests, then the Python
# tests (pytest) against the rollcli binary those tests built and the rollpy wheel. Python
# packages, and rollpy itself, go into .venv.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
pip_install() {
  .venv/bin/python -m pip install --quiet --disable-pip-version-check "$@"
}
pip_install -r tests/python/requirements.txt
# rollpy's build and test tools: maturin builds the wheel, mypy's stubtest checks the
# type stubs, Dask runs rollpy.distributed's tests.
pip_install "maturin>=1.9.4,<2" "numpy>=1.23" mypy "dask[distributed]>=2024.1"

# The rollpy wheel (release, abi3) builds beside the Rust tests, in a target directory of
# its own (cargo builds in one directory at a time). On 2 cores both builds are CPU-bound,
# so this saves little: it only fills the core that the wheel's single-crate phases
# leave idle. The same maturin command installs rollpy by hand (see
# crates/rollpy/README.md). Job control gives the build its own process group, so that a
# failing test stops it too.
rm -rf target/rollpy-wheel
wheel_log="$(mktemp)"
set -m
.venv/bin/maturin build --release --locked --quiet -m crates/rollpy/Cargo.toml \
  --interpreter .venv/bin/python -o target/rollpy-wheel --target-dir target/wheel \
  >"$wheel_log" 2>&1 &
wheel_pid=$!
set +m
trap 'kill -- -"$wheel_pid" 2>/dev/null || true; rm -f "$wheel_log"' EXIT

# rollpy has no Rust tests (it is tested through pytest below), so the workspace's
# `cargo test` needs no libpython.
cargo test --workspace --locked

if ! wait "$wheel_pid"; then
  cat "$wheel_log" >&2
  echo "test.sh: the rollpy wheel did not build" >&2
  exit 1
fi
cat "$wheel_log"
pip_install --force-reinstall --no-deps target/rollpy-wheel/rollpy-*.whl
# The stubs against the installed module, run from outside the source tree so that
# crates/rollpy/python/rollpy cannot shadow it.
repo="$PWD"
(cd "${TMPDIR:-/tmp}" && "$repo/.venv/bin/python" -m mypy.stubtest rollpy \
  --mypy-config-file "$repo/crates/rollpy/pyproject.toml" \
  --allowlist "$repo/crates/rollpy/stubtest-allowlist.txt")

# -rs lists every skipped test with its reason (tests/python/conftest.py fails a skip
# under CI unless the test says why it cannot run there); --durations=10 names the
# slowest tests, which decide how long CI takes. The rollcli binary is the one
# `cargo test` built (the dev profile, optimised, with debug assertions): no second build
# of the CLI in release, and the Python tests that compare rollpy's bits with rollcli's
# compare two builds with different profiles.
ROLLCLI="$PWD/target/debug/rollcli" .venv/bin/python -m pytest -q -rs --durations=10 tests/python
