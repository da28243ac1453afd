"""``lmee slurm submit``: write an sbatch script from a template and submit it; the Slurm part of
``lmee status``.

Two templates (Python :class:`string.Template`, ``$name`` placeholders, ``$$`` a literal ``$``),
package data in ``lmee_hpc/cli/templates/`` (so they are found in any install; ``scripts/slurm/``
holds links to them for reading and hand use):

- ``array.sbatch.tmpl``: a job array of ``--workers`` independent single-node workers, each of
  ``--ranks-per-run`` ranks (the default);
- ``mpi.sbatch.tmpl``: one allocation of ``--nodes`` × ``--ntasks-per-node`` ranks whose ranks form
  groups of ``--ranks-per-run`` (chosen when ``--nodes`` or ``--ntasks-per-node`` is given).

The script and the Slurm job ids are kept in ``<results>/slurm/<job name>/``: ``<stamp>-<kind>.sbatch``
and ``slurm_jobs.json`` (a list of records: Slurm job id, lmee job ids, script, time), which
``lmee status`` reads to show those jobs and their Slurm states.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path
from string import Template
from typing import Annotated, Any

import typer

from ..slurm import SQLITE_WARNING

from .app import EXIT_FAILED, EXIT_USAGE, DbOpt, ResultsOpt, app, fail, handle_errors

slurm_app = typer.Typer(help="Run workers on a Slurm cluster (sbatch scripts from templates).",
                        no_args_is_help=True)
app.add_typer(slurm_app, name="slurm")

#: Exit code when ``sbatch`` is not on PATH (the shell's "command not found").
EXIT_NO_SBATCH = 127

def template_text(kind: str) -> str:
    """The text of the ``<kind>.sbatch.tmpl`` package resource."""
    return (resources.files("lmee_hpc.cli") / "templates" / f"{kind}.sbatch.tmpl").read_text(
        encoding="utf-8")


def url_without_password(url: str) -> str:
    """``url`` with its password removed (never written to a script or printed)."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        u = make_url(url)
    except ArgumentError:
        return re.sub(r"(://[^:/@]*):[^@]*@", r"\1@", url)
    if u.password is None:
        return url
    return u._replace(password=None).render_as_string(hide_password=False)


def _dq(text: str) -> str:
    """Escape for a double-quoted shell word."""
    return re.sub(r'(["\\$`])', r"\\\1", text)


def script_values(*, kind: str, job_name: str, job_ids: list[str], db_url: str, results: Path,
                  workdir: Path, lmee: str, workers: int = 1, ranks_per_run: int = 1,
                  nodes: int = 1, ntasks_per_node: int | None = None, time_limit: str = "01:00:00",
                  partition: str | None = None, account: str | None = None,
                  lease: float = 120.0) -> dict[str, str]:
    """The placeholder values of a template (everything explicit, so scripts are reproducible)."""
    if kind not in ("array", "mpi"):
        raise ValueError(f"unknown template kind {kind!r}")
    ntpn = ntasks_per_node or ranks_per_run
    extra = [f"#SBATCH --partition={partition}" if partition else "",
             f"#SBATCH --account={account}" if account else ""]
    safe_name = re.sub(r"[^A-Za-z0-9_.-]+", "_", job_name) or "job"
    return {
        "job_name": safe_name,
        "job_args": " ".join(f"--job {shlex.quote(j)}" for j in job_ids),
        "workers": str(workers),
        "array_max": str(workers - 1),
        "ranks_per_run": str(ranks_per_run),
        "nodes": str(nodes),
        "ntasks_per_node": str(ntpn),
        "ntasks": str(nodes * ntpn),
        "time": time_limit,
        "extra_directives": "\n".join(x for x in extra if x),
        "log_dir": shlex.quote(str(results / "slurm" / safe_name)),
        "cache_dir": shlex.quote(str(results / "cache")),
        "db_url": _dq(url_without_password(db_url)),
        "results": shlex.quote(str(results)),
        "workdir": shlex.quote(str(workdir)),
        "lmee": shlex.quote(lmee),
        "lease": f"{lease:g}",
    }


def render(kind: str, values: dict[str, str]) -> str:
    """Fill the ``<kind>.sbatch.tmpl`` template (every placeholder must have a value)."""
    return Template(template_text(kind)).substitute(values)


