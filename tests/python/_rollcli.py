"""Shared helpers of the Python tests: where the rollcli binary is."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXE = ".exe" if os.name == "nt" else ""


def find_rollcli() -> Path:
    env = os.environ.get("ROLLCLI")
    if env:
        path = Path(env)
        if not path.is_file():
            pytest.fail(f"ROLLCLI={env} is not a file")
        return path
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    candidates = [target / profile / f"rollcli{EXE}" for profile in ("release", "debug")]
    for path in candidates:
        if path.is_file():
            return path
    pytest.fail(
        "the rollcli binary was not found at "
        + " or ".join(str(p) for p in candidates)
        + ": build it with `cargo build --release -p rollcli` or set ROLLCLI=/path/to/rollcli"
    )
