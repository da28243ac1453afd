"""Peak memory is per run: a small run after a large one in the same worker reports its own."""

import mmap

import pytest

from lmee_hpc import resources


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS in /proc/self/status")


def test_peak_memory_restarts_with_each_run():
    """After 300 MB were touched and freed, the peak still remembers them until reset_peak();
    then it is the process as it is now. Compared with the resident size at the same moment
    (in a long test session the process holds gigabytes, and its own pages come and go)."""
    if not resources.reset_peak():
        pytest.skip("this kernel does not let a process reset its memory high-water mark")
    # 300 MB of anonymous memory, every page touched, then unmapped (a mapping of its own:
    # malloc could hand out pages this long test session already holds)
    size = 300 * 2**20
    big = mmap.mmap(-1, size)
    for offset in range(0, size, mmap.PAGESIZE):
        big[offset] = 1
    big.close()
    assert resources.peak_mb() > _rss_mb() + 200
    resources.reset_peak()
    assert resources.peak_mb() < _rss_mb() + 50
