"""Peak resident memory of one run, in MB.

``getrusage``'s ``ru_maxrss`` is the peak of the whole process: in a worker that solves run
after run it only grows, so a small run after a large one would report the large one's memory.
On Linux the kernel keeps the same high-water mark as ``VmHWM`` in ``/proc/self/status`` and
resets it when ``5`` is written to ``/proc/self/clear_refs``; :func:`reset_peak` does that at
the start of a run and :func:`peak_mb` reads it at the end. Elsewhere (or where the reset is not
allowed) both fall back to ``ru_maxrss``, the process peak.
"""

from __future__ import annotations

import resource

_STATUS = "/proc/self/status"
_CLEAR_REFS = "/proc/self/clear_refs"


def reset_peak() -> bool:
    """Start a new high-water mark of this process's resident memory; False if not possible."""
    try:
        with open(_CLEAR_REFS, "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def peak_mb() -> float:
    """Peak resident memory of this process since the last :func:`reset_peak` (MB)."""
    try:
        with open(_STATUS) as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0  # kB
    except (OSError, ValueError, IndexError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
