"""``lmee optimize SPEC``: inverse design over the queue (and ``--status``: the best point)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from .app import (EXIT_FAILED, EXIT_TERMINATED, DbOpt, FormatOpt, ResultsOpt, app, emit, fail,
                  handle_errors, print_json)

OptSpecArg = Annotated[Path, typer.Argument(help="optimisation spec file (YAML or JSON)",
                                            show_default=False)]

_REASONS = {"target": "target reached", "evaluations": "evaluation budget used",
            "wall_time": "wall-time budget used",
            "no-proposal": "the optimiser found no new feasible candidate",
            "terminated": "stopped by a signal (pending runs stay queued)"}


@app.command()
@handle_errors
def optimize(spec: OptSpecArg, db: DbOpt = None, results: ResultsOpt = None,
             batch: Annotated[int | None, typer.Option(
                 "--batch", "-b", min=1, help="candidates proposed at once (default: the "
                 "spec's optimizer.batch); start as many workers to keep them busy")] = None,
             work: Annotated[bool, typer.Option(
                 "--work/--no-work", help="also solve candidates in this process (like lmee "
                 "run); --no-work leaves them to other workers (lmee worker, mpirun, Slurm)")]
             = True,
             status: Annotated[bool, typer.Option(
                 "--status", help="show the optimisation and its best point; change nothing")]
             = False,
             lease: Annotated[float, typer.Option("--lease", min=0.5, help="lease length, s")]
             = 60.0,
             poll: Annotated[float, typer.Option("--poll", min=0.05,
                                                 help="wait while others solve, s")] = 2.0,
             pipeline: Annotated[str | None, typer.Option(
                 "--pipeline", hidden=True, envvar="LMEE_PIPELINE",
                 help="FOR TESTING: module:function pipeline")] = None,
             format: FormatOpt = "table") -> None:
    """Find the free parameters of SPEC that meet its objective; every candidate is a run.

    Resumable: run it again after an interruption and it continues from the database (no run
    lost, none repeated). Exit 0 when the target is reached, 1 when the budget ran out first.
    """
    from ..optimize.history import answer, load
    from ..optimize.spec import load_optimize
    from ..store import open_store

    opt = load_optimize(spec)
    if status:
        store = open_store(db, results, create=False)
        try:
            hist = load(store, opt)
            screen = load(store, opt.screening_spec()) if opt.screen else None
        finally:
            store.dispose()
        if not hist.exists and not (screen and screen.exists):
            fail(f"optimisation {opt.name} has not started in {store.masked_url()} "
                 f"(run lmee optimize {spec})", 4)
        _report(hist, answer(hist), None, format, screen)
        return

    from .commands import _setup_logging
    from ..optimize.driver import optimize as run_optimize

    _setup_logging(False)
    work_fn = None
    if work:
        from ..worker import load_pipeline, run_worker, world_comm

        comm = world_comm()
        if comm.size > 1:
            fail("lmee optimize proposes candidates from one process: run it without mpirun "
                 "and start MPI workers separately (mpirun -n N lmee worker)", 2)
        try:
            fn = load_pipeline(pipeline)
        except ImportError as exc:
            fail(f"the solver pipeline does not import: {exc}", EXIT_FAILED)

        def work_fn(job_id: str) -> bool:
            s = run_worker(db, results, pipeline=fn, idle_exit=True, max_runs=1,
                           lease_s=lease, job_ids=[job_id], poll_s=min(poll, 0.5), comm=comm)
            return s.reason != "terminated"

    store = open_store(db, results)
    t0 = time.time()
    try:
        out = run_optimize(store, opt, batch=batch, work=work_fn, source=str(spec.resolve()),
                           poll_s=poll)
    finally:
        store.dispose()
    if out.infeasible:
        typer.echo(f"{len(out.infeasible)} proposal(s) refused by the geometry check, e.g. "
                   f"{_values(out.infeasible[0].values)}: {out.infeasible[0].reason}", err=True)
    _report(out.history, out.answer, (out.reason, time.time() - t0, out.queued, out.reused),
            format, out.screen.history if out.screen else None)
    if out.reason == "terminated":
        raise typer.Exit(EXIT_TERMINATED)
    if not out.answer.reached:
        raise typer.Exit(EXIT_FAILED)


def _values(v: dict) -> str:
    return " ".join(f"{k}={x:.6g}" if isinstance(x, float) else f"{k}={x}" for k, x in v.items())


def _values_doc(d: dict) -> str:
    return "; ".join(f"{sec}.{k}={v}" for sec, f in d.items() for k, v in f.items())


def _pm(c) -> str:
    if c.quantity is None:
        return "-"
    return f"{c.quantity:.5g} ± {c.error:.2g}" if c.error is not None else f"{c.quantity:.5g}"


def _report(hist, ans, ended, format: str, screen=None) -> None:
    from ..optimize.history import answer

    spec = hist.spec
    obj = spec.objective
    qname = "G" if obj.kind != "dR" else f"ΔΩ/Ω0(λ={obj.lam:g})"
    rows = []
    best_id = ans.best.run_id if ans.best else None
    tied = {c.run_id for c in ans.tied}
    for c in hist.candidates:
        rows.append(dict(n=c.position + 1, batch=c.batch, run_id=c.run_id, **c.values,
                         state=c.state, quantity=c.quantity, error=c.error,
                         objective=c.objective, wall_time_s=c.wall_time_s,
                         failure_class=c.failure_class, error_note=c.error_note,
                         mark="best" if c.run_id == best_id else
                         ("tied" if c.run_id in tied else "")))
    summary = _summary(hist, ans)
    if ended is not None:
        summary.update(stopped=ended[0], this_call_wall_time_s=ended[1], queued=ended[2],
                       reused=ended[3])
    if screen is not None:
        summary["screen"] = _summary(screen, answer(screen))
    if format == "json":
        print_json({"summary": summary, "candidates": rows})
        return
    cols = ["n", "batch", "run_id", *spec.free, "state", "quantity", "error", "objective",
            "wall_time_s", "mark"]
    emit(rows, cols, format, cols)
    if format != "table":
        return
    typer.echo("")
    goal = (f"smallest |G| (target |G| ≤ {obj.tolerance:g})"
            if obj.kind == "min_abs_gauge_factor" else f"{qname} = {obj.target:g} ± {obj.tolerance:g}")
    typer.echo(f"optimisation {spec.name} ({hist.job_id[:16]}): {goal}")
    typer.echo(f"  {summary['evaluations']} evaluation(s) in {summary['batches']} batch(es) "
               f"({summary['done']} done, {summary['failed']} failed, {summary['pending']} "
               f"pending) of a budget of {spec.budget.evaluations}; wall time "
               f"{summary['elapsed_s']:.0f} s since the optimisation started, "
               f"{summary['run_wall_time_s']:.0f} s of run wall time")
    if screen is not None:
        s = summary["screen"]
        typer.echo(f"  screening ({screen.spec.name}, overrides "
                   f"{_values_doc(hist.spec.screen.overrides)}): {s['evaluations']} run(s), "
                   f"{s['run_wall_time_s']:.0f} s of run wall time; its best "
                   f"{hist.spec.screen.confirm} point(s) "
                   f"{'started' if hist.candidates else 'will start'} this stage")
    if ended is not None:
        typer.echo(f"  stopped: {_REASONS.get(ended[0], ended[0])}; this call queued "
                   f"{ended[2]} run(s), reused {ended[3]}, took {ended[1]:.0f} s")
    b = ans.best
    if b is None:
        typer.echo("  no candidate has a value yet")
        return
    typer.echo(f"  best: {_values(b.values)}  {qname} = {_pm(b)}  (|{qname} − target| = "
               f"{b.objective:.3g}; run {b.run_id[:12]}; error: {b.error_note})")
    verdict = ("target reached" if ans.reached else "target not reached")
    if not ans.verified:
        verdict += " (no error estimate: judged by the value alone)"
    typer.echo(f"  {verdict}")
    if ans.tied:
        typer.echo(f"  {len(ans.tied)} other candidate(s) cannot be told apart from it within "
                   f"their error estimates: " + "; ".join(
                       f"{_values(c.values)} ({_pm(c)})" for c in ans.tied[:5]))


def _summary(hist, ans) -> dict:
    cs = hist.candidates
    b = ans.best
    return dict(
        name=hist.spec.name, job_id=hist.job_id, evaluations=len(hist.evaluated()) +
        len(hist.pending()), batches=hist.n_batches,
        done=sum(c.state == "DONE" for c in cs), failed=sum(c.state == "FAILED" for c in cs),
        pending=len(hist.pending()), elapsed_s=_elapsed(hist),
        run_wall_time_s=sum(c.wall_time_s or 0.0 for c in cs),
        reached=ans.reached, verified=ans.verified,
        best=None if b is None else dict(run_id=b.run_id, values=b.values,
                                         quantity=b.quantity, error=b.error,
                                         error_note=b.error_note, objective=b.objective),
        tied=[dict(run_id=c.run_id, values=c.values, quantity=c.quantity, error=c.error)
              for c in ans.tied])


def _elapsed(hist) -> float:
    """From the optimisation's start to its last run's end (or now, while runs are pending);
    runs reused from before the start count as ending at the start."""
    if hist.created_at is None or not hist.candidates:
        return 0.0
    if hist.pending():
        return time.time() - hist.created_at
    return max([c.finished_at or 0.0 for c in hist.candidates] + [hist.created_at]) \
        - hist.created_at
