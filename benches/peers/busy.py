#!/usr/bin/env python3
"""Runs a command and reports how busy the rest of the machine was meanwhile.

    python benches/peers/busy.py LABEL CMD [ARGS...]

After CMD exits (its output passes through), prints one line to stdout:

    LABEL: others used X core-s in Y s wall (Z % of N cores); CMD used W core-s

"others" is the CPU time the whole machine spent (from /proc/stat) minus CMD's own (its
children's rusage). Near 0 % means the throughput figure was measured on a quiet machine.
Exits with CMD's exit code. Linux only (prints "unknown" elsewhere).
"""

import os
import resource
import subprocess
import sys
import time


def busy_seconds() -> float | None:
    try:
        with open("/proc/stat") as fh:
            f = [int(v) for v in fh.readline().split()[1:]]
    except OSError:
        return None
    # user nice system idle iowait irq softirq steal ...: all but idle and iowait.
    busy = sum(f[:8]) - f[3] - f[4]
    return busy / os.sysconf("SC_CLK_TCK")


def main() -> int:
    label, cmd = sys.argv[1], sys.argv[2:]
    b0, r0, t0 = busy_seconds(), resource.getrusage(resource.RUSAGE_CHILDREN), time.monotonic()
    rc = subprocess.call(cmd)
    b1, r1, t1 = busy_seconds(), resource.getrusage(resource.RUSAGE_CHILDREN), time.monotonic()
    own = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    wall, cores = t1 - t0, os.cpu_count() or 1
    if b0 is None or b1 is None:
        print(f"{label}: others' CPU use unknown; {wall:.2f} s wall, own {own:.2f} core-s")
    else:
        others = max(0.0, (b1 - b0) - own)
        print(f"{label}: others used {others:.2f} core-s in {wall:.2f} s wall "
              f"({100 * others / (wall * cores):.0f} % of {cores} cores); own {own:.2f} core-s")
    return rc


if __name__ == "__main__":
    sys.exit(main())
