"""What lmee knows of Slurm: the Slurm job a worker runs in, job states from ``squeue``/``sacct``,
and putting back in the queue the runs held by workers whose Slurm job has ended.

Cheap when Slurm is absent: nothing runs a Slurm command unless it is on PATH, and every command
has a timeout, so ``lmee status`` and an idle worker never hang on a slow or missing controller.
Never imports MPI, PETSc or DOLFINx.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from typing import Iterable

SQLITE_WARNING = (
    "warning: {url} is an SQLite database. SQLite on a network file system (NFS, Lustre, GPFS) "
    "is unsafe with many writers: workers on several nodes can corrupt it or stall on locks. "
    "Use PostgreSQL for cluster work (--db postgresql+psycopg://user@host/db, password in "
    "~/.pgpass); SQLite is fine only for workers on one node with the file on a local disk.")

#: States of a Slurm job whose processes are gone: a run it still holds will never be finished
#: by it. (COMPLETING, the state while Slurm kills the processes, is not among them.)
ENDED_STATES = frozenset({"BOOT_FAIL", "CANCELLED", "COMPLETED", "DEADLINE", "FAILED",
                          "NODE_FAIL", "OUT_OF_MEMORY", "PREEMPTED", "TIMEOUT"})

#: Seconds any one Slurm command may take.
TIMEOUT_S = 10.0


@dataclass(frozen=True)
class SlurmJob:
    """One Slurm job (or array task) as Slurm reports it.

    Attributes:
        raw_id: the job's own id, unique per array task (``SLURM_JOB_ID``, sacct's JobIDRaw);
            what ``squeue -j``, ``sacct -j`` and ``scancel`` accept.
        array_id: the array job id (``SLURM_ARRAY_JOB_ID``); ``raw_id`` for a plain job.
        label: how Slurm shows it: ``1234_5`` for an array task, ``1234_[6-9]`` for tasks not yet
            started, else the job id.
        state: PENDING, RUNNING, COMPLETED, CANCELLED, TIMEOUT, … (sacct's "CANCELLED by 0" is
            CANCELLED).
    """

    raw_id: str
    array_id: str
    label: str
    state: str

    @property
    def ended(self) -> bool:
        return self.state in ENDED_STATES


def current_job(environ: dict[str, str] | None = None) -> tuple[str, str] | None:
    """(``SLURM_JOB_ID``, label) of the Slurm job this process runs in, or None outside Slurm.

    The label is ``<SLURM_ARRAY_JOB_ID>_<SLURM_ARRAY_TASK_ID>`` for an array task, else the id.
    """
    env = os.environ if environ is None else environ
    job = env.get("SLURM_JOB_ID") or env.get("SLURM_JOBID")
    if not job:
        return None
    array, task = env.get("SLURM_ARRAY_JOB_ID"), env.get("SLURM_ARRAY_TASK_ID")
    return job, (f"{array}_{task}" if array and task else job)


def available() -> bool:
    """True when ``squeue`` is on PATH (a login or compute node of a Slurm cluster)."""
    return shutil.which("squeue") is not None


def _run(cmd: list[str]) -> str | None:
    """stdout of ``cmd``, or None if it is missing, fails or times out."""
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout if proc.returncode == 0 else None


def _squeue(ids: list[str]) -> list[SlurmJob]:
    # -t all: also jobs that ended less than MinJobAge (default 300 s) ago.
    out = _run(["squeue", "-h", "-t", "all", "-j", ",".join(ids), "-o", "%A|%F|%i|%T"])
    jobs = []
    for line in (out or "").splitlines():
        parts = line.strip().split("|")
        if len(parts) == 4:
            jobs.append(SlurmJob(parts[0], parts[1], parts[2], parts[3].split()[0]))
    return jobs


def _sacct(ids: list[str]) -> list[SlurmJob]:
    """From the accounting database, else from the job completion log (``--completion``: a
    cluster without slurmdbd but with ``JobCompType``)."""
    if shutil.which("sacct") is None:
        return []
    base = ["sacct", "-n", "-P", "-j", ",".join(ids), "-o", "JobIDRaw,JobID,State"]
    for cmd in (base[:1] + ["-X"] + base[1:], base[:1] + ["--completion"] + base[1:]):
        out = _run(cmd)
        jobs = []
        for line in (out or "").splitlines():
            parts = line.strip().split("|")
            if len(parts) == 3 and parts[2]:
                raw, label, state = parts
                array = label.split("_")[0] if "_" in label else raw
                jobs.append(SlurmJob(raw, array, label, state.split()[0]))
        if jobs:
            return jobs
    return []


def job_states(ids: Iterable[str]) -> dict[str, list[SlurmJob]]:
    """Slurm's view of job ids: for each id, the jobs it names (an array job id names all its
    tasks). Ids Slurm does not know, and every id when Slurm is absent, map to ``[]``.

    ``squeue`` first (live jobs and those ended within MinJobAge), then ``sacct`` for the rest.
    At most three commands, each with a timeout.
    """
    ids = sorted({str(i) for i in ids if i})
    found: dict[str, list[SlurmJob]] = {i: [] for i in ids}
    if not ids or not available():
        return found

    def assign(jobs: list[SlurmJob]) -> None:
        for j in jobs:
            for key in {j.raw_id, j.array_id}:
                if key in found and j not in found[key]:
                    found[key].append(j)

    assign(_squeue(ids))
    missing = [i for i in ids if not found[i]]
    if missing:
        assign(_sacct(missing))
    return found


def summary(jobs: list[SlurmJob]) -> str:
    """``RUNNING 1234_0, PENDING 1234_[1-3]``; one job: its state; more than four: counts per
    state (``COMPLETED ×14, RUNNING ×2``); none: ``-``."""
    if not jobs:
        return "-"
    if len(jobs) == 1:
        return jobs[0].state
    if len(jobs) <= 4:
        return ", ".join(f"{j.state} {j.label}" for j in sorted(jobs, key=lambda j: j.label))
    counts: dict[str, int] = {}
    for j in jobs:
        counts[j.state] = counts.get(j.state, 0) + 1
    return ", ".join(f"{st} ×{n}" for st, n in sorted(counts.items(), key=lambda x: -x[1]))


def reconcile(store, exclude: Iterable[str] = ()) -> int:
    """Put back in the queue the runs whose worker's Slurm job has ended (CANCELLED, TIMEOUT,
    NODE_FAIL, …) without waiting for their leases to expire.

    Args:
        store: the open database.
        exclude: Slurm job ids not to ask about (the caller's own job, which is alive).

    Returns:
        The number of runs requeued (or FAILED at their attempt limit). 0 at once, without any
        Slurm command, when no running run is held by a Slurm job or Slurm is absent.
    """
    from .store import queue

    skip = set(exclude)
    holders = [h for h in queue.slurm_holders(store) if h not in skip]
    if not holders or not available():
        return 0
    states = job_states(holders)
    ended = {}
    for raw, jobs in states.items():
        own = [j for j in jobs if j.raw_id == raw]
        if own and all(j.ended for j in own):
            ended[raw] = own[0].state
    return queue.requeue_slurm_ended(store, ended) if ended else 0
