"""``lmee network fit|laws|show``: link laws of the network model, fitted from stored runs."""

from __future__ import annotations

from typing import Annotated

import typer

from .app import DbOpt, FormatOpt, app, emit, handle_errors, print_json

network_app = typer.Typer(help="Link laws of the network model (solver.model: network).",
                          no_args_is_help=True)
app.add_typer(network_app, name="network")


def _hold_back(text: str | None) -> dict[str, list[float]] | None:
    if text is None:
        return None
    if text.strip() in ("", "none"):
        return {}
    out: dict[str, list[float]] = {}
    for part in text.split(";"):
        name, _, values = part.partition("=")
        if name.strip() not in ("k", "theta", "ratio", "rho") or not values:
            raise typer.BadParameter(f"{part!r}: give NAME=V1,V2 with NAME k, theta, ratio or rho")
        out[name.strip()] = [float(v) for v in values.split(",")]
    return out


@network_app.command("fit")
@handle_errors
def fit(job: Annotated[list[str], typer.Option(
            "--job", "-j", help="calibration job (name or id); repeatable (pair and contact "
                                "jobs)")],
        kind: Annotated[str, typer.Option(help="auto (the better on held-back runs), table "
                                               "or form")] = "auto",
        hold_back: Annotated[str | None, typer.Option(
            "--hold-back", help="runs kept out of the first fit, e.g. 'theta=15,45,75' "
                                "(default: interior θ at odd positions; 'none': no held-back "
                                "runs)")] = None,
        dry_run: Annotated[bool, typer.Option("--dry-run", help="fit and report, store "
                                                                "nothing")] = False,
        db: DbOpt = None) -> None:
    """Fit a link law from the finished pair/contact runs of a calibration job and store it
    (content-hashed id, provenance, fit errors); print the errors of both kinds by λ."""
    from ..network.fit import fit_law
    from ..network.store import save_law
    from ..store import open_store

    if kind not in ("auto", "table", "form"):
        raise typer.BadParameter("--kind: auto, table or form")
    store = open_store(db, create=False)
    try:
        rep = fit_law(store, job, kind=kind, hold_back=_hold_back(hold_back))
        for kd, c in rep.candidates.items():
            if "error" in c:
                typer.echo(f"{kd}: not fitted ({c['error']})")
                continue
            for part in ("held_back", "calibration"):
                e = c.get(part, {})
                if not e.get("n"):
                    continue
                by = ", ".join(f"λ={lam:g}: {r:.2%}/{m:.2%}" for lam, r, m in
                               zip(e["lam"], e["rms"], e["max"]))
                typer.echo(f"{kd:5s} {part:11s} n={e['n']:3d}  RMS {e['rms_all']:.2%}  max "
                           f"{e['max_all']:.2%}   (RMS/max by λ: {by})")
        typer.echo(f"chosen: {rep.law.kind} (held back: {rep.hold_back or 'none'})")
        if not dry_run:
            law_id = save_law(store, rep.law, rep.job_id)
            typer.echo(f"stored link law {law_id}  (use solver.link_law: {law_id})")
    finally:
        store.dispose()


@network_app.command("laws")
@handle_errors
def laws(fmt: FormatOpt = "table", db: DbOpt = None) -> None:
    """Stored link laws, newest first, with their calibration job and fit errors."""
    from ..network.store import list_laws
    from ..store import open_store

    store = open_store(db, create=False)
    try:
        rows = list_laws(store)
    finally:
        store.dispose()
    cols = ["law_id", "kind", "job_id", "code_version", "n_points", "fit_rms", "fit_max",
            "n_held_back", "held_back_rms", "held_back_max"]
    emit(rows, cols, fmt, cols)


@network_app.command("show")
@handle_errors
def show(law_id: str, db: DbOpt = None) -> None:
    """One stored law as JSON (axes, values, errors by λ, provenance)."""
    from ..network.store import load_law
    from ..store import open_store
    from ..store.queue import NotFound

    store = open_store(db, create=False)
    try:
        law = load_law(law_id, store=store)
    finally:
        store.dispose()
    if law is None:
        raise NotFound(f"no stored link law {law_id!r} (see lmee network laws)")
    print_json({"law_id": law.law_id, **law.to_dict()})
