"""The run queue: submit, atomic claim, leases with heartbeats, completion, cancel and retry.

Life of a run::

    QUEUED --claim--> RUNNING --complete--> DONE
                        | fail (classified LmeeError)        --> FAILED
                        | fail (unexpected error), lease lost --> QUEUED (or FAILED at the limit)
                        | worker's Slurm job ended           --> QUEUED (or FAILED at the limit)
                        | release (SIGTERM)                   --> QUEUED (attempt not counted)
    QUEUED/RUNNING --cancel--> CANCELLED;  FAILED/CANCELLED --retry--> QUEUED

A claim raises ``attempts`` by one and hands out a fresh ``claim_token``. Every later write of that
attempt (heartbeat, completion, failure, release) is conditional on the token and on the state
still being RUNNING, so a worker whose lease was taken over can never overwrite the new attempt:
each run gets at most one result row.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable

from sqlalchemy import func, insert, or_, select, update
from sqlalchemy.exc import IntegrityError, OperationalError

from .engine import Store
from .models import (CANCELLED, DONE, FAILED, FINAL_STATES, QUEUED, RUNNING, STATES, Job, JobRun,
                     Run)

if TYPE_CHECKING:  # pragma: no cover
    from ..spec.job import JobSpec, RunPlan

_CHUNK = 500


class NotFound(LookupError):
    """A job or run reference that matches nothing (or is ambiguous)."""

    exit_code = 4


@dataclass(frozen=True)
class SubmitReport:
    """What a submit did: ``n_new`` of ``n_runs`` runs were queued (0 on a re-submit)."""

    job_id: str
    name: str
    n_runs: int
    n_new: int
    job_existed: bool


@dataclass(frozen=True)
class Claim:
    """A claimed attempt of a run (what a worker needs to execute and report it)."""

    run_id: str
    token: str
    attempt: int
    family: str
    scene: str              # canonical scene JSON
    params: dict[str, Any]
    output_dir: str | None
    lease_s: float


def _format() -> int:
    from .. import RESULT_FORMAT_VERSION  # read at each call (tests change it)

    return RESULT_FORMAT_VERSION


def _pg(store: Store) -> bool:
    return store.dialect == "postgresql"


# --------------------------------------------------------------------------------------------
# Submit

def submit(store: Store, job: "JobSpec", plans: "list[RunPlan]", source: str | None = None,
           output_dir: str | None = None) -> SubmitReport:
    """Queue every run of ``job`` that the database does not have yet, in one transaction.

    Runs already present (from this or any other job) are linked to the job, not queued again.

    Args:
        store: the open database.
        job: the validated job spec.
        plans: ``job.expand()``.
        source: where the spec came from (a path), for ``lmee status``.
        output_dir: resolved folder for this job's HDF5 files (None: the results root).
    """
    for attempt in range(3):
        try:
            rep = _submit_once(store, job, plans, source, output_dir)
            break
        except IntegrityError:  # a concurrent submit inserted one of our runs first
            if attempt == 2:
                raise
    if job.convergence is not None and not rep.job_existed and rep.n_new < rep.n_runs:
        from .studies import backfill_jobs  # levels already done elsewhere: their estimates

        backfill_jobs(store, [rep.job_id])
    return rep


def _submit_once(store, job, plans, source, output_dir) -> SubmitReport:
    job_id = job.job_id()
    now = time.time()
    with store.write() as s:
        if s.get(Job, job_id) is not None:
            return SubmitReport(job_id, job.name, len(plans), 0, True)
        ids = [p.run_id for p in plans]
        existing: set[str] = set()
        for i in range(0, len(ids), _CHUNK):
            existing.update(s.scalars(select(Run.run_id).where(Run.run_id.in_(ids[i:i + _CHUNK]))))
        keys: list[str] = []
        for p in plans:
            keys += [k for k in p.params if k not in keys]
        s.add(Job(job_id=job_id, name=job.name, family=job.geometry.family,
                  spec=job.model_dump(mode="json"), source=source, output_dir=output_dir,
                  swept=job.swept_names(), param_keys=keys, n_runs=len(plans),
                  max_attempts=job.max_attempts, created_at=now))
        s.flush()
        seq0 = (s.scalar(select(func.max(Run.seq))) or 0) + 1
        new = [dict(run_id=p.run_id, seq=seq0 + n, job_id=job_id, family=job.geometry.family,
                    scene=p.canonical, result_format=p.result_format, params=p.params,
                    output_dir=output_dir, state=QUEUED, attempts=0,
                    max_attempts=job.max_attempts, created_at=now)
               for n, p in enumerate(q for q in plans if q.run_id not in existing)]
        for i in range(0, len(new), _CHUNK):
            s.execute(insert(Run), new[i:i + _CHUNK])
        links = [dict(job_id=job_id, run_id=p.run_id, position=p.index, params=p.params)
                 for p in plans]
        for i in range(0, len(links), _CHUNK):
            s.execute(insert(JobRun), links[i:i + _CHUNK])
        return SubmitReport(job_id, job.name, len(plans), len(new), False)


# --------------------------------------------------------------------------------------------
# Claim, heartbeat, finish

def requeue_expired(store: Store, session, now: float | None = None) -> int:
    """Put RUNNING runs whose lease expired back in the queue (FAILED at the attempt limit).

    Returns:
        Number of runs touched.
    """
    now = time.time() if now is None else now
    q = select(Run).where(Run.state == RUNNING, Run.lease_expires_at < now)
    if _pg(store):
        q = q.with_for_update(skip_locked=True)
    n = 0
    for run in session.scalars(q).all():
        _requeue_lost(run, now, "LEASE_EXPIRED", f"lease expired: worker {run.worker} stopped "
                      f"renewing it during attempt {run.attempts}")
        n += 1
    return n


def _requeue_lost(run: Run, now: float, failure_class: str, reason: str) -> None:
    """An attempt whose worker is gone: back to the queue, or FAILED at the attempt limit."""
    if run.attempts >= run.max_attempts:
        run.state, run.finished_at = FAILED, now
        run.failure_class = failure_class
        run.failure_message = f"{reason}; attempt limit {run.max_attempts} reached"
    else:
        run.state, run.failure_class, run.failure_message = QUEUED, None, reason
    run.worker = run.slurm_job = run.claim_token = run.lease_expires_at = None


def slurm_holders(store: Store) -> list[str]:
    """Slurm job ids of the workers holding RUNNING runs (one cheap indexed query)."""
    with store.read() as s:
        return sorted(s.scalars(select(Run.slurm_job).distinct().where(
            Run.state == RUNNING, Run.slurm_job.is_not(None))))


def requeue_slurm_ended(store: Store, ended: dict[str, str]) -> int:
    """Requeue the RUNNING runs held by Slurm jobs that have ended (FAILED at the attempt limit),
    without waiting for their leases. ``ended`` maps a Slurm job id to its final state.

    Returns:
        Number of runs touched.
    """
    if not ended:
        return 0
    now = time.time()
    n = 0
    with store.write() as s:
        q = select(Run).where(Run.state == RUNNING, Run.slurm_job.in_(list(ended)))
        if _pg(store):
            q = q.with_for_update(skip_locked=True)
        for run in s.scalars(q).all():
            _requeue_lost(run, now, "SLURM_JOB_ENDED",
                          f"Slurm job {run.slurm_job} of worker {run.worker} ended "
                          f"({ended[run.slurm_job]}) during attempt {run.attempts}")
            n += 1
    return n


def claim(store: Store, worker: str, lease_s: float, job_ids: Iterable[str] | None = None,
          slurm_job: str | None = None) -> Claim | None:
    """Atomically take the oldest queued run of this lmee's result format (expired leases are
    requeued first).

    Runs queued by an lmee of another :data:`lmee_hpc.RESULT_FORMAT_VERSION` are left alone:
    their ids promise results of that format, which this pipeline does not make.

    SQLite: the whole step runs under ``BEGIN IMMEDIATE`` (one writer at a time). PostgreSQL:
    ``SELECT … FOR UPDATE SKIP LOCKED``, so concurrent workers never wait on each other's row.

    Args:
        store: the open database.
        worker: a label for this worker (host:pid/group), stored with the claim.
        lease_s: lease length, s; the worker must heartbeat well before it runs out.
        job_ids: only claim runs of these jobs (``lmee run``); None: any run.
        slurm_job: ``SLURM_JOB_ID`` of the worker, stored with the claim so that the run can be
            requeued as soon as that Slurm job ends (:func:`requeue_slurm_ended`).

    Returns:
        The claim, or None if nothing is queued.
    """
    now = time.time()
    with store.write() as s:
        requeue_expired(store, s, now)
        q = select(Run).where(Run.state == QUEUED, Run.result_format == _format())
        if job_ids is not None:
            q = q.where(Run.run_id.in_(select(JobRun.run_id).where(JobRun.job_id.in_(list(job_ids)))))
        q = q.order_by(Run.seq).limit(1)
        if _pg(store):
            q = q.with_for_update(skip_locked=True)
        run = s.scalars(q).first()
        if run is None:
            return None
        token = uuid.uuid4().hex
        run.state, run.attempts, run.worker, run.claim_token = RUNNING, run.attempts + 1, worker, token
        run.slurm_job = slurm_job
        run.lease_expires_at, run.claimed_at, run.heartbeat_at = now + lease_s, now, now
        run.progress_step = run.progress_steps = run.progress_lambda = None
        run.finished_at = None
        run.log_path = str(store.results_root / "logs" / f"{run.run_id}.log")
        return Claim(run.run_id, token, run.attempts, run.family, run.scene, dict(run.params),
                     run.output_dir, lease_s)


def held_by(run_id: str, token: str):
    """SQL conditions: the run is RUNNING under the claim with this token."""
    return (Run.run_id == run_id, Run.claim_token == token, Run.state == RUNNING)


def _mine(c: Claim):
    return held_by(c.run_id, c.token)


def heartbeat(store: Store, c: Claim, progress: tuple[int, int, float] | None = None) -> bool:
    """Renew the lease (and record progress). False: the attempt is no longer ours (lease taken
    over, run cancelled) and the worker must stop it."""
    now = time.time()
    values: dict[str, Any] = dict(lease_expires_at=now + c.lease_s, heartbeat_at=now)
    if progress is not None:
        values.update(progress_step=progress[0], progress_steps=progress[1],
                      progress_lambda=progress[2])
    with store.write() as s:
        return s.execute(update(Run).where(*_mine(c)).values(**values)).rowcount == 1


class _LeaseLost(Exception):
    pass


def complete(store: Store, c: Claim, result_row: dict[str, Any],
             curve_rows: list[dict[str, Any]]) -> bool:
    """Mark the attempt DONE and store its scalars and curve points, in one transaction.

    When the run is the last level of a convergence study to finish, the same transaction
    writes the study's error estimate into every level (:mod:`lmee_hpc.store.studies`).

    Returns:
        False (and nothing stored) if the attempt had lost its lease or was cancelled.
    """
    for attempt in range(3):
        try:
            return _complete_once(store, c, result_row, curve_rows)
        except OperationalError as exc:  # PostgreSQL: a deadlock with a bulk cancel/retry
            if getattr(exc.orig, "sqlstate", None) not in _RETRY_SQLSTATES or attempt == 2:
                raise
    raise AssertionError("unreachable")


#: PostgreSQL deadlock_detected, serialization_failure: the transaction may simply be repeated.
_RETRY_SQLSTATES = ("40P01", "40001")


def _complete_once(store, c, result_row, curve_rows) -> bool:
    from . import studies
    from .models import CurvePoint, Result

    now = time.time()
    try:
        with store.write() as s:
            mine = studies.studies_of(s, c.run_id)
            studies.lock(store, s, mine)  # before our own row: one lock order for everyone
            n = s.execute(update(Run).where(*_mine(c)).values(
                state=DONE, finished_at=now, lease_expires_at=None, claim_token=None,
                failure_class=None, failure_message=None)).rowcount
            if n != 1:
                raise _LeaseLost
            s.execute(insert(Result), [dict(result_row, run_id=c.run_id, stored_at=now)])
            if curve_rows:
                s.execute(insert(CurvePoint), [dict(r, run_id=c.run_id) for r in curve_rows])
            studies.backfill(s, mine)
    except _LeaseLost:
        return False
    return True


def fail(store: Store, c: Claim, failure_class: str, message: str, retry: bool = False) -> str | None:
    """End the attempt with a failure.

    Args:
        retry: True for errors that may not recur (unexpected exceptions): the run goes back to
            the queue while attempts remain. Classified physics failures are final.

    Returns:
        The new state, or None if the attempt was no longer ours.
    """
    now = time.time()
    with store.write() as s:
        run = s.scalars(select(Run).where(*_mine(c))).first()
        if run is None:
            return None
        if retry and run.attempts < run.max_attempts:
            run.state, run.failure_class = QUEUED, None
            run.failure_message = f"attempt {run.attempts} failed: {failure_class}: {message}"
        else:
            run.state, run.finished_at = FAILED, now
            run.failure_class, run.failure_message = failure_class, message
        run.worker = run.slurm_job = run.claim_token = run.lease_expires_at = None
        return run.state


def release(store: Store, c: Claim, reason: str) -> bool:
    """Put the run back in the queue at once without counting the attempt (SIGTERM)."""
    with store.write() as s:
        return s.execute(update(Run).where(*_mine(c)).values(
            state=QUEUED, attempts=Run.attempts - 1, worker=None, slurm_job=None,
            claim_token=None, lease_expires_at=None, failure_message=reason)).rowcount == 1


# --------------------------------------------------------------------------------------------
# References, cancel, retry, status

def resolve_jobs(session, refs: Iterable[str]) -> list[str]:
    """Job ids for references: a full id, a unique id prefix (≥ 4 characters), or a job name
    (every job of that name)."""
    out: list[str] = []
    for ref in refs:
        ids = list(session.scalars(select(Job.job_id).where(Job.name == ref)))
        if not ids and len(ref) >= 4:
            ids = list(session.scalars(select(Job.job_id).where(Job.job_id.startswith(ref))))
            if len(ids) > 1:
                raise NotFound(f"job id prefix {ref!r} is ambiguous ({len(ids)} jobs)")
        if not ids:
            raise NotFound(f"no job {ref!r} (give a job name or id; see lmee status)")
        out += [i for i in ids if i not in out]
    return out


def resolve_runs(session, refs: Iterable[str]) -> list[str]:
    """Run ids for references: full ids or unique prefixes (≥ 6 characters)."""
    out = []
    for ref in refs:
        if len(ref) < 6:
            raise NotFound(f"run id {ref!r}: give at least 6 characters")
        ids = list(session.scalars(select(Run.run_id).where(Run.run_id.startswith(ref)).limit(2)))
        if not ids:
            raise NotFound(f"no run {ref!r}")
        if len(ids) > 1:
            raise NotFound(f"run id prefix {ref!r} is ambiguous")
        out.append(ids[0])
    return out


def _target(session, jobs: Iterable[str], runs: Iterable[str]):
    job_ids = resolve_jobs(session, jobs)
    run_ids = resolve_runs(session, runs)
    conds = []
    if job_ids:
        conds.append(Run.run_id.in_(select(JobRun.run_id).where(JobRun.job_id.in_(job_ids))))
    if run_ids:
        conds.append(Run.run_id.in_(run_ids))
    return or_(*conds) if conds else None


def cancel(store: Store, jobs: Iterable[str] = (), runs: Iterable[str] = ()) -> int:
    """Cancel queued and running runs of the given jobs/runs. A running attempt notices at its
    next heartbeat and stops; its result is discarded. Returns the number cancelled."""
    now = time.time()
    with store.write() as s:
        cond = _target(s, jobs, runs)
        if cond is None:
            return 0
        return s.execute(update(Run).where(cond, Run.state.in_([QUEUED, RUNNING])).values(
            state=CANCELLED, finished_at=now, claim_token=None, lease_expires_at=None,
            failure_class="CANCELLED", failure_message="cancelled by lmee cancel")).rowcount


def retry(store: Store, jobs: Iterable[str] = (), runs: Iterable[str] = (),
          states: Iterable[str] = (FAILED, CANCELLED)) -> int:
    """Queue FAILED/CANCELLED runs again with a fresh attempt count. Returns the number queued."""
    with store.write() as s:
        cond = _target(s, jobs, runs)
        if cond is None:
            return 0
        return s.execute(update(Run).where(cond, Run.state.in_(list(states))).values(
            state=QUEUED, attempts=0, finished_at=None, failure_class=None,
            failure_message=None, worker=None, slurm_job=None, claim_token=None)).rowcount


def job_counts(store: Store, job_ids: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Per job: id, name, family, created time and the number of runs in each state."""
    with store.read() as s:
        q = (select(Job.job_id, Job.name, Job.family, Job.created_at, Run.state, func.count())
             .join(JobRun, JobRun.job_id == Job.job_id).join(Run, Run.run_id == JobRun.run_id)
             .group_by(Job.job_id, Job.name, Job.family, Job.created_at, Run.state))
        if job_ids is not None:
            q = q.where(Job.job_id.in_(list(job_ids)))
        out: dict[str, dict[str, Any]] = {}
        for jid, name, fam, created, state, n in s.execute(q):
            row = out.setdefault(jid, dict(job_id=jid, name=name, family=fam, created_at=created,
                                           **{st: 0 for st in STATES}, total=0))
            row[state] += n
            row["total"] += n
    return sorted(out.values(), key=lambda r: r["created_at"])


