"""The optimisation loop over the queue: propose a batch, queue it, let workers solve it, repeat.

Each round reads the optimisation from the database (:func:`lmee_hpc.optimize.history.load`)
and rebuilds the optimiser from it:

1. **Start design.** The user's ``optimizer.start_points`` (known designs) come first; then
   the first ``optimizer.initial`` candidates (default 2d + 1 for d free
   parameters) are the first points of a scrambled Sobol sequence (``scipy.stats.qmc``, seeded
   with ``optimizer.seed``) over the bounds. A start point already among the candidates is
   not proposed again, so a restart continues the design where it stopped.
   With a ``screen`` stage, the screening optimisation (its own job, the scene with the
   screen's overrides) runs first, and its best ``screen.confirm`` points replace the Sobol
   design.
2. **Model-based proposals.** Then Optuna's TPE sampler (multivariate, seeded) proposes. Its
   study is built afresh every round from the finished candidates (objective |q − target|), the
   pending ones (RUNNING trials: the constant-liar rule keeps a batch from piling onto one
   point) and the infeasible or failed ones (objective +∞: ranked worst, so the sampler moves
   away from them). The sampler's seed is derived from ``optimizer.seed`` and the number of
   trials it is given, so the same database gives the same proposals.

Every proposal is checked by the geometry code (:func:`lmee_hpc.optimize.candidates.check`)
before it is queued; an infeasible one costs no run and is told to the optimiser in this process
only (after a restart it may be proposed and refused again: a few milliseconds). Feasible ones
are linked to the optimisation's job as ordinary runs (:func:`~lmee_hpc.optimize.history.add_candidates`):
any worker solves them, and a point that is already a run (same scene) is reused, not re-run.

``batch`` candidates are kept pending: the first batch is proposed at once, and each time a
run ends the loop proposes as many as have ended (a new, smaller batch), so no worker waits for
the slowest run of a batch. The loop stops proposing when the target is reached (the best candidate's interval q ± e lies within
target ± tolerance), when the evaluation budget is used (finished + pending candidates), or when
the wall-time budget since the first candidate has passed; pending runs are still waited for.
"""

from __future__ import annotations

import hashlib
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Callable

from ..store.engine import Store
from ..store.models import CANCELLED, DONE, FAILED, QUEUED
from . import candidates as cand
from .history import Answer, History, add_candidates, answer, ensure_job, load
from .spec import OptimizeSpec

log = logging.getLogger(__name__)

#: Proposals the sampler may make per wanted candidate before a round gives up (infeasible or
#: repeated points cost nothing but must not loop for ever).
MAX_TRIES_PER_CANDIDATE = 25


@dataclass
class Outcome:
    """How a call of :func:`optimize` ended."""

    history: History
    answer: Answer
    reason: str                        # target, evaluations, wall_time, no-proposal, terminated
    queued: int = 0                    # runs this call queued
    reused: int = 0                    # candidates that were already runs in the database
    infeasible: list[cand.Checked] = field(default_factory=list)
    screen: "Outcome | None" = None    # the screening stage, if the spec has one


def stop_reason(spec: OptimizeSpec, hist: History, ans: Answer,
                now: float | None = None) -> str | None:
    """Why no further candidate should be proposed, or None."""
    if ans.reached:
        return "target"
    if len(hist.evaluated()) + len(hist.pending()) >= spec.budget.evaluations:
        return "evaluations"
    if spec.budget.wall_time_s is not None and hist.elapsed_s(now) >= spec.budget.wall_time_s:
        return "wall_time"
    return None


def optimize(store: Store, spec: OptimizeSpec, *, batch: int | None = None,
             work: Callable[[str], bool] | None = None, source: str | None = None,
             poll_s: float = 2.0) -> Outcome:
    """Run (or resume) the optimisation until it stops; see the module docstring.

    Args:
        store: the open database.
        spec: the optimisation.
        batch: candidates per batch (default ``spec.optimizer.batch``).
        work: called with the job id while candidates are queued; solves one of them (an
            in-process worker) and returns False to stop the optimisation (a signal). None:
            only wait for other workers, polling every poll_s.
        source: the spec file's path, recorded with the job.
        poll_s: wait between looks at the queue when ``work`` is None, s.
    """
    batch = batch or spec.optimizer.batch
    screened: list[dict[str, float]] | None = None
    if spec.screen is not None:
        first = optimize(store, spec.screening_spec(), batch=batch, work=work, source=source,
                         poll_s=poll_s)
        if first.reason == "terminated":
            return first
        screened = best_points(first.history, spec.screen.confirm)
    else:
        first = None
    out = _run(store, spec, batch, work, source, poll_s, screened)
    out.screen = first
    return out


def _run(store, spec, batch, work, source, poll_s, screened) -> Outcome:
    jid = ensure_job(store, spec, source)
    infeasible: list[cand.Checked] = []
    queued = reused = 0
    exhausted = False
    while True:
        hist = load(store, spec)
        ans = answer(hist)
        pending = hist.pending()
        reason = stop_reason(spec, hist, ans)
        if reason is None and not exhausted and len(pending) < batch:
            left = spec.budget.evaluations - len(hist.evaluated()) - len(pending)
            picks, refused = propose(spec, hist, min(batch - len(pending), left), infeasible,
                                     screened)
            infeasible += refused
            if picks:
                b = hist.n_batches
                n_new = add_candidates(store, jid, b, [c.plan for c in picks], spec.max_attempts)
                queued += n_new
                reused += len(picks) - n_new
                log.info("optimisation %s: batch %d, %d candidate(s) (%d new run(s)), %d "
                         "refused by the geometry check", spec.name, b, len(picks), n_new,
                         len(refused))
                continue
            exhausted = True  # nothing new to propose; finish what is pending
        if not pending:
            return Outcome(hist, ans, reason or "no-proposal", queued, reused, infeasible)
        if work is not None and any(c.state == QUEUED for c in pending):
            if not work(jid):
                return Outcome(load(store, spec), ans, "terminated", queued, reused,
                               infeasible)
        else:
            time.sleep(poll_s)


