"""Ctrl-C stops a long rollpy.sweep (and run_batch) with KeyboardInterrupt, promptly.

A Python process starts work that would take about a minute. The signal is sent once the
work is under way: for the sweep, when its progress callback has seen samples done; for
run_batch, when a watcher thread of the child has seen the process use 0.3 s of CPU
beyond what it had used when the call started (only the batch's threads run then). The
process must end with a KeyboardInterrupt traceback and without finishing.
"""

from __future__ import annotations

import select
import signal
import subprocess
import sys
import time

import pytest
from _rollcli import REPO

SWEEP = f"""
import sys, rollpy
study = str({str(REPO / "examples" / "resonance.toml")!r})
said = []
def progress(done, total):
    if done > 0 and not said:
        said.append(1)
        print("working", flush=True)
rollpy.sweep(rollpy.validate(study)["config"] | {{"samples": 8000}}, samples=False, progress=progress)
print("finished", flush=True)
"""

BATCH = """
import threading, time
import numpy as np, rollpy
start = time.process_time()
def watch():
    while time.process_time() - start < 0.3:
        time.sleep(0.01)
    print("working", flush=True)
threading.Thread(target=watch, daemon=True).start()
rollpy.run_batch(dt=0.01, duration=2000.0, beta=0.1, amplitude=0.1, omega=np.linspace(0.5, 1.5, 20000), k1=2.0,
                 k2=3.0, mass=15.0, arm=3.0, eccentricity=1.0, omega_max=50.0, torque_scale=1e6)
print("finished", flush=True)
"""

# The uninterrupted work takes about a minute; rollpy checks for signals every 0.1 s and
# then waits for the batches in flight (a fraction of a second). Stopping within 10 s is
# then a margin of ten over what is expected, and still six times less than the work:
# the call was cancelled, not run to the end.
STOP_WITHIN = 10.0


@pytest.mark.not_in_ci("SIGINT to a child needs POSIX")
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child needs POSIX")
@pytest.mark.parametrize("script", [SWEEP, BATCH], ids=["sweep", "run_batch"])
def test_sigint_stops_the_work_with_keyboard_interrupt(script: str) -> None:
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None
        # A generous deadline for the first line only, so that a child that never gets
        # going fails the test instead of hanging it.
        ready, _, _ = select.select([p.stdout], [], [], 120.0)
        assert ready, "the work did not start within 120 s"
        assert p.stdout.readline().strip() == "working", "the work did not start"
        assert p.poll() is None, "the work ended before the signal"
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
        elapsed = time.monotonic() - sent
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert "finished" not in out
    assert "KeyboardInterrupt" in err, err
    assert p.returncode != 0
    assert elapsed < STOP_WITHIN, f"took {elapsed:.2f} s to stop"
