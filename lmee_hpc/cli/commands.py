"""``submit``, ``run``, ``worker``, ``cancel``, ``retry``, ``schema``."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import Annotated

import typer

from .app import (EXIT_FAILED, EXIT_OK, EXIT_TERMINATED, EXIT_USAGE, DbOpt, FormatOpt, JobOpt,
                  ResultsOpt, app, emit, fail, handle_errors, print_json)

SpecArg = Annotated[Path, typer.Argument(help="job spec file (YAML or JSON)", show_default=False)]


def _submit(spec: Path, db: str | None, results: str | None, quiet: bool = False):
    from ..spec.job import load_job
    from ..store import open_store
    from ..store.queue import submit

    job, out_dir = load_job(spec)
    plans = job.expand()  # every run validated before the database is touched
    store = open_store(db, results)
    try:
        _check_link_laws(store, plans)
        rep = submit(store, job, plans, source=str(spec.resolve()),
                     output_dir=str(out_dir) if out_dir else None)
    finally:
        store.dispose()
    if not quiet:
        what = "already submitted" if rep.job_existed else "submitted"
        typer.echo(f"job {rep.name} ({rep.job_id[:12]}) {what}: {rep.n_runs} runs, "
                   f"{rep.n_new} new runs queued"
                   + (f", {rep.n_runs - rep.n_new} already in the database"
                      if rep.n_new < rep.n_runs else ""))
    return rep


def _check_link_laws(store, plans) -> None:
    """Network runs may name only link laws this database holds (refused before queueing)."""
    from ..errors import SpecInvalid
    names = {p.scene.solver.link_law for p in plans if p.scene.solver.model == "network"}
    names.discard("affine")
    if not names:
        return
    from ..network.store import load_law
    missing = sorted(n for n in names if load_law(n, store=store) is None)
    if missing:
        raise SpecInvalid(f"solver.link_law: no stored link law {', '.join(missing)} in this "
                          "database (see `lmee network laws`; fit one with `lmee network fit`)")


def _setup_logging(verbose: bool) -> None:
    rank = ""
    try:
        if "mpi4py.MPI" in sys.modules:
            from mpi4py import MPI
            if MPI.COMM_WORLD.size > 1:
                rank = f"[{MPI.COMM_WORLD.rank}] "
    except Exception:  # pragma: no cover
        pass
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"%(asctime)s {rank}%(levelname)s %(message)s",
                                           datefmt="%H:%M:%S"))
    # The console shows lmee's own messages and everyone's warnings; each run's log file
    # (results/logs/<run_id>.log) keeps everything, compiler chatter included.
    handler.addFilter(lambda r: getattr(r, "console", True) and (
        r.name.startswith("lmee_hpc") or r.levelno >= logging.WARNING or verbose))
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)


@app.command()
@handle_errors
def submit(spec: SpecArg, db: DbOpt = None, results: ResultsOpt = None,
           dry_run: Annotated[bool, typer.Option("--dry-run", help="validate and list the runs; "
                                                 "change nothing")] = False,
           format: FormatOpt = "table") -> None:
    """Validate SPEC, expand its sweep and queue every run not yet in the database.

    Idempotent: submitting the same spec again queues 0 new runs.
    """
    if dry_run:
        from ..spec.job import load_job

        job, _ = load_job(spec)
        plans = job.expand()
        rows = [{"run": p.index + 1, "run_id": p.run_id, "family": p.scene.geometry.family,
                 "params": p.params} for p in plans]
        emit(rows, None, format, ["run", "run_id", "family", "params"])
        typer.echo(f"{len(plans)} runs valid (dry run: nothing queued)", err=True)
        return
    _submit(spec, db, results)


@app.command()
@handle_errors
def worker(db: DbOpt = None, results: ResultsOpt = None,
           max_runs: Annotated[int | None, typer.Option(
               "--max-runs", min=1, help="stop after N runs (per rank group)")] = None,
           idle_exit: Annotated[bool, typer.Option(
               "--idle-exit", help="stop once no run is queued or running")] = False,
           lease: Annotated[float, typer.Option(
               "--lease", min=0.5, help="lease length, s (renewed every lease/3 s)")] = 60.0,
           ranks_per_run: Annotated[int, typer.Option(
               "--ranks-per-run", min=1, help="MPI ranks per run (must divide the world size)")] = 1,
           poll: Annotated[float, typer.Option("--poll", min=0.05,
                                               help="wait between claims when idle, s")] = 2.0,
           job: JobOpt = None,
           pipeline: Annotated[str | None, typer.Option(
               "--pipeline", hidden=True, envvar="LMEE_PIPELINE",
               help="FOR TESTING: module:function used instead of lmee_hpc.pipeline.run_scene")]
           = None,
           verbose: Annotated[bool, typer.Option("--verbose", "-v")] = False) -> None:
    """Claim queued runs and solve them (under mpirun: one run per group of K ranks)."""
    from ..worker import load_pipeline, run_worker, world_comm

    _setup_logging(verbose)
    comm = world_comm()
    if comm.size % ranks_per_run:
        fail(f"--ranks-per-run {ranks_per_run} does not divide the {comm.size} ranks", EXIT_USAGE)
    try:
        fn = load_pipeline(pipeline)
    except ImportError as exc:
        fail(f"the solver pipeline does not import: {exc}", EXIT_FAILED)
    job_ids = None
    if job:
        job_ids = _job_ids(db, job) if comm.rank == 0 else None
        job_ids = comm.bcast(job_ids, root=0) if comm.size > 1 else job_ids
    summary = run_worker(db, results, pipeline=fn, max_runs=max_runs, idle_exit=idle_exit,
                         lease_s=lease, ranks_per_run=ranks_per_run, poll_s=poll,
                         job_ids=job_ids, comm=comm)
    logging.getLogger("lmee_hpc.worker").info(
        "worker stopped (%s): %d done, %d failed, %d requeued, %d released, %d lost",
        summary.reason, summary.done, summary.failed, summary.requeued, summary.released,
        summary.lost)
    if summary.reason == "terminated":
        raise typer.Exit(EXIT_TERMINATED)


def _job_ids(db, refs):
    from ..store import open_store
    from ..store.queue import resolve_jobs

    store = open_store(db, create=False)
    try:
        with store.read() as s:
            return resolve_jobs(s, refs)
    finally:
        store.dispose()


@app.command()
@handle_errors
def run(spec: SpecArg, db: DbOpt = None, results: ResultsOpt = None,
        lease: Annotated[float, typer.Option("--lease", min=0.5, help="lease length, s")] = 60.0,
        ranks_per_run: Annotated[int, typer.Option("--ranks-per-run", min=1)] = 1,
        pipeline: Annotated[str | None, typer.Option(
            "--pipeline", hidden=True, help="FOR TESTING: module:function pipeline")] = None,
        format: FormatOpt = "table") -> None:
    """Submit SPEC, work on its runs in this process until the job is finished, print results.

    Exit code 0 when every run is DONE, 1 when some FAILED or were CANCELLED.
    """
    from ..worker import load_pipeline, run_worker, world_comm

    _setup_logging(False)
    comm = world_comm()
    rep = _submit(spec, db, results) if comm.rank == 0 else None
    rep = comm.bcast(rep, root=0) if comm.size > 1 else rep
    try:
        fn = load_pipeline(pipeline)
    except ImportError as exc:
        fail(f"the solver pipeline does not import: {exc}", EXIT_FAILED)
    summary = run_worker(db, results, pipeline=fn, idle_exit=True, lease_s=lease,
                         ranks_per_run=ranks_per_run, job_ids=[rep.job_id], poll_s=0.5,
                         comm=comm)
    if summary.reason == "terminated":
        raise typer.Exit(EXIT_TERMINATED)
    if comm.rank != 0:
        return
    from ..store import open_store
    from ..store.query import DEFAULT_TABLE_COLUMNS, query_rows

    store = open_store(db, results, create=False)
    try:
        rows = query_rows(store, jobs=[rep.job_id])
    finally:
        store.dispose()
    emit(rows, None, format, DEFAULT_TABLE_COLUMNS + ["failure_class"])
    bad = [r for r in rows if r["state"] != "DONE"]
    if bad:
        typer.echo(f"{len(bad)} of {len(rows)} runs did not finish DONE", err=True)
        raise typer.Exit(EXIT_FAILED)


@app.command()
@handle_errors
def cancel(run_ids: Annotated[list[str] | None, typer.Argument(
               help="run ids (≥ 6-character prefixes)", show_default=False)] = None,
           job: JobOpt = None, db: DbOpt = None) -> None:
    """Cancel queued and running runs of jobs (--job) or single runs."""
    from ..store import open_store
    from ..store.queue import cancel as do_cancel

    if not run_ids and not job:
        fail("name runs or --job", EXIT_USAGE)
    store = open_store(db, create=False)
    try:
        n = do_cancel(store, jobs=job or [], runs=run_ids or [])
    finally:
        store.dispose()
    typer.echo(f"{n} runs cancelled")


@app.command()
@handle_errors
def retry(run_ids: Annotated[list[str] | None, typer.Argument(
              help="run ids (≥ 6-character prefixes)", show_default=False)] = None,
          job: JobOpt = None, db: DbOpt = None,
          state: Annotated[list[str] | None, typer.Option(
              "--state", help="which runs: FAILED and/or CANCELLED (default both)")] = None
          ) -> None:
    """Queue FAILED/CANCELLED runs again (fresh attempt count)."""
    from ..store import open_store
    from ..store.queue import retry as do_retry

    if not run_ids and not job:
        fail("name runs or --job", EXIT_USAGE)
    states = [s.upper() for s in state] if state else ["FAILED", "CANCELLED"]
    if any(s not in ("FAILED", "CANCELLED") for s in states):
        fail("--state: FAILED or CANCELLED", EXIT_USAGE)
    store = open_store(db, create=False)
    try:
        n = do_retry(store, jobs=job or [], runs=run_ids or [], states=states)
    finally:
        store.dispose()
    typer.echo(f"{n} runs queued again")


@app.command()
@handle_errors
def schema(out: Annotated[Path, typer.Option("--out", "-o", help="job schema file to write; the "
                                             "optimisation schema goes beside it")]
           = Path("schemas/jobspec.schema.json"),
           check: Annotated[bool, typer.Option("--check", help="exit 1 if a file is not "
                                               "current; write nothing")] = False,
           stdout: Annotated[bool, typer.Option("--stdout", help="print the job schema instead")]
           = False
           ) -> None:
    """Write the JSON Schemas of job specs (default schemas/jobspec.schema.json) and, beside
    it, of optimisation specs (optimize.schema.json)."""
    from ..optimize.spec import optimize_schema
    from ..spec.job import job_schema

    def text(schema):
        return json.dumps(schema, indent=2, sort_keys=True, ensure_ascii=False) + "\n"

    files = {out: text(job_schema()), out.parent / "optimize.schema.json": text(optimize_schema())}
    if stdout:
        sys.stdout.write(files[out])
        return
    if check:
        for path, body in files.items():
            current = path.read_text(encoding="utf-8") if path.exists() else ""
            if current != body:
                fail(f"{path} is not current: run `lmee schema`", EXIT_FAILED)
            typer.echo(f"{path} is current")
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    for path, body in files.items():
        path.write_text(body, encoding="utf-8")
        typer.echo(f"wrote {path}")


_ = (EXIT_OK, print_json)
