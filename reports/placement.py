"""The sensor-placement report (experiment 2): the ranking, the forward selection with its stopping
rule, every logger channel's temperature over each run, and a map of where each channel sits.

Where a channel sits comes from the recording's logger metadata (the bench config's `position_mm`,
location and sensor type); a channel without one is listed, not drawn.
"""

import json
from datetime import datetime
from pathlib import Path

import pandas as pd
from matplotlib.axes import Axes

from compensation.inputs import LOGGER_PREFIX
from compensation.placement import COVERAGE, Placement
from compensation.schema import META_LOGGER
from reports.decimate import hours_trace
from reports.pdf import Column, Document
from reports.plots import _grid

TOP_PAIRS = 10


def channel_places(frames: list[pd.DataFrame]) -> dict[str, dict]:
    """channel -> {input, location, sensor, position_mm} from the first run that records it."""
    places: dict[str, dict] = {}
    for frame in frames:
        for name, text in frame.attrs.get("metadata", {}).get(META_LOGGER, {}).items():
            places.setdefault(name, json.loads(text))
    return places


def channel_temperatures(ax: Axes, frame: pd.DataFrame, title: str) -> None:
    """Every logger channel's temperature over one run, degC, against operating time in hours."""
    t = frame["time_s"].to_numpy(dtype=float)
    for column in (c for c in frame.columns if isinstance(c, str) and c.startswith(LOGGER_PREFIX)):
        ax.plot(*hours_trace(t, frame[column].to_numpy(dtype=float)), lw=0.9, label=column.removeprefix(LOGGER_PREFIX))
    ax.set_ylabel("temperature, degC")
    ax.set_xlabel("operating time, h")
    ax.set_title(title)
    ax.legend(loc="lower right", ncols=4, frameon=False, fontsize=6)
    _grid(ax)


def placement_map(ax: Axes, places: dict[str, dict], placement: Placement) -> None:
    """Where each channel sits on the unit's drawing (mm), numbered by its rank."""
    rank = {c.channel: i for i, c in enumerate(placement.channels, start=1)}
    for name, place in places.items():
        x, y = place.get("position_mm", (0.0, 0.0))
        first = rank.get(name) == 1
        ax.plot(x, y, "o", ms=9 if first else 6, color="#b0413e" if first else "#1f5fa8")
        ax.annotate(f"{rank.get(name, '-')}. {name}", (x, y), textcoords="offset points", xytext=(6, 4), fontsize=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")
    ax.set_title("Where each channel sits (rank by median validated residual; red: first)")
    _grid(ax)


def write_placement_report(path: Path, placement: Placement, frames: list[pd.DataFrame],
                           software: str, issued: datetime) -> int:
    """The placement PDF; returns its page count."""
    names = [str(f.attrs.get("name", f"run {i + 1}")) for i, f in enumerate(frames)]
    doc = Document("gyrobench sensor placement (experiment 2)", ", ".join(names), f"gyrobench {software}")
    doc.title("Sensor placement: which logger channels, and how many")
    doc.paragraph(
        f"Validated residual: each run compensated by a fit on the other {len(frames) - 1} run(s), the residual "
        "rate - Omega_0 - B_TC low-pass filtered and its RMS taken over the held-out run; mean over the runs "
        "(deg/h), u its standard uncertainty. Pairs: dT = T1 - T2 of model (4), T_K the gyro's housing "
        f"sensor. Stopping rule: the next sensor is taken only if it lowers the validated residual by more "
        f"than {COVERAGE:g} standard uncertainties of the per-run decrease.")
    doc.heading("Channels, best first (median over the pairs each is in)")
    doc.table([Column("rank", 0.08, "right"), Column("channel", 0.22), Column("median, deg/h", 0.18, "right"),
               Column("best pair", 0.32), Column("its residual, deg/h", 0.2, "right")],
              [[str(i), c.channel, f"{c.median_dph:.4f}", " - ".join(c.best.names[:2]),
                f"{c.best.residual_dph:.4f} ± {c.best.u_dph:.4f}"]
               for i, c in enumerate(placement.channels, start=1)])
    doc.heading(f"Model (4) dT pairs, best {min(TOP_PAIRS, len(placement.pairs))} of {len(placement.pairs)}")
    doc.table([Column("T1 - T2", 0.4), Column("T_K", 0.2), Column("residual, deg/h", 0.2, "right"),
               Column("u, deg/h", 0.2, "right")],
              [[" - ".join(c.names[:2]), c.names[2], f"{c.residual_dph:.4f}", f"{c.u_dph:.4f}"]
               for c in placement.pairs[:TOP_PAIRS]])
    doc.heading("T_K for the best pair")
    doc.table([Column("T1 - T2", 0.4), Column("T_K", 0.2), Column("residual, deg/h", 0.2, "right"),
               Column("u, deg/h", 0.2, "right")],
              [[" - ".join(c.names[:2]), c.names[2], f"{c.residual_dph:.4f}", f"{c.u_dph:.4f}"]
               for c in placement.housing])
    doc.heading(f"How many sensors: forward selection (needed: {placement.needed})")
    doc.table([Column("sensors", 0.12, "right"), Column("model", 0.12), Column("chosen", 0.46),
               Column("residual ± u, deg/h", 0.3, "right")],
              [[str(len(c.sensors)), f"({c.model})", ", ".join(c.names), f"{c.residual_dph:.4f} ± {c.u_dph:.4f}"]
               for c in placement.steps])
    for frame, name in zip(frames, names, strict=True):
        channel_temperatures(doc.axes(3.2)[0], frame, f"Logger channels over {name}")
    places = channel_places(frames)
    if places:
        placement_map(doc.axes(4.0)[0], places, placement)
        doc.table([Column("channel", 0.2), Column("input", 0.1, "right"), Column("sensor", 0.2),
                   Column("location", 0.5)],
                  [[n, str(p.get("input", "")), p.get("sensor", ""), p.get("location", "")]
                   for n, p in places.items()])
    return doc.save(path, title="Sensor placement", subject=", ".join(names), issued=issued)

