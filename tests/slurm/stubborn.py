"""The stand-in pipeline, deaf to SIGTERM while it runs: a worker stuck in a long C-level solve
(Python signal handlers only run between bytecodes), so Slurm's SIGKILL after KillWait is what
ends it and the run is left RUNNING with its lease."""

from __future__ import annotations

import signal

import standin


def run_scene(spec, comm, progress=None):
    previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        return standin.run_scene(spec, comm, progress)
    finally:
        signal.signal(signal.SIGTERM, previous)
