"""Figures of a sweep with matplotlib: ``result.plot.heatmap()``, ``.settling()``,
``.saturation()``.

The same figures as ``rollcli report``, from a :class:`rollpy.SweepResult`:

- :meth:`SweepPlots.heatmap`: a summary statistic (default the capsize probability) over
  two grid axes, one panel per gain set, with a colour bar;
- :meth:`SweepPlots.settling`: per gain set, the fraction of samples settled by time t;
- :meth:`SweepPlots.saturation`: the saturated-time fraction against the wave moment F.

Axes other than the plotted ones are averaged over (the title says so) unless fixed
with ``fix={"actuator.omega_max": 31.4}``. :meth:`SweepPlots.grid` gives a heatmap's
numbers without drawing.

matplotlib is optional and imported only when a figure is drawn: ``pip install
matplotlib`` (or, in a rollstab checkout, ``pip install "./crates/rollpy[plot]"``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence, Tuple

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from . import SweepResult

__all__ = ["SweepPlots", "LABELS", "label"]

#: Label and unit of the study keys and statistics the figures show. The plant is
#: nondimensional: α in units of the angle of vanishing stability φv, time in 1/ω0.
LABELS: dict[str, Tuple[str, str]] = {
    "plant.beta": ("damping β", ""),
    "wave.amplitude": ("wave moment F", "plant units"),
    "wave.omega": ("wave frequency Ω", "× ω0"),
    "wave.phase": ("wave start phase φ0", "rad"),
    "wave.ramp_time": ("wave ramp-in time", "1/ω0"),
    "estimate.amplitude": ("estimated wave moment F̂", "plant units"),
    "estimate.omega": ("estimated wave frequency Ω̂", "× ω0"),
    "estimate.phase": ("estimated wave phase φ̂", "rad"),
    "actuator.mass": ("rotor mass m", "kg"),
    "actuator.arm": ("arm |A|", "m"),
    "actuator.eccentricity": ("eccentricity B", "m"),
    "actuator.omega_max": ("motor top speed ω_max", "rad/s"),
    "actuator.torque_scale": ("torque scale", "N·m per plant unit"),
    "controller.delay": ("controller delay", "1/ω0"),
    "initial.alpha": ("initial roll α(0)", "φv"),
    "initial.rate": ("initial roll rate α'(0)", "φv·ω0"),
    "capsize_probability": ("capsize probability", ""),
    "capsize_probability_off": ("capsize probability, stabilizer off", ""),
    "settled_fraction": ("settled fraction", ""),
    "settling_time_mean": ("settling time, mean", "1/ω0"),
    "settling_time_p50": ("settling time, median", "1/ω0"),
    "settling_time_p90": ("p90 settling time", "1/ω0"),
    "settling_time_p99": ("p99 settling time", "1/ω0"),
    "settling_time": ("settling time", "1/ω0"),
    "saturated_fraction_mean": ("saturated-time fraction, mean", ""),
    "saturated_fraction_p90": ("saturated-time fraction, p90", ""),
    "peak_omega_p99": ("peak rotor speed, p99", "rad/s"),
    "peak_abs_alpha_p99": ("peak |α|, p99", "φv"),
    "rms_alpha_mean": ("RMS α, mean", "φv"),
    "roll_reduction": ("roll reduction", ""),
    "safe_basin_fraction": ("safe-basin fraction", ""),
}


def label(key: str, unit: bool = True) -> str:
    """The label of a study key or statistic ("name (unit)"), or the key itself."""
    name, u = LABELS.get(key, (key, ""))
    return f"{name} ({u})" if unit and u else name


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise ImportError(
            "rollpy's plots need matplotlib: pip install matplotlib "
            "(or, in a rollstab checkout, pip install \"./crates/rollpy[plot]\")"
        ) from e
    return plt


def _is_fraction(key: str) -> bool:
    return "probability" in key or "fraction" in key


class SweepPlots:
    """The figures of one sweep result (``result.plot``)."""

    def __init__(self, result: "SweepResult") -> None:
        self._result = result
        summary = result.summary
        if "gains" not in summary:
            raise ValueError("this result has no `gains` column: it is not a sweep's summary")
        self._gains = np.asarray(summary["gains"], dtype=object)
        keys = [a["key"] for a in result.run.get("axes", []) if a.get("key") in summary]
        if not keys:
            keys = [k for k in summary if "." in k]
        self._axes: dict[str, np.ndarray] = {
            k: np.unique(np.asarray(summary[k], dtype=np.float64)) for k in keys
        }

    @property
    def gain_sets(self) -> list[str]:
        """The gain set names, in the order of the summary."""
        return list(dict.fromkeys(str(g) for g in self._gains))

    @property
    def axes(self) -> dict[str, np.ndarray]:
        """The grid axes: key -> distinct values, ascending."""
        return dict(self._axes)

    def _varying(self) -> list[str]:
        return [k for k, v in self._axes.items() if len(v) > 1]

    def _axis(self, option: str, key: str) -> str:
        if key not in self._axes:
            raise ValueError(
                f"{option}={key!r} is not a grid axis of this sweep "
                f"(axes with more than one value: {', '.join(self._varying()) or 'none'})"
            )
        if len(self._axes[key]) < 2:
            raise ValueError(
                f"{option}={key!r}: the axis has only one value ({self._axes[key][0]:g}); "
                f"axes with more than one value: {', '.join(self._varying()) or 'none'}"
            )
        return key

    def _mask(self, fix: Optional[Mapping[str, float]], mapped: Sequence[str]) -> np.ndarray:
        n = len(self._gains)
        mask = np.ones(n, dtype=bool)
        for key, value in (fix or {}).items():
            if key not in self._axes:
                raise ValueError(
                    f"fix[{key!r}]: not a grid axis of this sweep (axes: {', '.join(self._axes) or 'none'})"
                )
            if key in mapped:
                raise ValueError(f"fix[{key!r}]: the axis is plotted, so it cannot also be fixed")
            values = self._axes[key]
            hit = [v for v in values if math.isclose(v, float(value), rel_tol=1e-9, abs_tol=1e-300)]
            if not hit:
                raise ValueError(
                    f"fix[{key!r}] = {value}: not a value of the axis "
                    f"(its values: {', '.join(f'{v:g}' for v in values)})"
                )
            mask &= np.asarray(self._result.summary[key], dtype=np.float64) == hit[0]
        return mask

    def _describe(self, fix: Optional[Mapping[str, float]], mapped: Sequence[str], verb: str = "mean") -> str:
        fixed = dict(fix or {})
        averaged = [k for k in self._varying() if k not in mapped and k not in fixed]
        parts = []
        if averaged:
            parts.append(
                f"{verb} over " + ", ".join(f"{label(k, False)} ({len(self._axes[k])} values)" for k in averaged)
            )
        parts += [f"{label(k, False)} = {v:g}" for k, v in fixed.items()]
        return "; ".join(parts)

    def _column(self, metric: str) -> np.ndarray:
        if metric not in self._result.summary:
            raise ValueError(f"the summary has no column {metric!r}")
        return np.asarray(self._result.summary[metric], dtype=np.float64)

    def _default_xy(self, x: Optional[str], y: Optional[str], fix: Optional[Mapping[str, float]]) -> Tuple[str, str]:
        free = [k for k in self._varying() if k not in (fix or {})]
        if x is not None:
            self._axis("x", x)
        if y is not None:
            self._axis("y", y)
        if x is None and y is None and "wave.omega" in free and "wave.amplitude" in free:
            return "wave.omega", "wave.amplitude"
        if x is None:
            x = "wave.omega" if "wave.omega" in free and y != "wave.omega" else next((k for k in free if k != y), None)
        if y is None:
            y = (
                "wave.amplitude"
                if "wave.amplitude" in free and x != "wave.amplitude"
                else next((k for k in free if k != x), None)
            )
        if x is None or y is None:
            raise ValueError(
                "there are no two axes to map: axes with more than one value: "
                + (", ".join(free) or "none")
                + "; plot a curve with saturation(against=...) instead"
            )
        if x == y:
            raise ValueError(f"x and y both name {x!r}: choose two different axes")
        return x, y

    def grid(
        self,
        metric: str = "capsize_probability",
        *,
        x: Optional[str] = None,
        y: Optional[str] = None,
        fix: Optional[Mapping[str, float]] = None,
        gains: Optional[str] = None,
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The numbers of a heatmap: ``(x_values, y_values, Z)`` with ``Z[j, i]`` the mean
        of ``metric`` over the selected cells of gain set ``gains`` (default: the first)
        at ``x_values[i]``, ``y_values[j]``, where it is defined (NaN elsewhere)."""
        x, y = self._default_xy(x, y, fix)
        name = self._gain(gains)
        mask = self._mask(fix, (x, y)) & (self._gains == name)
        z = self._column(metric)
        xs, ys = self._axes[x], self._axes[y]
        xv = np.asarray(self._result.summary[x], dtype=np.float64)
        yv = np.asarray(self._result.summary[y], dtype=np.float64)
        total = np.zeros((len(ys), len(xs)))
        count = np.zeros((len(ys), len(xs)))
        for r in np.flatnonzero(mask & ~np.isnan(z)):
            j, i = np.searchsorted(ys, yv[r]), np.searchsorted(xs, xv[r])
            total[j, i] += z[r]
            count[j, i] += 1
        with np.errstate(invalid="ignore", divide="ignore"):
            grid = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        return xs, ys, grid

    def _gain(self, gains: Optional[str]) -> str:
        names = self.gain_sets
        if gains is None:
            return names[0]
        if gains not in names:
            raise ValueError(f"gains={gains!r} is not a gain set of this sweep (gain sets: {', '.join(names)})")
        return gains

    def heatmap(
        self,
        metric: str = "capsize_probability",
        *,
        x: Optional[str] = None,
        y: Optional[str] = None,
        fix: Optional[Mapping[str, float]] = None,
        gains: Optional[str] = None,
        ax: Any = None,
        cmap: Optional[str] = None,
        annotate: bool = True,
    ) -> Any:
        """Heatmaps of ``metric`` over axes ``x`` and ``y`` (default ``wave.omega`` and
        ``wave.amplitude``), one panel per gain set (or only ``gains``), with a colour
        bar. Fractions use a fixed [0, 1] scale. With ``ax``, draws one gain set there.
        Returns the matplotlib Figure."""
        plt = _pyplot()
        x, y = self._default_xy(x, y, fix)
        names = [self._gain(gains)] if gains is not None or ax is not None else self.gain_sets
        if ax is not None:
            fig, axs = ax.figure, [ax]
        else:
            fig, grid_axs = plt.subplots(
                1, len(names), figsize=(4.2 * len(names) + 1.2, 4.0), squeeze=False, constrained_layout=True
            )
            axs = list(grid_axs[0])
        grids = [self.grid(metric, x=x, y=y, fix=fix, gains=n) for n in names]
        finite = np.concatenate([g[2][np.isfinite(g[2])] for g in grids] + [np.array([])])
        if _is_fraction(metric):
            lo, hi = 0.0, 1.0
        elif finite.size:
            lo, hi = float(finite.min()), float(finite.max())
        else:
            lo, hi = 0.0, 1.0
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        cmap = cmap or ("YlOrRd" if _is_fraction(metric) else "viridis")
        image = None
        for a, name, (xs, ys, z) in zip(axs, names, grids):
            image = a.imshow(
                np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap, vmin=lo, vmax=hi,
                interpolation="nearest",
            )
            a.set_facecolor("#cdcdcd")
            a.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
            a.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
            a.set_xlabel(label(x))
            a.set_ylabel(label(y))
            a.set_title(f"gains {name}")
            if annotate and len(xs) * len(ys) <= 400:
                for j in range(len(ys)):
                    for i in range(len(xs)):
                        v = z[j, i]
                        text = "–" if np.isnan(v) else (f"{v:.2f}" if _is_fraction(metric) else f"{v:.3g}")
                        shade = (v - lo) / (hi - lo) if np.isfinite(v) else 0.0
                        dark = (cmap == "viridis" and shade < 0.6) or (cmap == "YlOrRd" and shade > 0.6)
                        a.text(i, j, text, ha="center", va="center", fontsize=7, color="white" if dark else "black")
        fig.colorbar(image, ax=axs, label=label(metric))
        what = self._describe(fix, (x, y))
        title = label(metric, False).capitalize() + (f" — {what}" if what else "")
        fig.suptitle(title, fontsize=11)
        return fig

    def settling(self, *, fix: Optional[Mapping[str, float]] = None, ax: Any = None) -> Any:
        """Per gain set, the fraction of its samples settled by time t (from the samples
        table; without it, the fraction of cells whose p90 settling time is at most t).
        Higher and further left is better. Returns the matplotlib Figure."""
        plt = _pyplot()
        if ax is None:
            fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
        else:
            fig = ax.figure
        samples = self._result.samples
        mask = self._mask(fix, ())
        for k, name in enumerate(self.gain_sets):
            if samples is not None:
                keep = np.asarray(samples["gains"], dtype=object) == name
                for key, value in (fix or {}).items():
                    keep &= np.isclose(np.asarray(samples[key], dtype=np.float64), float(value), rtol=1e-9, atol=0.0)
                t = np.asarray(samples["settling_time"], dtype=np.float64)[keep]
                what = "samples"
            else:
                t = self._column("settling_time_p90")[mask & (self._gains == name)]
                what = "cells"
            n = len(t)
            times = np.sort(t[~np.isnan(t)])
            frac = np.arange(1, len(times) + 1) / max(n, 1)
            ax.step(
                np.concatenate([[0.0], times]), np.concatenate([[0.0], frac]), where="post",
                color=f"C{k}", label=f"{name}: {len(times)} of {n} {what} settled",
            )
        ax.set_ylim(0, 1)
        ax.set_xlim(left=0)
        ax.set_xlabel(label("settling_time"))
        ax.set_ylabel("fraction of samples settled by t" if samples is not None else "fraction of cells with p90 ≤ t")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
        what = self._describe(fix, (), verb="pooled")
        ax.set_title("Settling-time distribution" + (f" — {what}" if what else ""), fontsize=10)
        return fig

    def saturation(
        self,
        *,
        against: Optional[str] = None,
        fix: Optional[Mapping[str, float]] = None,
        ax: Any = None,
    ) -> Any:
        """The saturated-time fraction (mean solid, p90 dashed) against ``against``
        (default ``wave.amplitude``, else the first axis that varies), one colour per
        gain set. Returns the matplotlib Figure."""
        plt = _pyplot()
        if against is None:
            free = [k for k in self._varying() if k not in (fix or {})]
            against = "wave.amplitude" if "wave.amplitude" in free else (free[0] if free else None)
            if against is None:
                raise ValueError("no grid axis varies: there is nothing to plot the saturation against")
        self._axis("against", against)
        if ax is None:
            fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
        else:
            fig = ax.figure
        mask = self._mask(fix, (against,))
        xs = self._axes[against]
        xv = np.asarray(self._result.summary[against], dtype=np.float64)
        for k, name in enumerate(self.gain_sets):
            rows = mask & (self._gains == name)
            for metric, style in (("saturated_fraction_mean", "-o"), ("saturated_fraction_p90", "--")):
                if metric not in self._result.summary:
                    continue
                z = self._column(metric)
                ys = [np.nanmean(z[rows & (xv == x)]) if np.any(rows & (xv == x) & ~np.isnan(z)) else np.nan for x in xs]
                ax.plot(xs, ys, style, color=f"C{k}", label=f"{name}: {metric.rsplit('_', 1)[1]}",
                        linewidth=2 if style == "-o" else 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel(label(against))
        ax.set_ylabel("saturated-time fraction")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
        what = self._describe(fix, (against,))
        ax.set_title("When the actuator saturates" + (f" — {what}" if what else ""), fontsize=10)
        return fig