def job_finished(store: Store, job_ids: Iterable[str]) -> bool:
    """True when no run of these jobs is QUEUED or RUNNING."""
    with store.read() as s:
        n = s.scalar(select(func.count()).select_from(Run).where(
            Run.run_id.in_(select(JobRun.run_id).where(JobRun.job_id.in_(list(job_ids)))),
            Run.state.not_in(FINAL_STATES)))
    return n == 0


def running(store: Store) -> list[dict[str, Any]]:
    """Runs being worked on: id, family, worker, attempt, progress, heartbeat age."""
    now = time.time()
    with store.read() as s:
        rows = s.execute(select(Run.run_id, Run.family, Run.worker, Run.attempts,
                                Run.progress_step, Run.progress_steps, Run.progress_lambda,
                                Run.heartbeat_at, Run.claimed_at, Run.lease_expires_at,
                                Run.slurm_job)
                         .where(Run.state == RUNNING).order_by(Run.claimed_at)).all()
    return [dict(run_id=r[0], family=r[1], worker=r[2], attempt=r[3], step=r[4], steps=r[5],
                 lam=r[6], heartbeat_age_s=now - r[7] if r[7] else None,
                 elapsed_s=now - r[8] if r[8] else None,
                 lease_left_s=r[9] - now if r[9] else None, slurm_job=r[10]) for r in rows]


def pending_count(store: Store, job_ids: Iterable[str] | None = None) -> int:
    """Runs (of ``job_ids``, or all) of this lmee's result format still QUEUED or RUNNING."""
    with store.read() as s:
        q = select(func.count()).select_from(Run).where(Run.state.in_([QUEUED, RUNNING]),
                                                        Run.result_format == _format())
        if job_ids is not None:
            q = q.where(Run.run_id.in_(select(JobRun.run_id).where(JobRun.job_id.in_(list(job_ids)))))
        return s.scalar(q)


def other_format_pending(store_or_engine) -> dict[int, int]:
    """Queued or running runs of another result format than this lmee's, counted by format
    (runs this lmee's workers do not claim; see :func:`claim`)."""
    engine = getattr(store_or_engine, "engine", store_or_engine)
    with engine.connect() as conn:
        rows = conn.execute(select(Run.result_format, func.count()).where(
            Run.state.in_([QUEUED, RUNNING]), Run.result_format != _format())
            .group_by(Run.result_format)).all()
    return {int(f): int(n) for f, n in rows}
