"""The state of an optimisation, read from the database: its job and its candidate runs.

An optimisation is one job (``jobs`` row, name = the spec's name, id = ``"opt-"`` + the first 60
hex digits of :meth:`~lmee_hpc.optimize.spec.OptimizeSpec.optimization_id`) whose spec column
holds the optimisation spec. Its candidates are ordinary runs linked to it in proposal order
(``job_runs.position``), with their batch number in the link's ``params``. Nothing else is
stored: the optimiser is rebuilt from these rows (:mod:`lmee_hpc.optimize.driver`), so there is
no second store to keep in step or to migrate. A candidate that is already a run of another job
(same scene, same run id) is linked, not run again.

No DOLFINx, no MPI: :mod:`lmee_hpc.report` and ``lmee optimize --status`` read this.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import func, insert, select

from ..store.engine import Store
from ..store.models import DONE, FAILED, QUEUED, RUNNING, CurvePoint, Job, JobRun, Result, Run
from .spec import DRTarget, OptimizeSpec

_CHUNK = 500


def job_id_of(spec: OptimizeSpec) -> str:
    """The optimisation's job id (64 characters, like every job id)."""
    return "opt-" + spec.optimization_id()[:60]


@dataclass
class Candidate:
    """One candidate run and what it gave.

    Attributes:
        position: 0-based proposal order within the optimisation.
        batch: the batch it was proposed in (0-based).
        run_id: its run.
        values: free-parameter key → value.
        state: the run's state (QUEUED … CANCELLED).
        quantity: G or ΔΩ/Ω0(λ) (None unless DONE with a finite value).
        error: the quantity's error estimate (None: none; see ``error_note``).
        error_note: where the error came from, or why there is none.
        objective: |quantity − target| (None when there is no quantity).
        failure_class: FAILED runs: the class.
        wall_time_s: the run's wall time (its coarse error-estimate solve included).
        finished_at: epoch seconds of the run's end.
    """

    position: int
    batch: int
    run_id: str
    values: dict[str, float]
    state: str
    quantity: float | None = None
    error: float | None = None
    error_note: str = "no estimate"
    objective: float | None = None
    failure_class: str | None = None
    wall_time_s: float | None = None
    finished_at: float | None = None

    @property
    def pending(self) -> bool:
        return self.state in (QUEUED, RUNNING)


@dataclass
class History:
    """Every candidate of an optimisation, in proposal order, with the job's timing."""

    spec: OptimizeSpec
    job_id: str
    exists: bool
    created_at: float | None = None
    candidates: list[Candidate] = field(default_factory=list)

    @property
    def n_batches(self) -> int:
        return 1 + max((c.batch for c in self.candidates), default=-1)

    def evaluated(self) -> list[Candidate]:
        """Candidates whose run ended DONE or FAILED (the budget counts these and the pending)."""
        return [c for c in self.candidates if c.state in (DONE, FAILED)]

    def pending(self) -> list[Candidate]:
        return [c for c in self.candidates if c.pending]

    def scored(self) -> list[Candidate]:
        return [c for c in self.candidates if c.objective is not None]

    def elapsed_s(self, now: float | None = None) -> float:
        if self.created_at is None:
            return 0.0
        return (time.time() if now is None else now) - self.created_at


def ensure_job(store: Store, spec: OptimizeSpec, source: str | None) -> str:
    """Create the optimisation's job row if it is not there yet; return its id."""
    jid = job_id_of(spec)
    names = spec.names()
    with store.write() as s:
        if s.get(Job, jid) is None:
            keys = list(_fixed_param_keys(spec)) + [n for n in names.values()] + ["batch"]
            s.add(Job(job_id=jid, name=spec.name, family=spec.geometry.family,
                      spec={"optimize": spec.model_dump(mode="json")}, source=source,
                      output_dir=None, swept=list(names.values()),
                      param_keys=list(dict.fromkeys(keys)), n_runs=0,
                      max_attempts=spec.max_attempts, created_at=time.time()))
    return jid


def _fixed_param_keys(spec: OptimizeSpec) -> list[str]:
    from ..spec.job import _COMMON_GEOMETRY_FIELDS

    g = spec.geometry
    return [n for n in type(g).model_fields if n not in _COMMON_GEOMETRY_FIELDS
            and isinstance(getattr(g, n), (int, float, str, bool))]


