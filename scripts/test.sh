#!/usr/bin/env bash
# Runs every test of rollstab: Rust unit, integration and doc tests, then the Python
# tests (pytest) against the release build of rollcli. Python packages go into .venv.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt

cargo test --workspace --locked
cargo build --release --locked -p rollcli
ROLLCLI="$PWD/target/release/rollcli" .venv/bin/python -m pytest -q tests/python
