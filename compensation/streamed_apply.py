"""`apply` and `evaluate_run` of one run read block by block: memory bounded whatever its length.

A run too long to hold (weeks at 1 Hz, days at 10 Hz) is read in row blocks by
compensation.streamed_residuals, four times over:
1. its time steps (the nominal step of all rows and of the valid rows, as `sample_interval` takes
   them; a CSV's checks run here, so bad input is refused before anything is written);
2. the temperatures, into zero-phase low-passes kept on disk (compensation.streamed_lowpass);
3. B_TC per row onto disk, and the per-segment sums an Omega_0 estimated per segment needs;
4. the output rows, written as they are made, and the residuals into the low-passes and the metric
   windows (every valid row, each segment), read back from disk to measure them.
The results equal the in-memory `apply` and `evaluate_run` (tests/test_streamed_apply.py): B_TC bit
for bit unless a block leaves a one-row remainder of models.EVAL_ROWS (a one-row product rounds
apart, ~4e-16 deg/h; the default blocks are multiples), a per-segment Omega_0 to rounding, metrics
to 1e-9 (the phase's mean is summed blockwise).
"""

from collections.abc import Callable, Iterable

import pandas as pd

from compensation.evaluate import RunEvaluation
from compensation.fit import Fit
from compensation.streamed_residuals import RunResiduals


def apply_streamed(fit: Fit, blocks: Iterable[pd.DataFrame], write: Callable[[pd.DataFrame], None],
                   name: str) -> RunEvaluation:
    """Write the compensated rows of the run `blocks` yields (re-iterable) through `write`, block by
    block, and return the run's raw vs compensated metrics (the window: every valid row)."""
    with RunResiduals(blocks, fit, fit.processing, None, name=name, write=write) as residuals:
        return residuals.evaluation