def add_candidates(store: Store, job_id: str, batch: int, plans: list, max_attempts: int) -> int:
    """Link a batch of candidate runs to the optimisation's job, queueing those the database
    does not have yet (one transaction; idempotent for a run already linked).

    Returns:
        Number of runs newly queued (the rest were already in the database).
    """
    now = time.time()
    with store.write() as s:
        job = s.get(Job, job_id)
        ids = [p.run_id for p in plans]
        existing = set(s.scalars(select(Run.run_id).where(Run.run_id.in_(ids))))
        linked = set(s.scalars(select(JobRun.run_id).where(JobRun.job_id == job_id,
                                                           JobRun.run_id.in_(ids))))
        pos0 = s.scalar(select(func.count()).select_from(JobRun)
                        .where(JobRun.job_id == job_id)) or 0
        seq0 = (s.scalar(select(func.max(Run.seq))) or 0) + 1
        new = [dict(run_id=p.run_id, seq=seq0 + n, job_id=job_id, family=job.family,
                    scene=p.canonical, result_format=p.result_format, params=p.params,
                    output_dir=None, state=QUEUED,
                    attempts=0, max_attempts=max_attempts, created_at=now)
               for n, p in enumerate(q for q in plans if q.run_id not in existing)]
        if new:
            s.execute(insert(Run), new)
        links = [dict(job_id=job_id, run_id=p.run_id, position=pos0 + n,
                      params=dict(p.params, batch=batch))
                 for n, p in enumerate(q for q in plans if q.run_id not in linked)]
        if links:
            s.execute(insert(JobRun), links)
        job.n_runs = pos0 + len(links)
        return len(new)


def load(store: Store, spec: OptimizeSpec, job_id: str | None = None) -> History:
    """Read the optimisation's candidates and their results.

    Args:
        job_id: the job to read (default: the spec's own, :func:`job_id_of`); reports pass the
            stored id, so that they read every optimisation the database holds.
    """
    jid = job_id or job_id_of(spec)
    names = spec.names()
    obj = spec.objective
    lam = obj.lam if isinstance(obj, DRTarget) else None
    with store.read() as s:
        job = s.get(Job, jid)
        if job is None:
            return History(spec, jid, False)
        rows = s.execute(
            select(JobRun.position, JobRun.params, Run.run_id, Run.state, Run.failure_class,
                   Run.finished_at, Result.gauge_factor, Result.gauge_fit, Result.lambda_max,
                   Result.dR_at_lambda_max, Result.error_estimate, Result.error_method,
                   Result.record, Result.wall_time_s)
            .select_from(JobRun).join(Run, Run.run_id == JobRun.run_id)
            .outerjoin(Result, Result.run_id == Run.run_id)
            .where(JobRun.job_id == jid).order_by(JobRun.position)).all()
        dr_at: dict[str, float | None] = {}
        if lam is not None:
            done = [r.run_id for r in rows if r.state == DONE]
            for i in range(0, len(done), _CHUNK):
                for rid, lm, dR in s.execute(
                        select(CurvePoint.run_id, CurvePoint.lam, CurvePoint.dR)
                        .where(CurvePoint.run_id.in_(done[i:i + _CHUNK]))):
                    if abs(lm - lam) <= 1e-9 * lam:
                        dr_at[rid] = dR
        created = job.created_at
    hist = History(spec, jid, True, created)
    for r in rows:
        params = r.params or {}
        c = Candidate(position=r.position, batch=int(params.get("batch", 0)), run_id=r.run_id,
                      values={k: params.get(n) for k, n in names.items()}, state=r.state,
                      failure_class=r.failure_class, wall_time_s=r.wall_time_s,
                      finished_at=r.finished_at)
        if r.state == DONE:
            score(spec, c, r, dr_at.get(r.run_id))
        hist.candidates.append(c)
    return hist


