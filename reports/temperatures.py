"""A run's gyro temperature sensors as the report draws and checks them, in one pass over its row
blocks: each sensor's trace over every row (the sweep's temperature profile, as hours_trace draws
the whole column) and its least and greatest reading over the valid rows (the coverage check's
temperatures reached), so neither needs the run's frame held.
"""

from dataclasses import dataclass

import numpy as np

from compensation.inputs import TEMPERATURE_COLUMNS, valid_rows
from compensation.recording_blocks import RecordingBlocks
from compensation.streamed_inputs import FrameBlocks
from reports.decimate import StreamedTrace


@dataclass(frozen=True, eq=False)
class RunTemperatures:
    traces: dict[str, tuple[np.ndarray, np.ndarray]]   # sensor column -> (h, degC) over every row, as drawn
    reached_c: dict[str, tuple[float, float]]          # sensor column -> least, greatest over the valid rows
                                                       # (NaN, NaN: no finite reading there)


def run_temperatures(blocks: RecordingBlocks | FrameBlocks, dt_s: float) -> RunTemperatures:
    """`dt_s`: the nominal step of every row (sample_interval of its time column), which fixes where
    the traces break at gaps."""
    traces = {sensor: StreamedTrace(len(blocks), dt_s) for sensor in TEMPERATURE_COLUMNS}
    low = dict.fromkeys(TEMPERATURE_COLUMNS, np.inf)
    high = dict.fromkeys(TEMPERATURE_COLUMNS, -np.inf)
    for block in blocks:
        time_s, valid = block["time_s"].to_numpy(dtype=np.float64), valid_rows(block)
        for sensor, trace in traces.items():
            values = block[sensor].to_numpy(dtype=np.float64)
            trace.add(time_s, values)
            judged = values[valid]
            judged = judged[np.isfinite(judged)]
            if len(judged):
                low[sensor], high[sensor] = min(low[sensor], judged.min()), max(high[sensor], judged.max())
    return RunTemperatures({sensor: trace.hours() for sensor, trace in traces.items()},
                           {sensor: (float(low[sensor]), float(high[sensor])) if np.isfinite(low[sensor])
                            else (np.nan, np.nan) for sensor in TEMPERATURE_COLUMNS})
