"""``lmee export``: the ParaView files of a stored run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import EXIT_NOT_FOUND, DbOpt, ResultsOpt, app, fail, handle_errors


@app.command()
@handle_errors
def export(run_id: Annotated[str, typer.Argument(
               help="run id (≥ 6-character prefix)", show_default=False)],
           out: Annotated[Path | None, typer.Option(
               "--out", "-o", help="folder for the files (default: beside the run's HDF5 file)",
               show_default=False)] = None,
           db: DbOpt = None, results: ResultsOpt = None) -> None:
    """Write the XDMF files (ParaView, VisIt, meshio) of a stored run's fields.

    The fields are those a run stored with outputs.fields: true, on the
    liquid metal and the elastomer at λ = 1 and every reported step.
    Beside the run's HDF5 file the XDMF files reference it; with --out they
    come with <run_id>.fields.h5, a copy of the arrays. Nothing is solved
    again: a run without stored fields is refused (exit 4).
    """
    from sqlalchemy import select

    from ..store import open_store
    from ..store.models import Result, Run
    from ..store.queue import resolve_runs
    from ..store.xdmf import FieldsMissing, export_fields

    store = open_store(db, results, create=False)
    try:
        with store.read() as s:
            rid = resolve_runs(s, [run_id])[0]
            state = s.scalar(select(Run.state).where(Run.run_id == rid))
            h5 = s.scalar(select(Result.arrays_path).where(Result.run_id == rid))
    finally:
        store.dispose()
    if state != "DONE" or not h5:
        fail(f"run {rid[:12]} is {state}: only a DONE run has stored fields", EXIT_NOT_FOUND)
    h5 = Path(h5)
    if not h5.exists():
        fail(f"run {rid[:12]}: its HDF5 file {h5} is missing (moved, or on another machine? "
             "give --results)", EXIT_NOT_FOUND)
    try:
        files = export_fields(h5, out if out is not None else h5.parent, rid)
    except FieldsMissing as exc:
        fail(f"run {rid[:12]}: {exc}. lmee export does not solve again: submit the scene with "
             "outputs: {fields: true} (a new run, with its own id) and export that one",
             EXIT_NOT_FOUND)
    for f in files:
        typer.echo(f"wrote {f}")