def _lmee_executable() -> str:
    cand = Path(sys.executable).parent / "lmee"
    return str(cand) if cand.exists() else (shutil.which("lmee") or "lmee")


def _resolve(ref: str, db: str | None, results: str | None, dry_run: bool):
    """(job name, job ids, results root) for a spec file (submitted unless ``dry_run``) or a job
    name / id prefix already in the database."""
    from ..store import open_store
    from ..store.engine import default_results_root, resolve_url
    from ..store.models import Job
    from ..store.queue import resolve_jobs

    path = Path(ref)
    if path.is_file():
        from ..spec.job import load_job

        if dry_run:  # nothing written: the job id follows from the spec alone
            job, _ = load_job(path)
            job.expand()
            root = Path(results).resolve() if results else default_results_root(resolve_url(db))
            return job.name, [job.job_id()], root
        from .commands import _submit

        rep = _submit(path, db, results)
        ids, name = [rep.job_id], rep.name
        store = open_store(db, results, create=False)
        root = store.results_root
        store.dispose()
        return name, ids, root
    store = open_store(db, results, create=False)
    try:
        with store.read() as s:
            ids = resolve_jobs(s, [ref])
            names = sorted({s.get(Job, i).name for i in ids})
        return (names[0] if len(names) == 1 else ref), ids, store.results_root
    finally:
        store.dispose()


def _record(folder: Path, entry: dict[str, Any]) -> Path:
    f = folder / "slurm_jobs.json"
    data = json.loads(f.read_text(encoding="utf-8")) if f.exists() else []
    data.append(entry)
    tmp = f.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(f)
    return f


@slurm_app.command("submit")
@handle_errors
def submit(job_or_spec: Annotated[str, typer.Argument(
               metavar="JOB_OR_SPEC", help="a job spec file (submitted first) or a job name / id",
               show_default=False)],
           workers: Annotated[int, typer.Option("--workers", min=1,
                                                help="array tasks (array template)")] = 1,
           ranks_per_run: Annotated[int, typer.Option("--ranks-per-run", min=1,
                                                      help="MPI ranks per run")] = 1,
           nodes: Annotated[int | None, typer.Option(
               "--nodes", min=1, help="one MPI allocation of N nodes (MPI template)")] = None,
           ntasks_per_node: Annotated[int | None, typer.Option(
               "--ntasks-per-node", min=1, help="ranks per node (MPI template)")] = None,
           time_limit: Annotated[str, typer.Option("--time", help="Slurm time limit")]
           = "01:00:00",
           partition: Annotated[str | None, typer.Option("--partition")] = None,
           account: Annotated[str | None, typer.Option("--account")] = None,
           lease: Annotated[float, typer.Option("--lease", min=0.5, help="worker lease, s")]
           = 120.0,
           dry_run: Annotated[bool, typer.Option(
               "--dry-run", help="print the script; do not call sbatch or change the database")]
           = False,
           db: DbOpt = None, results: ResultsOpt = None) -> None:
    """Write an sbatch script of lmee workers for a job and submit it with sbatch.

    A job array of --workers single-node workers, or (with --nodes/--ntasks-per-node) one MPI
    allocation whose ranks form groups of --ranks-per-run. The Slurm job id is recorded in
    <results>/slurm/<job>/slurm_jobs.json. Exit code 127 when sbatch is not on PATH.
    """
    from ..store.engine import mask_url, resolve_url

    kind = "mpi" if (nodes or ntasks_per_node) else "array"
    if kind == "mpi":
        total = (nodes or 1) * (ntasks_per_node or ranks_per_run)
        if total % ranks_per_run:
            fail(f"--ranks-per-run {ranks_per_run} does not divide the {total} ranks "
                 f"(--nodes × --ntasks-per-node)", EXIT_USAGE)
        if workers != 1:
            fail("--workers is for the job-array template; with --nodes/--ntasks-per-node the "
                 "number of rank groups is nodes × ntasks-per-node / ranks-per-run", EXIT_USAGE)
    url = resolve_url(db)
    if url.startswith("sqlite"):
        typer.echo("lmee: " + SQLITE_WARNING.format(url=mask_url(url)), err=True)
    sbatch = None if dry_run else shutil.which("sbatch")
    if not dry_run and sbatch is None:
        fail("sbatch is not on PATH: run this on a Slurm login node, or use --dry-run to see "
             "the script", EXIT_NO_SBATCH)
    name, job_ids, root = _resolve(job_or_spec, db, results, dry_run)
    values = script_values(kind=kind, job_name=name, job_ids=job_ids, db_url=url, results=root,
                           workdir=Path.cwd(), lmee=_lmee_executable(), workers=workers,
                           ranks_per_run=ranks_per_run, nodes=nodes or 1,
                           ntasks_per_node=ntasks_per_node, time_limit=time_limit,
                           partition=partition, account=account, lease=lease)
    text = render(kind, values)
    if dry_run:
        sys.stdout.write(text)
        typer.echo("dry run: sbatch not called", err=True)
        return
    folder = root / "slurm" / values["job_name"]
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / f"{time.strftime('%Y%m%d-%H%M%S')}-{kind}.sbatch"
    script.write_text(text, encoding="utf-8")
    env = dict(os.environ, LMEE_DB=url)  # the full URL reaches the job only via its environment
    proc = subprocess.run([sbatch, "--parsable", str(script)], capture_output=True, text=True,
                          env=env, cwd=Path.cwd())
    if proc.returncode != 0:
        fail(f"sbatch failed (exit {proc.returncode}): "
             + (mask_url_text(proc.stderr.strip(), url) or "no message"), EXIT_FAILED)
    out = proc.stdout.strip().splitlines()
    first = out[-1].strip() if out else ""
    slurm_id, _, cluster = first.partition(";")
    if not slurm_id:
        fail(f"sbatch printed no job id (script kept at {script})", EXIT_FAILED)
    rec = _record(folder, {"slurm_job_id": slurm_id, "cluster": cluster or None, "kind": kind,
                           "job_name": name, "job_ids": job_ids, "script": str(script),
                           "submitted_at": time.time(), "workers": workers,
                           "ranks_per_run": ranks_per_run, "nodes": nodes,
                           "ntasks_per_node": ntasks_per_node})
    what = f"array of {workers} workers" if kind == "array" else \
        f"MPI allocation of {values['ntasks']} ranks in groups of {ranks_per_run}"
    typer.echo(f"submitted Slurm job {slurm_id} ({what}) for lmee job {name}; "
               f"script {script}; recorded in {rec}")


