"""The Typer application, shared options, exit codes and output helpers."""

from __future__ import annotations

import csv
import functools
import json
import math
import sys
from typing import Annotated, Any, Callable, Iterable

import typer

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_DB, EXIT_NOT_FOUND, EXIT_TERMINATED = 0, 1, 2, 3, 4, 143

app = typer.Typer(
    name="lmee", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    help="Batch service for finite-element runs of liquid-metal-embedded elastomers.\n\n"
         "Exit codes: 0 ok, 1 runs failed, 2 usage or invalid spec, 3 database error, "
         "4 job/run not found, 143 stopped by SIGTERM.")

DbOpt = Annotated[str | None, typer.Option(
    "--db", envvar="LMEE_DB", show_default=False,
    help="database URL (default sqlite:///lmee.db; PostgreSQL: postgresql+psycopg://user@host/db)")]
ResultsOpt = Annotated[str | None, typer.Option(
    "--results", envvar="LMEE_RESULTS", show_default=False,
    help="folder of HDF5 files and run logs (default: results/ beside the SQLite file)")]
JobOpt = Annotated[list[str] | None, typer.Option(
    "--job", "-j", help="job name or id (prefix); repeatable")]
FormatOpt = Annotated[str, typer.Option("--format", "-f", help="table, csv or json")]


def fail(message: str, code: int) -> None:
    """Print ``message`` to stderr and exit with ``code``."""
    typer.echo(f"lmee: {message}", err=True)
    raise typer.Exit(code)


def handle_errors(fn: Callable) -> Callable:
    """Map the package's exceptions to messages and exit codes (passwords masked)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from sqlalchemy.exc import SQLAlchemyError

        from ..errors import SpecInvalid
        from ..store.engine import StoreError, mask_text, resolve_url
        from ..store.queue import NotFound
        from ..store.where import WhereError

        try:
            return fn(*args, **kwargs)
        except SpecInvalid as exc:
            fail(f"invalid spec:\n{exc.message}", EXIT_USAGE)
        except WhereError as exc:
            fail(str(exc), EXIT_USAGE)
        except NotFound as exc:
            fail(str(exc.args[0]), EXIT_NOT_FOUND)
        except StoreError as exc:
            fail(str(exc), EXIT_DB)
        except SQLAlchemyError as exc:
            url = resolve_url(kwargs.get("db"))
            fail("database error: " + mask_text(str(exc), url).splitlines()[0], EXIT_DB)

    return wrapper


def fmt_value(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return f"{v:.6g}"
    if isinstance(v, dict):
        return " ".join(f"{k}={fmt_value(x)}" for k, x in v.items())
    return str(v)


def print_table(rows: list[dict[str, Any]], columns: list[str], short_ids: bool = True) -> None:
    """Plain fixed-width table on stdout (readable in logs and pipes)."""
    cells = [[(fmt_value(r.get(c))[:12] if short_ids and c in ("run_id", "job_id")
               else fmt_value(r.get(c))) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    out = sys.stdout
    out.write("  ".join(c.ljust(w) for c, w in zip(columns, widths)).rstrip() + "\n")
    for row in cells:
        out.write("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip() + "\n")


def print_csv(rows: list[dict[str, Any]], columns: list[str]) -> None:
    w = csv.writer(sys.stdout, lineterminator="\n")
    w.writerow(columns)
    dumps = json.dumps
    w.writerows([dumps(v, sort_keys=True) if isinstance(v, (dict, list))
                 else ("" if v is None else v) for v in (r.get(c) for c in columns)]
                for r in rows)


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=1, default=str) + "\n")


def pick(rows: Iterable[dict[str, Any]], columns: list[str]) -> list[dict[str, Any]]:
    """Restrict rows to ``columns``; a name that is not a row key is looked up in ``params``."""
    out = []
    for r in rows:
        d = {}
        for c in columns:
            if c in r:
                d[c] = r[c]
            else:
                p = r.get("params")
                d[c] = p.get(c) if isinstance(p, dict) else None
        out.append(d)
    return out


def emit(rows: list[dict[str, Any]], columns: list[str] | None, fmt: str,
         default_table: list[str]) -> None:
    """Write rows as table, csv or json."""
    if fmt not in ("table", "csv", "json"):
        fail(f"--format {fmt!r}: choose table, csv or json", EXIT_USAGE)
    if fmt == "json":
        print_json(pick(rows, columns) if columns else rows)
        return
    cols = columns or (default_table if fmt == "table" else
                       (list(rows[0].keys()) if rows else default_table))
    (print_table if fmt == "table" else print_csv)(pick(rows, cols), cols)


def split_columns(text: str | None) -> list[str] | None:
    if not text:
        return None
    cols = [c.strip() for c in text.split(",") if c.strip()]
    return cols or None
