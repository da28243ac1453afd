"""Peak memory is per run: a small run after a large one in the same worker reports its own."""

import numpy as np
import pytest

from lmee_hpc import resources


def test_peak_memory_restarts_with_each_run():
    if not resources.reset_peak():
        pytest.skip("this kernel does not let a process reset its memory high-water mark")
    base = resources.peak_mb()
    big = np.ones(300 * 2**20 // 8)  # 300 MB, every page touched
    after_big = resources.peak_mb()
    del big
    assert after_big > base + 250
    resources.reset_peak()
    # the 300 MB are freed: the new high-water mark is the process as it is now
    assert resources.peak_mb() < after_big - 250
