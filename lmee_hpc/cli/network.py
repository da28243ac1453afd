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
    """One stored law as JSON (axes, values, errors by λ, provenance) with its stored
    validations against the finite elements (lmee network validate); LAW_ID ``affine`` shows
    the affine law's."""
    from ..network.model import resolve_law
    from ..network.store import load_law
    from ..network.validate import list_validations
    from ..store import open_store
    from ..store.queue import NotFound

    store = open_store(db, create=False)
    try:
        law = resolve_law("affine") if law_id == "affine" else load_law(law_id, store=store)
        validations = list_validations(store, law_id)
    finally:
        store.dispose()
    if law is None:
        raise NotFound(f"no stored link law {law_id!r} (see lmee network laws)")
    print_json({"law_id": law.law_id, **law.to_dict(), "validations": validations})


@network_app.command("validate")
@handle_errors
def validate(job: Annotated[list[str], typer.Option(
                 "--job", "-j", help="job whose finished finite-element runs are the reference "
                                     "(name or id); repeatable")],
             law: Annotated[str, typer.Option(help="the law: affine or a stored law id")],
             dry_run: Annotated[bool, typer.Option("--dry-run", help="compare and report, store "
                                                                     "nothing")] = False,
             fmt: FormatOpt = "table", db: DbOpt = None) -> None:
    """Run the network model with LAW on the scenes of the finished finite-element runs of the
    jobs, compare run by run (ΔΩ/Ω0 at λ = 1.1…1.5, Ω0, G), print the differences per family
    and store them: network runs with LAW then take their error estimate from them."""
    from ..network.model import resolve_law
    from ..network.validate import LAMS, compare, save_validation, summarise
    from ..store import open_store

    store = open_store(db, create=False)
    try:
        law_id = resolve_law(law, store).law_id
        rows = compare(store, job, law_id)
        if not rows:
            raise typer.BadParameter("no finished finite-element run of a percolating scene in "
                                     f"{', '.join(job)}", param_hint="--job")
        summary = summarise(rows)
        ids = {} if dry_run else {fam: save_validation(store, law_id, fam, st)
                                 for fam, st in summary.items()}
    finally:
        store.dispose()
    out = []
    for fam, st in summary.items():
        d = {"family": fam, "law": law_id, "runs": len(st["runs"]),
             "droplets": "–".join(str(v) for v in st["droplets"]),
             "validation_id": ids.get(fam, "(not stored)")}
        for lam in LAMS:
            m = st["dR"].get(f"{lam:g}")
            if m:
                d[f"dR({lam:g}) bias/rms/worst"] = (f"{m['bias']:+.3f}/{m['rms']:.3f}/"
                                                    f"{m['worst']:.3f}")
        for key, label, f in (("omega0_rel", "Ω0 rel. bias/rms/worst", "{:+.1%}/{:.1%}/{:.1%}"),
                              ("G", "G bias/rms/worst", "{:+.3f}/{:.3f}/{:.3f}")):
            m = st[key]
            if m["n"]:
                d[label] = f.format(m["bias"], m["rms"], m["worst"])
        out.append(d)
    head = ["family", "law", "runs", "droplets", "validation_id"]
    cols = head + [c for c in [f"dR({lam:g}) bias/rms/worst" for lam in LAMS]
                   + ["Ω0 rel. bias/rms/worst", "G bias/rms/worst"]
                   if any(c in d for d in out)]
    if fmt == "json":
        print_json({"summary": summary, "validation_ids": ids, "runs": rows})
    else:
        emit(out, cols, fmt, cols)
