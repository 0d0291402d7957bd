"""TimeSteps fed block by block gives what ColumnSteps (numpy on the whole column) gives."""

import numpy as np
import pytest

from compensation.time_steps import ColumnSteps, TimeSteps


def jittered(seed: int) -> np.ndarray:
    """1 Hz time stamps with 0.1 ms jitter, gaps of 30 s and 90 s, a time stamp repeated (and 2 s to
    the next: a third gap)."""
    rng = np.random.default_rng(seed)
    t = np.arange(1.0, 3001.0) + rng.normal(0.0, 1e-4, 3000)
    t[1000:] += 30.0
    t[2500:] += 90.0
    t[2000] = t[1999]
    return t


@pytest.mark.parametrize("cut", [1, 7, 1000, 5000])
def test_time_steps_in_blocks_equal_the_whole_columns(cut) -> None:
    t = jittered(seed=cut)
    blocks, whole = TimeSteps(), ColumnSteps()
    for start in range(0, len(t), cut):
        blocks.add(t[start:start + cut])
    whole.add(t)
    assert blocks.rows == whole.rows == len(t) and blocks.count == whole.count == len(t) - 1
    assert blocks.median() == whole.median() == np.median(np.diff(t))
    nominal = blocks.median()
    assert blocks.first_above(1.5 * nominal) == whole.first_above(1.5 * nominal) == (3, 1000)
    assert blocks.first_at_most(0.0) == whole.first_at_most(0.0) == (1, 2000)
    assert blocks.occurrence(1000) == whole.occurrence(1000) == (t[1000] - t[999], t[999])
    assert blocks.occurrence(2000) == whole.occurrence(2000) == (0.0, t[1999])


def test_column_steps_take_one_block_only() -> None:
    steps = ColumnSteps()
    steps.add(np.arange(3.0))
    with pytest.raises(ValueError, match="one block"):
        steps.add(np.arange(3.0, 6.0))
