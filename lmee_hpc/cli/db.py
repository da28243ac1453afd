"""``lmee db``: the database's schema revision; ``upgrade`` migrates it in place."""

from __future__ import annotations

from typing import Annotated

import typer

from .app import EXIT_DB, DbOpt, FormatOpt, app, emit, fail, handle_errors, print_json

db_app = typer.Typer(help="The database's schema: which revision it is at, and upgrading it in "
                          "place (runs, ids and results are kept).", no_args_is_help=True)
app.add_typer(db_app, name="db")


@db_app.command()
@handle_errors
def upgrade(db: DbOpt = None,
            backup: Annotated[bool, typer.Option(
                "--backup/--no-backup",
                help="SQLite: copy the file to <file>.before-<revision>.bak first")] = True
            ) -> None:
    """Upgrade the database to this lmee_hpc's schema revision (an empty one is created).

    Stop the workers first: they refuse a database of another revision. Safe to run twice at
    once (the second waits, then finds nothing to do).
    """
    from .. import RESULT_FORMAT_VERSION
    from ..store import migrate

    rep = migrate.upgrade(db, backup=backup)
    if rep.before is None:
        typer.echo(f"{rep.url}: created at revision {rep.after}")
    elif not rep.applied:
        typer.echo(f"{rep.url}: already at revision {rep.after}, nothing to do")
    else:
        if rep.backup is not None:
            typer.echo(f"copy of the database before the upgrade: {rep.backup}")
        typer.echo(f"{rep.url}: upgraded from revision {rep.before} to {rep.after} "
                   f"(applied {', '.join(rep.applied)})")
    for fmt, n in sorted(rep.pending_other_format.items()):
        typer.echo(f"note: {n} queued or running run(s) have result format {fmt}; this lmee_hpc "
                   f"makes format {RESULT_FORMAT_VERSION} and its workers do not run them (lmee "
                   f"cancel them, or submit their jobs again)", err=True)


@db_app.command()
@handle_errors
def current(db: DbOpt = None,
            check: Annotated[bool, typer.Option(
                "--check", help=f"exit {EXIT_DB} unless the database is at this lmee_hpc's "
                                "revision")] = False,
            format: FormatOpt = "table") -> None:
    """Which schema revision the database is at, against this lmee_hpc's."""
    from ..store import migrate
    from ..store.engine import mask_url, resolve_url

    url = resolve_url(db)
    st = migrate.current(url)
    says = {"current": "up to date",
            "empty": "empty (created at the first submit)",
            "older": "older: run `lmee db upgrade`",
            "newer": "newer than this lmee_hpc: upgrade lmee_hpc",
            "too_old": "too old to upgrade",
            "foreign": "not an lmee database"}[st.status]
    row = {"database": mask_url(url), "revision": st.revision, "head": migrate.head(),
           "status": st.status, "note": says}
    if format == "json":
        print_json(row)
    else:
        emit([row], None, format, list(row))
    if check and st.status != "current":
        fail(migrate.refusal(url, st), EXIT_DB)


@db_app.command()
def history(format: FormatOpt = "table") -> None:
    """The schema revisions this lmee_hpc knows, oldest first."""
    from ..store import migrate

    rows = [{"revision": r, "description": d} for r, d in migrate.history()]
    emit(rows, None, format, ["revision", "description"])
