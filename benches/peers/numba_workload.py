#!/usr/bin/env python3
"""The throughput workload of benches/workload.toml, written the way a numba user would.

Plant (14)       a'' = -beta a' - a + a^2 + F sin(Omega t) + u
Controller (15)  u_cmd = -F sin(Omega t) - k1 a' - a^2 - k2 a   (exact wave knowledge)
Actuator         u = clamp(u_cmd, +-2 m |A| B omega_max^2), at every RK4 stage

Classical RK4, one sample per prange iteration, the wave's sine from libm (np.sin) at each
distinct stage time, and the same per-sample metrics as rollcli in O(1) memory. The
per-sample parameters are drawn with numpy's default_rng, so they are not rollcli's draws:
`--check` compares summary statistics with `rollcli sweep` (within standard errors), and
also replays rollcli's own draws (from its samples.csv) through this kernel sample by
sample.

    python benches/peers/numba_workload.py [--samples N] [--threads P] [--check]

The throughput printed is samples x steps / seconds of drawing, simulating and
summarising, after a JIT warm-up on a tiny run (its time is printed separately). It
excludes interpreter start-up, `import numba` and compilation, which rollcli's
whole-process figure includes.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
WORKLOAD = REPO / "benches" / "workload.toml"
SEED = 20240613  # numpy's stream; deliberately unrelated to rollcli's Philox seed


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=65536, help="samples (default 65536)")
    p.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    p.add_argument("--check", action="store_true",
                   help="compare with `rollcli sweep` on the same workload (use a small --samples, e.g. 4096)")
    p.add_argument("--workload", type=Path, default=WORKLOAD, help="study file (default benches/workload.toml)")
    p.add_argument("--rollcli", type=Path, default=REPO / "target" / "release" / "rollcli",
                   help="rollcli binary for --check (default target/release/rollcli)")
    p.add_argument("--seed", type=int, default=SEED, help="numpy default_rng seed")
    a = p.parse_args(argv)
    if a.samples < 1:
        p.error("--samples must be at least 1")
    if a.threads is not None and a.threads < 1:
        p.error("--threads must be at least 1")
    return a


ARGS = parse_args(sys.argv[1:])
# numba's pool size is fixed at import; allow asking for more threads than cores.
if ARGS.threads is not None and ARGS.threads > (os.cpu_count() or 1):
    os.environ["NUMBA_NUM_THREADS"] = str(ARGS.threads)

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit, prange  # noqa: E402


# --------------------------------------------------------------------------------------
# The workload, read from the study file (so the two cannot drift apart silently).


def _uniform(section: dict, key: str) -> tuple[float, float]:
    v = section[key]
    if not (isinstance(v, dict) and v.get("dist") == "uniform"):
        raise SystemExit(f"workload: expected {key} = {{ dist = \"uniform\", ... }}, got {v!r}")
    return float(v["low"]), float(v["high"])


def load_workload(path: Path) -> dict:
    c = tomllib.loads(path.read_text())
    sim, wave, act, ini = c["sim"], c["wave"], c["actuator"], c["initial"]
    (gains,) = c["gains"]
    if float(wave.get("phase", 0.0)) != 0.0 or float(ini.get("rate", 0.0)) != 0.0:
        raise SystemExit("workload: this kernel assumes wave phase 0 and alpha'0 = 0")
    if c.get("estimate") or "control_period" in sim or wave.get("ramp_time", 0.0):
        raise SystemExit("workload: this kernel assumes exact, continuous control and no ramp")
    dt, duration = float(sim["dt"]), float(sim["duration"])
    return {
        "samples": int(c["samples"]),
        "dt": dt,
        "steps": int(round(duration / dt)),
        "band": float(sim.get("settling_band", 0.01)),
        "threshold": float(sim.get("capsize_threshold", 1.0)),
        "beta": _uniform(c["plant"], "beta"),
        "amplitude": _uniform(wave, "amplitude"),
        "omega": _uniform(wave, "omega"),
        "alpha0": _uniform(ini, "alpha"),
        "k1": float(gains["k1"]),
        "k2": float(gains["k2"]),
        # T = 2 m |A| B w^2 / torque_scale: torque per w^2 and the clamp 2 m |A| B w_max^2.
        "per_w2": 2.0 * act["mass"] * act["arm"] * act["eccentricity"] / act.get("torque_scale", 1.0),
        "omega_max": float(act["omega_max"]),
    }


# --------------------------------------------------------------------------------------
# The kernel.


@njit(parallel=True, fastmath=False)
def simulate(beta, amp, om, alpha0, k1, k2, u_max, per_w2, w_max, dt, steps, band, thr,
             capsized, capsize_time, settled, settling_time, peak_abs, rms, sat_frac,
             episodes, peak_omega, effort):
    n_samples = beta.shape[0]
    h = dt
    half = 0.5 * dt
    limit = 1e100
    for i in prange(n_samples):
        b = beta[i]
        f = amp[i]
        w = om[i]
        x = alpha0[i]
        v = 0.0
        # metrics
        a = abs(x)
        inside = a <= band
        crossed = False
        cross_n = 0.0
        cross_prev = 0.0
        cross_now = 0.0
        prev_abs = a
        peak = a
        sum_sq = x * x
        sat_steps = 0.0
        n_episodes = 0
        sat_prev = False
        peak_u2 = 0.0
        eff = 0.0
        stopped = False
        caps = False
        stop_n = 0.0
        stop_prev = 0.0
        stop_now = 0.0

        s_start = f * np.sin(w * 0.0)
        for n in range(steps):
            t = n * h
            s_mid = f * np.sin(w * (t + half))
            s_end = f * np.sin(w * (t + h))

            # stage 1
            c1 = -s_start - k1 * v - x * x - k2 * x
            u1 = min(max(c1, -u_max), u_max)
            dx1 = v
            dv1 = -(b * v) - x + x * x + s_start + u1
            # stage 2
            x2 = x + dx1 * half
            v2 = v + dv1 * half
            c2 = -s_mid - k1 * v2 - x2 * x2 - k2 * x2
            u2 = min(max(c2, -u_max), u_max)
            dx2 = v2
            dv2 = -(b * v2) - x2 + x2 * x2 + s_mid + u2
            # stage 3
            x3 = x + dx2 * half
            v3 = v + dv2 * half
            c3 = -s_mid - k1 * v3 - x3 * x3 - k2 * x3
            u3 = min(max(c3, -u_max), u_max)
            dx3 = v3
            dv3 = -(b * v3) - x3 + x3 * x3 + s_mid + u3
            # stage 4
            x4 = x + dx3 * h
            v4 = v + dv3 * h
            c4 = -s_end - k1 * v4 - x4 * x4 - k2 * x4
            u4 = min(max(c4, -u_max), u_max)
            dx4 = v4
            dv4 = -(b * v4) - x4 + x4 * x4 + s_end + u4

            xn = x + (dx1 + dx4 + (dx2 + dx3) * 2.0) * (h / 6.0)
            vn = v + (dv1 + dv4 + (dv2 + dv3) * 2.0) * (h / 6.0)

            # actuation: saturation from the stage-0 command, |u| peak, RK4 quadrature of u^2
            sat = abs(c1) > u_max
            if sat:
                sat_steps += 1.0
                if not sat_prev:
                    n_episodes += 1
            sat_prev = sat
            u1_sq = u1 * u1
            if u1_sq > peak_u2:
                peak_u2 = u1_sq
            eff += u1_sq + u4 * u4 + (u2 * u2 + u3 * u3) * 2.0

            # capsize (or divergence / NaN) stops the sample at its last finite state
            if not (xn <= thr and xn >= -limit and abs(vn) <= limit):
                stopped = True
                caps = xn > thr
                stop_n = float(n)
                stop_prev = x
                stop_now = xn
                break
            x = xn
            v = vn
            s_start = s_end

            # sample point n + 1
            a = abs(x)
            now_inside = a <= band
            if now_inside and not inside:
                crossed = True
                cross_n = float(n)
                cross_prev = prev_abs
                cross_now = a
            inside = now_inside
            prev_abs = a
            if a > peak:
                peak = a
            sum_sq += x * x

        steps_run = stop_n + 1.0 if stopped else float(steps)
        capsized[i] = caps
        if caps:
            frac = 1.0
            if math.isfinite(stop_now) and stop_now > stop_prev:
                frac = min(max((thr - stop_prev) / (stop_now - stop_prev), 0.0), 1.0)
            capsize_time[i] = (stop_n + frac) * h
        else:
            capsize_time[i] = np.nan
        if (not stopped) and inside:
            settled[i] = True
            if crossed:
                frac = 1.0
                if cross_prev > cross_now:
                    frac = min(max((cross_prev - band) / (cross_prev - cross_now), 0.0), 1.0)
                settling_time[i] = (cross_n + frac) * h
            else:
                settling_time[i] = 0.0
        else:
            settled[i] = False
            settling_time[i] = np.nan
        peak_abs[i] = peak
        rms[i] = math.sqrt(sum_sq / (stop_n + 1.0 if stopped else steps + 1.0))
        sat_frac[i] = sat_steps / steps_run
        episodes[i] = n_episodes
        peak_omega[i] = min(math.sqrt(math.sqrt(peak_u2) / per_w2), w_max)
        effort[i] = eff * (h / 6.0)


METRICS = ["capsized", "capsize_time", "settled", "settling_time", "peak_abs_alpha",
           "rms_alpha", "saturated_fraction", "saturation_episodes", "peak_omega",
           "control_effort"]


def run(wl: dict, beta, amp, om, alpha0, steps: int | None = None) -> dict:
    n = beta.shape[0]
    out = {
        "capsized": np.zeros(n, np.bool_), "capsize_time": np.empty(n),
        "settled": np.zeros(n, np.bool_), "settling_time": np.empty(n),
        "peak_abs_alpha": np.empty(n), "rms_alpha": np.empty(n),
        "saturated_fraction": np.empty(n), "saturation_episodes": np.zeros(n, np.int64),
        "peak_omega": np.empty(n), "control_effort": np.empty(n),
    }
    u_max = wl["per_w2"] * wl["omega_max"] ** 2
    simulate(beta, amp, om, alpha0, wl["k1"], wl["k2"], u_max, wl["per_w2"], wl["omega_max"],
             wl["dt"], wl["steps"] if steps is None else steps, wl["band"], wl["threshold"],
             *(out[k] for k in METRICS))
    return out


def draw(wl: dict, n: int, seed: int):
    rng = np.random.default_rng(seed)
    return tuple(rng.uniform(*wl[k], size=n) for k in ("beta", "amplitude", "omega", "alpha0"))


# --------------------------------------------------------------------------------------
# Summary statistics with standard errors.


def stats(m: dict) -> dict[str, tuple[float, float]]:
    """(value, standard error) of the statistics compared with rollcli."""
    def mean_se(x):
        x = np.asarray(x, float)
        if x.size == 0:
            return (math.nan, math.nan)
        return (float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan)

    def prop(flags):
        p = float(np.mean(flags))
        return (p, math.sqrt(p * (1 - p) / len(flags)))

    settled = np.asarray(m["settled"], bool)
    return {
        "capsize probability": prop(m["capsized"]),
        "settled fraction": prop(settled),
        "settling time mean": mean_se(np.asarray(m["settling_time"], float)[settled]),
        "saturated fraction mean": mean_se(m["saturated_fraction"]),
        "saturation episodes mean": mean_se(m["saturation_episodes"]),
        "peak omega mean": mean_se(m["peak_omega"]),
        "rms alpha mean": mean_se(m["rms_alpha"]),
        "control effort mean": mean_se(m["control_effort"]),
    }


def read_rollcli_samples(path: Path) -> dict:
    cols: dict[str, list[str]] = {}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            for k, v in row.items():
                cols.setdefault(k, []).append(v)

    def num(k):
        return np.array([float(v) if v != "" else math.nan for v in cols[k]])

    def flag(k):
        return np.array([v == "true" for v in cols[k]])

    m = {k: num(k) for k in ("capsize_time", "settling_time", "peak_abs_alpha", "rms_alpha",
                             "saturated_fraction", "saturation_episodes", "peak_omega",
                             "control_effort", "plant.beta", "wave.amplitude", "wave.omega",
                             "initial.alpha")}
    m["capsized"] = flag("capsized")
    m["settled"] = flag("settled")
    m["diverged"] = flag("diverged")
    return m


def check(wl: dict, args, ours: dict) -> bool:
    n = args.samples
    if not args.rollcli.exists():
        raise SystemExit(f"--check needs {args.rollcli}: run `cargo build --release -p rollcli`")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(args.rollcli), "sweep", str(args.workload), "-o", f"{tmp}/sweep", "--quiet",
               "--samples", "--set", f"samples={n}"]
        if args.threads is not None:
            cmd += ["--threads", str(args.threads)]
        print("$ " + " ".join(cmd))
        subprocess.run(cmd, check=True)
        ref = read_rollcli_samples(Path(tmp) / "sweep" / "samples.csv")

    ok = True
    # 1. Independent draws: statistics must agree within a few standard errors.
    print(f"\n1. independent draws, {n} samples each (numba: numpy default_rng({args.seed}); "
          "rollcli: its Philox stream)")
    print(f"   {'statistic':<26}{'numba':>24}{'rollcli':>24}{'z':>8}")
    a, b = stats(ours), stats(ref)
    for k in a:
        (va, sa), (vb, sb) = a[k], b[k]
        se = math.hypot(sa, sb)
        if va == vb:
            z = 0.0
        elif se > 0:
            z = (va - vb) / se
        else:
            z = math.inf
        flagged = abs(z) > 4.0
        ok &= not flagged
        print(f"   {k:<26}{va:>13.6g} ± {sa:<8.2g}{vb:>13.6g} ± {sb:<8.2g}{z:>8.2f}"
              + ("  <-- differs" if flagged else ""))
    print("   (± one standard error; z = difference / combined standard error; |z| > 4 fails)")

    # 2. rollcli's own draws through this kernel: per-sample agreement.
    mine = run(wl, ref["plant.beta"], ref["wave.amplitude"], ref["wave.omega"], ref["initial.alpha"])
    print(f"\n2. rollcli's draws (its samples.csv) replayed through the numba kernel, {n} samples")
    print(f"   {'metric':<24}{'max |difference|':>18}{'samples differing':>20}")
    tol = {"capsize_time": 1e-9, "settling_time": 1e-6, "peak_abs_alpha": 1e-9, "rms_alpha": 1e-9,
           "saturated_fraction": 1e-3, "peak_omega": 1e-9, "control_effort": 1e-6}
    mismatched = np.zeros(n, bool)
    for k in ("capsized", "settled", "saturation_episodes", *tol):
        x = np.asarray(mine[k], float)
        y = np.asarray(ref[k], float)
        both_nan = np.isnan(x) & np.isnan(y)
        d = np.where(both_nan, 0.0, np.abs(x - y))
        d = np.where(np.isnan(d), np.inf, d)
        bad = d > tol.get(k, 0.0)
        mismatched |= bad
        print(f"   {k:<24}{d.max():>18.3g}{int(bad.sum()):>20}")
    # The kernels evaluate the wave differently (libm sin here, exact rotations re-anchored
    # every 512 steps in rollcli), so a command sitting on the clamp within ~1e-13 of u_max
    # can tip a saturated step either way in a rare sample; anything more is a bug.
    frac = mismatched.mean()
    ok &= frac <= 1e-3
    print(f"   samples outside tolerance: {int(mismatched.sum())} of {n} "
          f"({'ok' if frac <= 1e-3 else 'FAIL'}: at most 0.1 % allowed)")
    print("\ncheck: " + ("PASS" if ok else "FAIL"))
    return ok


def main() -> int:
    args = ARGS
    wl = load_workload(args.workload)
    if args.threads is not None:
        numba.set_num_threads(args.threads)
    threads = numba.get_num_threads()

    # JIT warm-up on a tiny run with the same argument types.
    t0 = time.perf_counter()
    run(wl, *draw(wl, 4, 0), steps=10)
    compile_s = time.perf_counter() - t0

    n = args.samples
    t0 = time.perf_counter()
    params = draw(wl, n, args.seed)
    out = run(wl, *params)
    s = stats(out)
    elapsed = time.perf_counter() - t0
    rate = n * wl["steps"] / elapsed

    print(f"numba {numba.__version__}, threading layer {numba.threading_layer()}; "
          f"JIT compile {compile_s:.2f} s (excluded)")
    print(f"summary: capsize {s['capsize probability'][0]:.4g}, settled {s['settled fraction'][0]:.4g}, "
          f"settling mean {s['settling time mean'][0]:.4g}, saturated mean {s['saturated fraction mean'][0]:.4g}")
    print(f"numba: {rate:.3e} sample-steps/s ({n} samples x {wl['steps']} steps in {elapsed:.3f} s, "
          f"threads {threads})")
    sys.stdout.flush()
    if args.check:
        return 0 if check(wl, args, out) else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
