"""``status`` and ``query``: read-only, fast, and free of MPI/PETSc/DOLFINx imports."""

from __future__ import annotations

import time
from typing import Annotated

import typer

from .app import (DbOpt, FormatOpt, JobOpt, ResultsOpt, app, emit, handle_errors, print_json,
                  split_columns)


@app.command()
@handle_errors
def status(db: DbOpt = None, job: JobOpt = None,
           running: Annotated[bool, typer.Option("--running", "-r",
                                                 help="also list running runs")] = False,
           format: FormatOpt = "table", results: ResultsOpt = None) -> None:
    """Runs per job and state (queued / running / done / failed / cancelled), and the Slurm jobs
    of `lmee slurm submit` with their Slurm state.

    Where squeue exists, runs held by workers whose Slurm job has ended are first put back in
    the queue (no waiting for their leases).
    """
    from ..slurm import reconcile
    from ..store import open_store
    from .. import RESULT_FORMAT_VERSION
    from ..store.queue import job_counts, other_format_pending, resolve_jobs
    from ..store.queue import running as running_runs
    from .slurm import status_rows

    store = open_store(db, results, create=False)
    try:
        ids = None
        if job:
            with store.read() as s:
                ids = resolve_jobs(s, job)
        requeued = reconcile(store)
        rows = job_counts(store, ids)
        live = running_runs(store) if running else []
        other = other_format_pending(store)
    finally:
        store.dispose()
    if requeued:
        typer.echo(f"requeued {requeued} run(s) whose worker's Slurm job had ended", err=True)
    for fmt, n in sorted(other.items()):
        typer.echo(f"note: {n} queued or running run(s) have result format {fmt}; this lmee_hpc "
                   f"makes format {RESULT_FORMAT_VERSION} and its workers do not run them (lmee "
                   f"cancel them, or submit their jobs again)", err=True)
    slurm_rows = status_rows(store.results_root, [r["job_id"] for r in rows])
    for r in rows:
        r["created"] = time.strftime("%Y-%m-%d %H:%M", time.localtime(r["created_at"]))
    cols = ["job_id", "name", "family", "created", "total", "QUEUED", "RUNNING", "DONE",
            "FAILED", "CANCELLED"]
    if format == "json":
        print_json({"database": store.masked_url(), "jobs": rows, "running": live,
                    "slurm": slurm_rows})
        return
    if format == "table":
        typer.echo(f"database {store.masked_url()}")
    emit(rows, cols, format, cols)
    if slurm_rows and format == "table":
        typer.echo("")
        emit(slurm_rows, ["slurm_job", "job", "kind", "submitted", "state"], "table", [])
    if running and format == "table":
        typer.echo("")
        if live:
            for r in live:
                r["progress"] = (f"{r['step']}/{r['steps']} λ={r['lam']:.3f}"
                                 if r["step"] is not None else "-")
            emit(live, ["run_id", "family", "worker", "attempt", "progress", "elapsed_s",
                        "heartbeat_age_s", "lease_left_s"], "table", [])
        else:
            typer.echo("no run is running")


@app.command()
@handle_errors
def query(db: DbOpt = None, job: JobOpt = None,
          family: Annotated[list[str] | None, typer.Option("--family", help="repeatable")] = None,
          state: Annotated[list[str] | None, typer.Option(
              "--state", help="QUEUED, RUNNING, DONE, FAILED, CANCELLED; repeatable")] = None,
          where: Annotated[str | None, typer.Option(
              "--where", "-w", help='filter, e.g. "gamma < 2 and (k >= 1.7 or state == \'FAILED\')"')]
          = None,
          columns: Annotated[str | None, typer.Option(
              "--columns", "-c", help="comma-separated keys (result columns or parameter names)")]
          = None,
          format: FormatOpt = "table",
          curves: Annotated[bool, typer.Option("--curves", help="curve points (lambda, dR, "
                                               "stress, …) instead of one row per run")] = False,
          stats: Annotated[bool, typer.Option(
              "--stats", help="per parameter point (seeds pooled): percolation probability and "
                              "mean, std, sem, 95 % interval and count of each column over the "
                              "percolating runs; table: one line per quantity")] = False,
          best: Annotated[bool, typer.Option(
              "--best", help="optimisations (lmee optimize) among --job: the best candidate "
                             "and those that cannot be told apart from it")] = False,
          limit: Annotated[int | None, typer.Option("--limit", min=1)] = None) -> None:
    """Results of runs, filtered in SQL by --job/--family/--state/--where."""
    from ..store import open_store
    from ..store import query as q

    if best:
        _best(db, job or [], format)
        return

    if state:
        bad = [s for s in state if s.upper() not in ("QUEUED", "RUNNING", "DONE", "FAILED",
                                                      "CANCELLED")]
        if bad:
            raise typer.BadParameter(f"unknown state {bad[0]!r}", param_hint="--state")
    cols = split_columns(columns)
    store = open_store(db, create=False)
    try:
        if curves:
            rows = q.curve_rows(store, job or [], family or [], state or [], where)
            emit(rows, cols, format, ["run_id", "params", "step", "lambda", "dR", "stress"])
            return
        fetch = None
        if cols and not stats:
            fetch = cols
        elif stats:
            fetch = ["params", "job_id", "job", "family", "state", "percolates",
                     *(cols or q.STAT_COLUMNS_DEFAULT)]
        elif format == "table":
            fetch = q.DEFAULT_TABLE_COLUMNS
        rows = q.query_rows(store, job or [], family or [], state or [], where, limit,
                            columns=fetch, raw_json=(format == "csv" and not stats))
    finally:
        store.dispose()
    if stats:
        srows = q.stats(rows, cols)
        if format == "table":
            emit(q.stats_long(srows, cols or q.STAT_COLUMNS_DEFAULT), None, "table",
                 ["job", "family", "params", "quantity", "n", "mean", "std", "sem", "ci95_low",
                  "ci95_high"])
            return
        base = ["job", "family", "params"]
        stat_cols = [k for k in (srows[0] if srows else {}) if k not in base + ["job_id"]]
        emit(srows, None, format, base + stat_cols)
        return
    emit(rows, cols, format, q.DEFAULT_TABLE_COLUMNS)


def _best(db, jobs, format: str) -> None:
    """``lmee query --best``: the answer of each optimisation job, from the database alone."""
    from ..optimize.history import answer, load
    from ..optimize.spec import optimize_from_data
    from ..report.optimize import optimization_jobs
    from ..store import open_store

    store = open_store(db, create=False)
    try:
        found = optimization_jobs(store, jobs)
        rows = []
        for jid, doc in found:
            spec = optimize_from_data(doc)
            hist = load(store, spec, jid)
            ans = answer(hist)
            for c, mark in ([(ans.best, "best")] if ans.best else []) + \
                    [(c, "tied") for c in ans.tied]:
                rows.append(dict(job=spec.name, mark=mark, run_id=c.run_id, params=c.values,
                                 quantity=c.quantity, error=c.error, objective=c.objective,
                                 target=spec.objective.target, tolerance=spec.objective.tolerance,
                                 reached=ans.reached, verified=ans.verified,
                                 evaluations=len(hist.evaluated()), error_note=c.error_note))
    finally:
        store.dispose()
    if not found:
        typer.echo("no optimisation among these jobs (lmee optimize makes them)", err=True)
        raise typer.Exit(4)
    emit(rows, None, format, ["job", "mark", "run_id", "params", "quantity", "error",
                              "objective", "reached", "verified", "evaluations"])
