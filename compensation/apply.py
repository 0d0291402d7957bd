"""Apply a fitted calibration: Omega = Omega_raw - Omega_0 - B_TC (the paper's eq. 2), per sample."""

import numpy as np
import pandas as pd

from compensation.fit import Fit
from compensation.inputs import NO_SEGMENT, omega0, segments

OUTPUT_COLUMNS = ("time_s", "rate_dph", "omega0_dph", "bias_tc_dph", "rate_comp_dph")


def apply(fit: Fit, frame: pd.DataFrame) -> pd.DataFrame:
    """Compensated rate per row: time_s, rate_dph, omega0_dph, bias_tc_dph, rate_comp_dph (deg/h),
    plus the frame's segment (with its name from attrs["segment_labels"], empty outside segments)
    and valid columns when it has them."""
    bias = fit.bias_tc(frame)
    out = compensated_table(frame, omega0(frame, fit.processing, bias), bias)
    out.attrs.update(frame.attrs)
    return out


def compensated_table(frame: pd.DataFrame, reference_dph: np.ndarray, bias_tc_dph: np.ndarray) -> pd.DataFrame:
    """The output rows of `frame` (a whole run or a block of one) given its Omega_0 and B_TC, deg/h."""
    rate = frame["rate_dph"].to_numpy(dtype=np.float64)
    out = pd.DataFrame({"time_s": frame["time_s"].to_numpy(), "rate_dph": rate,
                        "omega0_dph": reference_dph, "bias_tc_dph": bias_tc_dph,
                        "rate_comp_dph": rate - reference_dph - bias_tc_dph})
    if "segment" in frame:
        out["segment"] = segments(frame)
        labels = frame.attrs.get("segment_labels", {})
        names = {int(s): str(labels.get(int(s), "")) if s != NO_SEGMENT else "" for s in out["segment"].unique()}
        out["segment_name"] = out["segment"].map(names).astype("category")   # one string per segment, not per row
    if "valid" in frame:
        out["valid"] = frame["valid"].to_numpy()
    return out