def score(spec: OptimizeSpec, c: Candidate, r: Any, dr_at_lam: float | None) -> None:
    """Fill a DONE candidate's quantity, error and objective from its result row."""
    obj = spec.objective
    rec = r.record if isinstance(r.record, dict) else {}
    detail = rec.get("error_detail") or {}
    estimates = rec.get("errors") or {}
    if isinstance(obj, DRTarget):
        q = dr_at_lam
        err, note = error_of("dR", obj.lam, r, detail, estimates)
    else:
        q = r.gauge_factor
        err, note = error_of("gauge_factor", None, r, detail, estimates)
    if q is None or not math.isfinite(q):
        c.error_note = "no value (e.g. no conducting path)"
        return
    c.quantity, c.error, c.error_note = float(q), err, note
    c.objective = abs(c.quantity - obj.target)


def error_of(what: str, lam: float | None, r: Any, detail: dict,
             estimates: dict | None = None) -> tuple[float | None, str]:
    """The error estimate of a candidate's quantity, and where it came from.

    * The run's own estimate of that quantity: the record's per-quantity estimate
      (``errors.gauge_factor``, ``errors.dR_at_lambda_max``; ``estimates`` here), or the
      headline one when ``error_detail.quantity`` names it: used as is. (A two-level estimate
      of a run with several load steps estimates its fitted G this way: the slope is fitted
      on both meshes.)
    * G from a single load step is the secant ΔΩ/Ω0(λ₁)/(λ₁ − 1); an estimate of ΔΩ/Ω0 at
      λ_max = λ₁ then gives G's as e/(λ₁ − 1), exactly (G is linear in that value).
    * Anything else: no estimate (None), with the reason; callers treat such a candidate as
      distinguishable only by its value and say so.
    """
    own = (estimates or {}).get("gauge_factor" if what == "gauge_factor" else
                                "dR_at_lambda_max")
    at_lam = what == "gauge_factor" or (r.lambda_max is not None and lam is not None
                                        and abs(r.lambda_max - lam) <= 1e-9 * lam)
    if isinstance(own, dict) and at_lam and isinstance(own.get("error"), (int, float)) \
            and math.isfinite(own["error"]):
        return float(own["error"]), own.get("method") or "estimate"
    e, method = r.error_estimate, r.error_method
    q = detail.get("quantity")
    if e is None or not math.isfinite(e):
        if method and method != "none":
            return None, f"no estimate ({method})"
        return None, "no estimate (outputs.error_estimate not asked)"
    if what == "gauge_factor":
        if q == "gauge_factor":
            return float(e), method or "estimate"
        if (q == "dR_at_lambda_max" and (r.gauge_fit or "").startswith("secant")
                and r.lambda_max and r.lambda_max > 1):
            return float(e) / (r.lambda_max - 1.0), f"{method} of ΔΩ/Ω0(λ_max) / (λ_max − 1)"
        return None, f"no estimate of G ({method} estimates {q})"
    if q == "dR_at_lambda_max" and r.lambda_max is not None and lam is not None \
            and abs(r.lambda_max - lam) <= 1e-9 * lam:
        return float(e), method or "estimate"
    return None, f"no estimate of ΔΩ/Ω0 at λ = {lam:g} ({method} estimates {q})"


# --------------------------------------------------------------------------------------------
# The answer

@dataclass(frozen=True)
class Answer:
    """The best candidate and the candidates it cannot be told apart from.

    Attributes:
        best: the candidate with the smallest objective (None if none is scored yet).
        tied: other scored candidates whose objective exceeds the best one's by no more than
            the sum of their error estimates (|q − t| moves by at most the error of q), so the
            two cannot be ranked; only candidates with an estimate, and only when the best has
            one.
        reached: the best candidate's interval quantity ± error lies within target ± tolerance
            (with no estimate: its value does; ``verified`` is then False).
        verified: the best candidate has an error estimate.
    """

    best: Candidate | None
    tied: tuple[Candidate, ...]
    reached: bool
    verified: bool


def answer(hist: History) -> Answer:
    """The optimisation's answer from its scored candidates."""
    scored = hist.scored()
    if not scored:
        return Answer(None, (), False, False)
    best = min(scored, key=lambda c: (c.objective, c.position))
    tied = tuple(c for c in scored if c is not best and best.error is not None
                 and c.error is not None
                 and c.objective - best.objective <= best.error + c.error)
    tol = hist.spec.objective.tolerance
    e = best.error or 0.0
    return Answer(best, tied, best.objective + e <= tol, best.error is not None)
