"""Ctrl-C stops a long rollpy.sweep (and run_batch) with KeyboardInterrupt, promptly.

A Python process starts a sweep of a study that would take about a minute; SIGINT
arrives 1 s later; the process must end with a KeyboardInterrupt traceback within 2 s.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from _rollcli import REPO

SWEEP = f"""
import sys, rollpy
study = str({str(REPO / "examples" / "resonance.toml")!r})
print("started", flush=True)
rollpy.sweep(rollpy.validate(study)["config"] | {{"samples": 8000}}, samples=False)
print("finished", flush=True)
"""

BATCH = """
import numpy as np, rollpy
print("started", flush=True)
rollpy.run_batch(dt=0.01, duration=2000.0, beta=0.1, amplitude=0.1, omega=np.linspace(0.5, 1.5, 20000), k1=2.0,
                 k2=3.0, mass=15.0, arm=3.0, eccentricity=1.0, omega_max=50.0, torque_scale=1e6)
print("finished", flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child needs POSIX")
@pytest.mark.parametrize("script", [SWEEP, BATCH], ids=["sweep", "run_batch"])
def test_sigint_stops_the_work_with_keyboard_interrupt(script: str) -> None:
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "started"
        time.sleep(1.0)
        assert p.poll() is None, "the work ended before the signal"
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=10)
        elapsed = time.monotonic() - sent
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert "finished" not in out
    assert "KeyboardInterrupt" in err, err
    assert p.returncode != 0
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"
