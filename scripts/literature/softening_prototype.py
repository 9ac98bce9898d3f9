#!/usr/bin/env python3
"""Reference numbers for the symmetric softening ship (tests/ships.rs), independent of rollcore.

    alpha'' + beta alpha' + alpha - alpha^3 = F sin(Omega t)            (restoring = "softening")

Sections (run all, or name some):
  orbit     the heteroclinic orbit alpha0 = tanh(t/sqrt 2) from (0, 1/sqrt 2), beta = F = 0,
            against classic RK4 at dt = 0.04 ... 0.005 over t <= 4: the error on alpha and on
            H = p^2/2 + a^2/2 - a^4/4 (1/4 on the orbit), and their ratios
  basin     the undamped safe basin on the 77 x 65 grid of tests/ships.rs: the points with
            H < 1/4, the nearest point's distance to H = 1/4, the loop's area in the window
  melnikov  F_M(Omega) = 2 beta sinh(pi Omega / sqrt 2) / (3 pi Omega) against the Melnikov
            integrals by quadrature

Usage:  python3 scripts/literature/softening_prototype.py [section ...]   (standard library only)
"""

import math
import sys

R2 = math.sqrt(2.0)


def rk4_errors(dt, duration):
    """Max |alpha - tanh(t/sqrt 2)| and max |H - 1/4| of classic RK4 from (0, 1/sqrt 2)."""

    def f(a, v):
        return v, -a + a**3

    a, v = 0.0, 1.0 / R2
    e_alpha = e_h = 0.0
    for k in range(1, round(duration / dt) + 1):
        k1 = f(a, v)
        k2 = f(a + dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(a + dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(a + dt * k3[0], v + dt * k3[1])
        a += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        e_alpha = max(e_alpha, abs(a - math.tanh(k * dt / R2)))
        e_h = max(e_h, abs(0.5 * v * v + 0.5 * a * a - 0.25 * a**4 - 0.25))
    return e_alpha, e_h


def section_orbit():
    print("== heteroclinic orbit, t <= 4 ==")
    rows = [(dt, *rk4_errors(dt, 4.0)) for dt in (0.04, 0.02, 0.01, 0.005)]
    for i, (dt, ea, eh) in enumerate(rows):
        ratio = f"  ratio {rows[i - 1][1] / ea:6.3f}" if i else ""
        print(f"  dt = {dt:<6} max|alpha - tanh| = {ea:.4e}  max|H - 1/4| = {eh:.3e}{ratio}")


def section_basin():
    print("== undamped basin, alpha in [-0.95, 0.95] x 77, rate in [-0.8, 0.8] x 65 ==")
    na, nr = 77, 65
    da, dr = 1.9 / (na - 1), 1.6 / (nr - 1)
    inside, nearest = 0, math.inf
    for i in range(na):
        for j in range(nr):
            a, v = -0.95 + da * i, -0.8 + dr * j
            h = 0.5 * v * v + 0.5 * a * a - 0.25 * a**4
            nearest = min(nearest, abs(h - 0.25))
            inside += h < 0.25
    area = R2 * (1.9 - 2 * 0.95**3 / 3)
    print(f"  points with H < 1/4: {inside} of {na * nr}; nearest |H - 1/4| = {nearest:.3e}")
    print(f"  their cells' area {inside * da * dr:.5f}, the loop's {area:.5f}")
    # The slowest escape: from H = 1/4 + eps, crossing [-1, 1] at speed sqrt(2 (H - V)).
    eps = nearest
    n = 200_000
    t = sum(
        (2.0 / n) / math.sqrt(2.0 * (0.25 + eps - (0.5 * x * x - 0.25 * x**4)))
        for x in (-1.0 + (k + 0.5) * 2.0 / n for k in range(n))
    )
    print(f"  a full traverse of [-1, 1] at H - 1/4 = {eps:.1e} takes {t:.2f} time units")


def melnikov_threshold(omega, beta=0.1):
    return 2.0 * beta * math.sinh(math.pi * omega / R2) / (3.0 * math.pi * omega)


def section_melnikov():
    print("== Melnikov threshold, beta = 0.1 ==")
    n, lo, hi = 240_000, -60.0, 60.0
    h = (hi - lo) / n
    for omega in (0.6, 0.85, 1.0, 1.2):
        damp = force = 0.0
        for k in range(n):
            t = lo + (k + 0.5) * h
            p0 = 1.0 / math.cosh(t / R2) ** 2 / R2
            damp += p0 * p0 * h
            force += p0 * math.cos(omega * t) * h
        print(
            f"  Omega = {omega:4}: int p0^2 = {damp:.12f} (2 sqrt2/3 = {2 * R2 / 3:.12f}), "
            f"F_M by quadrature {0.1 * damp / force:.8f}, formula {melnikov_threshold(omega):.8f}"
        )


SECTIONS = {"orbit": section_orbit, "basin": section_basin, "melnikov": section_melnikov}

if __name__ == "__main__":
    for name in sys.argv[1:] or list(SECTIONS):
        if name not in SECTIONS:
            sys.exit(f"unknown section {name!r}: expected one of {', '.join(SECTIONS)}")
        SECTIONS[name]()