# --------------------------------------------------------------------------------------------
# Proposals

def _key(values: dict[str, float]) -> tuple:
    return tuple(sorted(values.items()))


def start_design(spec: OptimizeSpec) -> list[dict[str, float]]:
    """The given start points, then the scrambled Sobol points, rounded as they are queued."""
    from scipy.stats import qmc

    keys = list(spec.free)
    sob = qmc.Sobol(d=len(keys), scramble=True, seed=spec.optimizer.seed)
    n = spec.n_initial()
    u = sob.random(2 ** math.ceil(math.log2(max(n, 2))))[:n]  # balanced: a power of 2, cut
    out = [{k: cand.round_value(spec, k, p[k]) for k in keys}
           for p in spec.optimizer.start_points]
    for row in u:
        vals = {}
        for k, x in zip(keys, row):
            b = spec.free[k]
            if spec.is_int(k):
                vals[k] = cand.round_value(spec, k, math.floor(b.low + x * (b.high - b.low + 1)
                                                              - 1e-12))
            else:
                vals[k] = cand.round_value(spec, k, b.low + x * (b.high - b.low))
        out.append(vals)
    return out


def best_points(hist: History, n: int) -> list[dict[str, float]]:
    """The free-parameter values of the ``n`` best scored candidates (ties: proposal order)."""
    ranked = sorted(hist.scored(), key=lambda c: (c.objective, c.position))
    return [dict(c.values) for c in ranked[:n]]


def propose(spec: OptimizeSpec, hist: History, n: int, known_bad: list[cand.Checked],
            start: list[dict[str, float]] | None = None
            ) -> tuple[list[cand.Checked], list[cand.Checked]]:
    """Up to ``n`` new feasible candidates, and the infeasible proposals met on the way.

    ``start`` replaces the Sobol start design (the best points of a screening stage).
    Deterministic: the same history and the same ``known_bad`` give the same proposals.
    """
    seen = {_key(c.values) for c in hist.candidates} | {_key(c.values) for c in known_bad}
    seen_runs = {c.run_id for c in hist.candidates}
    picks: list[cand.Checked] = []
    refused: list[cand.Checked] = []

    def take(ch: cand.Checked) -> bool:
        seen.add(_key(ch.values))
        if not ch.feasible:
            refused.append(ch)
            return False
        if ch.plan.run_id in seen_runs:  # another value that rounds to the same scene
            return False
        seen_runs.add(ch.plan.run_id)
        picks.append(ch)
        return True

    for vals in (start_design(spec) if start is None else start):
        if len(picks) >= n:
            return picks, refused
        if _key(vals) not in seen:
            take(cand.check(spec, vals))
    if len(picks) >= n:
        return picks, refused
    study, dists = _study(spec, hist, known_bad + refused)
    tries = 0
    while len(picks) < n and tries < MAX_TRIES_PER_CANDIDATE * n:
        tries += 1
        trial = study.ask(dists)
        vals = {k: cand.round_value(spec, k, v) for k, v in trial.params.items()}
        if _key(vals) in seen:
            study.tell(trial, math.inf)  # a repeat: worthless to propose again
            continue
        ok = take(cand.check(spec, vals))
        if not ok:
            study.tell(trial, math.inf)
        # a feasible pick stays RUNNING in the study: the constant liar spreads the batch
    return picks, refused


def _study(spec: OptimizeSpec, hist: History, bad: list[cand.Checked]):
    """A fresh in-memory Optuna study holding every candidate as a trial (seeded sampler)."""
    import optuna
    from optuna.distributions import FloatDistribution, IntDistribution
    from optuna.trial import TrialState, create_trial

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = {}
    for k, b in spec.free.items():
        dists[k] = (IntDistribution(int(b.low), int(b.high)) if spec.is_int(k)
                    else FloatDistribution(b.low, b.high))
    trials = []
    for c in hist.candidates:
        if c.state == CANCELLED or any(v is None for v in c.values.values()):
            continue
        params = {k: _clip(spec, k, v) for k, v in c.values.items()}
        if c.pending:
            trials.append(create_trial(state=TrialState.RUNNING, params=params,
                                       distributions=dists))
        elif c.state == DONE and c.objective is not None:
            trials.append(create_trial(params=params, distributions=dists, value=c.objective))
        elif c.state in (DONE, FAILED):
            trials.append(create_trial(params=params, distributions=dists, value=math.inf))
    for ch in bad:
        trials.append(create_trial(params={k: _clip(spec, k, v) for k, v in ch.values.items()},
                                   distributions=dists, value=math.inf))
    digest = hashlib.sha256(f"{spec.optimizer.seed}:{len(trials)}".encode()).digest()
    sampler = optuna.samplers.TPESampler(
        seed=int.from_bytes(digest[:4], "little"), n_startup_trials=0, multivariate=True,
        constant_liar=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.add_trials(trials)
    return study, dists


def _clip(spec: OptimizeSpec, k: str, v: float) -> float:
    b = spec.free[k]
    return min(max(v, b.low), b.high)