def mask_url_text(text: str, url: str) -> str:
    from ..store.engine import mask_text

    return mask_text(text, url)


# --------------------------------------------------------------------------------------------
# The Slurm part of ``lmee status``

def submissions(results_root: Path, job_ids: list[str]) -> list[dict[str, Any]]:
    """The ``<results>/slurm/*/slurm_jobs.json`` records of ``lmee slurm submit`` for any of
    ``job_ids``, oldest first (unreadable files are skipped)."""
    wanted = set(job_ids)
    out = []
    for f in sorted((results_root / "slurm").glob("*/slurm_jobs.json")):
        try:
            entries = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        out += [e for e in entries if isinstance(e, dict) and wanted & set(e.get("job_ids", []))]
    return sorted(out, key=lambda e: e.get("submitted_at") or 0)


def status_rows(results_root: Path, job_ids: list[str]) -> list[dict[str, Any]]:
    """One row per recorded Slurm job of these lmee jobs: its id, lmee job, kind, submission
    time and Slurm state (from squeue/sacct when present, else ``-``), with its array tasks."""
    from ..slurm import job_states, summary

    recs = submissions(results_root, job_ids)
    states = job_states(r["slurm_job_id"] for r in recs if r.get("slurm_job_id")) if recs else {}
    rows = []
    for r in recs:
        jobs = states.get(str(r.get("slurm_job_id")), [])
        at = r.get("submitted_at")
        rows.append({"slurm_job": r.get("slurm_job_id"), "job": r.get("job_name"),
                     "kind": r.get("kind"), "workers": r.get("workers"),
                     "submitted": time.strftime("%Y-%m-%d %H:%M", time.localtime(at)) if at
                     else None, "state": summary(jobs),
                     "tasks": [{"id": j.label, "raw_id": j.raw_id, "state": j.state}
                               for j in sorted(jobs, key=lambda j: j.label)],
                     "script": r.get("script")})
    return rows
