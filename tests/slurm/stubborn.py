"""The stand-in pipeline, deaf to SIGTERM while it runs: a worker stuck in a long C-level solve
(Python signal handlers only run between bytecodes), so Slurm's SIGKILL after KillWait is what
ends it and the run is left RUNNING with its lease.

The first call of a test (none yet in ``$LMEE_STANDIN_MARK/calls.txt``) sleeps
``$LMEE_STUBBORN_SLEEP`` s per load step, long enough to outlive the SIGTERM-to-SIGKILL delay
(KillWait=2 s, yet about 5 s in Slurm 24.11); later calls, the other worker's, the usual
``$LMEE_STANDIN_SLEEP``.
"""

from __future__ import annotations

import os
import signal

import standin


def run_scene(spec, comm, progress=None):
    previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    first = not os.path.exists(os.path.join(os.environ["LMEE_STANDIN_MARK"], "calls.txt"))
    if first and os.environ.get("LMEE_STUBBORN_SLEEP"):
        os.environ["LMEE_STANDIN_SLEEP"] = os.environ["LMEE_STUBBORN_SLEEP"]
    try:
        return standin.run_scene(spec, comm, progress)
    finally:
        signal.signal(signal.SIGTERM, previous)
