"""Study back-fill: every level of a convergence study gets its error estimate from the study.

A study is one parameter point of a job with ``convergence: {levels, ratio}``: its runs differ
only in ``mesh.h`` and carry ``params["level"]``. When the last level of a study is stored,
:func:`backfill` (called by :func:`lmee_hpc.store.queue.complete` in the same transaction)
extrapolates the stored levels (:func:`lmee_hpc.errorest.estimate_all`: Ω0, ΔΩ/Ω0 at λ_max and
G) and writes each level's ``error_estimate``, ``error_method`` (the headline quantity, ΔΩ/Ω0 at
λ_max or Ω0 for λ_max = 1) and the record's ``error_detail`` and ``errors`` (every quantity). The numbers depend only on stored values, so writing them again changes
nothing (:func:`backfill_jobs` re-derives every complete study of some jobs, e.g. after a submit
that reused runs already done).

Races: SQLite write transactions are serialised by ``BEGIN IMMEDIATE``. On PostgreSQL,
:func:`lock` takes ``SELECT … FOR UPDATE`` on every run of the completing run's studies, in
run-id order, *before* the completing run's own row is updated: of two workers storing the last
two levels at once, the second waits for the first to commit and then sees every level DONE, so
the study is written exactly by the one that completes it, and no two lock sets deadlock.

A run shared by several studies (the same scene and mesh in two jobs) keeps the estimate of the
study with the most planned levels, then the oldest job: the outcome does not depend on which
study finished last.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from typing import Any, Iterable

from sqlalchemy import select, update

from .. import errorest
from .engine import Store
from .models import DONE, Job, JobRun, Result, Run

log = logging.getLogger(__name__)

#: Parameters that vary between the levels of one study.
LEVEL_KEYS = ("level", "mesh.h", "mesh.refine")


@dataclass(frozen=True)
class Study:
    """One convergence study: a job's parameter point and its levels.

    Attributes:
        job_id: the job.
        created_at: the job's submission time (for the priority of shared runs).
        n_planned: ``convergence.levels`` of the job.
        members: (level, run_id, mesh.h in R) of the levels found, in level order (NaN for
            nested levels, whose size is the result's ``h``).
        nested: the levels refine one mesh (``convergence.nested``).
    """

    job_id: str
    created_at: float
    n_planned: int
    members: tuple[tuple[int, str, float], ...]
    nested: bool = False

    @property
    def run_ids(self) -> list[str]:
        return [m[1] for m in self.members]

    @property
    def priority(self) -> tuple:
        """Smaller wins: more planned levels, then the older job."""
        return (-self.n_planned, self.created_at, self.job_id)


def _point(params: dict[str, Any]) -> str:
    return json.dumps({k: v for k, v in params.items() if k not in LEVEL_KEYS}, sort_keys=True,
                      default=str)


def _job(session, job_id: str, cache: dict) -> tuple[float, int, bool] | None:
    key = ("job", job_id)
    if key not in cache:
        row = session.execute(select(Job.created_at, Job.spec).where(Job.job_id == job_id)).first()
        conv = (row.spec or {}).get("convergence") if row and isinstance(row.spec, dict) else None
        levels = conv.get("levels") if isinstance(conv, dict) else None
        nested = bool(conv.get("nested", False)) if isinstance(conv, dict) else False
        cache[key] = (row.created_at, levels, nested) if isinstance(levels, int) else None
    return cache[key]


def _members(rows, point: str) -> tuple[tuple[int, str, float], ...]:
    out = [(int(p["level"]), rid, float(p.get("mesh.h", math.nan))) for rid, _, p in rows
           if isinstance(p, dict) and "level" in p and _point(p) == point]
    return tuple(sorted(out))


def _study(session, job_id: str, position: int, params: dict, cache: dict) -> Study | None:
    job = _job(session, job_id, cache)
    if job is None:
        return None
    created, n, nested = job
    point, level = _point(params), int(params["level"])
    key = ("study", job_id, point)
    if key in cache:
        return cache[key]
    # JobSpec.expand makes the levels the innermost axis: a study's runs are consecutive.
    base = position - level
    rows = session.execute(select(JobRun.run_id, JobRun.position, JobRun.params).where(
        JobRun.job_id == job_id, JobRun.position >= base, JobRun.position < base + n)).all()
    members = _members(rows, point)
    if [m[0] for m in members] != list(range(n)):  # not laid out as expected: scan the job
        rows = session.execute(select(JobRun.run_id, JobRun.position, JobRun.params)
                               .where(JobRun.job_id == job_id)).all()
        members = _members(rows, point)
    cache[key] = Study(job_id, created, n, members, nested)
    return cache[key]


def studies_of(session, run_id: str, cache: dict | None = None) -> list[Study]:
    """The studies ``run_id`` is a level of (usually none or one)."""
    cache = {} if cache is None else cache
    links = session.execute(select(JobRun.job_id, JobRun.position, JobRun.params)
                            .where(JobRun.run_id == run_id)).all()
    out = []
    for job_id, position, params in links:
        if isinstance(params, dict) and "level" in params:
            st = _study(session, job_id, position, params, cache)
            if st is not None:
                out.append(st)
    return out


def lock(store: Store, session, studies: Iterable[Study]) -> None:
    """PostgreSQL: lock the runs of ``studies`` (run-id order). SQLite: already serialised."""
    ids = sorted({rid for st in studies for rid in st.run_ids})
    if ids and store.dialect == "postgresql":
        session.execute(select(Run.run_id).where(Run.run_id.in_(ids)).order_by(Run.run_id)
                        .with_for_update()).all()


def _complete(session, st: Study) -> bool:
    if len(st.members) < st.n_planned:
        return False
    states = session.execute(select(Run.state).where(Run.run_id.in_(st.run_ids))).scalars().all()
    return len(states) == len(st.members) and all(s == DONE for s in states)


def _finite(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def write(session, st: Study, cache: dict | None = None) -> bool:
    """Write the estimate of every level of a complete study. False: not complete (nothing
    written). The caller holds the locks (:func:`lock`)."""
    cache = {} if cache is None else cache
    if not _complete(session, st):
        return False
    res = {r.run_id: r for r in session.execute(
        select(Result.run_id, Result.lambda_max, Result.omega0, Result.dR_at_lambda_max,
               Result.gauge_factor, Result.h, Result.record)
        .where(Result.run_id.in_(st.run_ids)))}
    if len(res) != len(st.members):
        return False
    first = res[st.members[0][1]]
    name = errorest.quantity(first.lambda_max)
    # nested levels carry no mesh.h parameter: their size is the result's h (mesh.h/2^refine)
    h = [m[2] if math.isfinite(m[2]) else float(res[m[1]].h) for m in st.members]
    rows = [res[m[1]] for m in st.members]
    every = errorest.estimate_all(h, rows, st.n_planned, st.nested)
    est, method = every.get(name) or errorest.estimate(
        h, [_finite(getattr(r, name)) for r in rows], st.n_planned, st.nested)
    for i, (level, rid, _) in enumerate(st.members):
        if _outranked(session, rid, st, cache):
            continue
        rec = dict(res[rid].record or {})
        study = {"job_id": st.job_id, "level": level, "levels": st.n_planned,
                 "nested": st.nested}
        rec["error_detail"] = errorest.detail(est, name, study=study)
        rec["errors"] = {q: errorest.entry(e, label, i, nested=st.nested, study=study)
                         for q, (e, label) in every.items()}
        session.execute(update(Result).where(Result.run_id == rid).values(
            error_estimate=est.errors[i] if est.ok else None, error_method=method, record=rec))
    log.info("study %s (%d levels): %s", st.job_id[:12], len(st.members), method)
    return True


def _outranked(session, run_id: str, st: Study, cache: dict) -> bool:
    """Another complete study that also holds ``run_id`` has priority over ``st``."""
    return any(o.job_id != st.job_id and o.priority < st.priority and _complete(session, o)
               for o in studies_of(session, run_id, cache))


def backfill(session, studies: Iterable[Study]) -> int:
    """Write every complete study of ``studies`` (inside the caller's transaction, after
    :func:`lock`). Returns the number written."""
    cache: dict = {}
    return sum(write(session, st, cache) for st in studies)


def backfill_jobs(store: Store, job_ids: Iterable[str]) -> int:
    """Re-derive the estimates of every complete study of these jobs (idempotent), one write
    transaction per study. Returns the number of studies written."""
    n = 0
    for job_id in job_ids:
        with store.read() as s:
            rows = s.execute(select(JobRun.run_id, JobRun.position, JobRun.params)
                             .where(JobRun.job_id == job_id).order_by(JobRun.position)).all()
        firsts = {}
        for rid, pos, params in rows:
            if isinstance(params, dict) and "level" in params:
                firsts.setdefault(_point(params), rid)
        for rid in firsts.values():
            with store.write() as s:
                studies = [st for st in studies_of(s, rid) if st.job_id == job_id]
                lock(store, s, studies)
                n += backfill(s, studies)
    return n
