"""The report's figures, each drawn into axes the page layout hands out (vector output).

Residuals are drawn from the analysis' traces of the low-pass-filtered curves the drift metric is
read from: thinned to about decimate.MAX_POINTS per line for a compact vector PDF by each bin's least
and greatest value (reports/decimate.py: a peak the drift is read from stays on the plot), and broken
(NaN) at gaps such as table moves so no line is drawn across an excluded span.
"""

import numpy as np
from matplotlib.axes import Axes

from compensation.allan import SECONDS_PER_HOUR
from compensation.load import ChamberProfile
from compensation.noise_model import NoiseFit, TermEstimate
from reports.analysis import Traces
from reports.decimate import hours_trace
from reports.temperatures import RunTemperatures

RAW, COMP = "#b0413e", "#1f5fa8"          # raw and compensated, on every figure
MODEL_COLORS = {"1": "#d08c2b", "3": "#6a8f3a", "4": COMP}


def _grid(ax: Axes) -> None:
    ax.grid(True, color="#dddddd", linewidth=0.4)
    ax.set_axisbelow(True)


def temperature_profile(ax: Axes, chamber: ChamberProfile, sensors: RunTemperatures) -> None:
    """Chamber air (from before the switch-on) and the three gyro sensors over the sweep, degC."""
    ax.plot(*hours_trace(chamber.time_s, chamber.air_c), "--", color="#444444", lw=0.9, label="chamber air")
    for column, label, color in (("t1_c", "T1 (monoblock)", "#c0392b"), ("t2_c", "T2 (monoblock)", "#e67e22"),
                                 ("housing_c", "T_K (housing)", "#2c7fb8")):
        ax.plot(*sensors.traces[column], "-", color=color, lw=0.9, label=label)
    ax.set_ylabel("temperature, degC")
    ax.set_title("Temperature profile")
    ax.legend(loc="best", ncols=2, frameon=False)
    _grid(ax)


def residual(ax: Axes, traces: Traces, which: str, title: str,
             changes: dict[str, float] | None = None) -> None:
    """Raw or compensated low-pass residual, deg/h; `changes`: segment label -> start (s), drawn as
    vertical lines with the position names (the paper's Fig. 5)."""
    trace = traces.raw if which == "raw" else traces.compensated
    label = "raw: rate - Omega_0" if which == "raw" else "compensated: rate - Omega_0 - B_TC"
    ax.plot(*trace, color=RAW if which == "raw" else COMP, lw=0.9, label=label)
    ax.set_ylabel("residual rate, deg/h")
    ax.set_title(title)
    for name, start_s in (changes or {}).items():
        x = start_s / SECONDS_PER_HOUR
        ax.axvline(x, color="#555555", lw=0.6, ls=":")
        ax.annotate(name, (x, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                    textcoords="offset points", va="top", fontsize=6.5, color="#333333")
    ax.legend(loc="best", frameon=False)
    _grid(ax)


def model_comparison(ax: Axes, traces: Traces, by_model: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Raw and models (1)(3)(4) residuals over the sweep, low-pass filtered, deg/h (traces: hours and
    deg/h)."""
    ax.plot(*traces.raw, color=RAW, lw=0.8, label="raw (no model)")
    for model, (hours, y) in by_model.items():
        ax.plot(hours, y, color=MODEL_COLORS[model], lw=0.9, label=f"model ({model})")
    ax.set_ylabel("residual rate, deg/h")
    ax.set_xlabel("time since gyro switch-on, h")
    ax.set_title("Models (1), (3), (4) refitted on the sweep")
    ax.legend(loc="best", ncols=2, frameon=False)
    _grid(ax)


def allan(ax: Axes, raw, comp, noise: NoiseFit | None, title: str) -> None:
    """Overlapping Allan deviation, raw and compensated, with the compensated residual's fitted
    IEEE Std 952 model (solid over the taus fitted, dotted beyond)."""
    ax.loglog(raw.taus_s, raw.adev, "o-", ms=2.5, lw=0.9, color=RAW, label="raw")
    ax.loglog(comp.taus_s, comp.adev, "o-", ms=2.5, lw=0.9, color=COMP, label="compensated")
    if noise is not None and len(comp.taus_s):
        taus = np.geomspace(comp.taus_s[0], comp.taus_s[-1], 200)
        fitted = (taus >= noise.taus_s[0]) & (taus <= noise.taus_s[-1])
        n = noise["arw_deg_per_rt_h"]
        ax.loglog(taus, np.where(fitted, noise.adev(taus), np.nan), "-", color="#333333", lw=1.0,
                  label=f"fitted model (IEEE 952), N {term_text(n)} deg/sqrt(h)")
        ax.loglog(taus, np.where(fitted, np.nan, noise.adev(taus)), ":", color="#333333", lw=0.8)
    ax.set_xlabel("averaging time tau, s")
    ax.set_ylabel("Allan deviation, deg/h")
    ax.set_title(title)
    ax.legend(loc="lower left", frameon=False)
    ax.grid(True, which="both", color="#e4e4e4", linewidth=0.4)


def term_text(e: TermEstimate) -> str:
    """A fitted noise term as printed: value +- U (k = 2), or its upper bound."""
    if e.resolved:
        return f"{e.value:.3g} +- {e.u_k2:.2g}"
    return f"< {e.value:.2g}"


def overlay(ax: Axes, traces: list[tuple[str | None, tuple[np.ndarray, np.ndarray], str, str]], ylabel: str,
            title: str) -> None:
    """Several runs' traces on one time axis since their own switch-on: (label or None, (hours, values),
    colour, line style) each."""
    for label, trace, color, style in traces:
        ax.plot(*trace, style, color=color, lw=0.9, label=label)
    ax.set_ylabel(ylabel)
    ax.set_xlabel("time since gyro switch-on, h")
    ax.set_title(title)
    ax.legend(loc="best", frameon=False, fontsize=6)
    _grid(ax)
