"""``lmee report accuracy``: the convergence studies of the store as tables and a plot.

The estimators live in :mod:`lmee_hpc.errorest.extrapolation` (NumPy only), below the pipeline
that also uses them; this module reads the store and imports matplotlib (Agg) inside the
function. Nothing here imports MPI, PETSc or DOLFINx.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

from ..errorest.extrapolation import Richardson, _refuse, richardson  # noqa: F401


# --------------------------------------------------------------------------------------------
# The report

#: Quantities extrapolated per family/parameter point: (row key, column label).
QUANTITIES = (("omega0", "Omega0"), ("dR_at_lambda_max", "dR/Omega0@lmax"),
              ("gauge_factor", "G"))


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _text_table(header: list[str], rows: list[list[Any]]) -> str:
    cells = [header] + [[_fmt(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def study_points(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Group DONE rows with a ``level`` parameter into studies (job, family, other params)."""
    import json

    groups: dict[str, dict[str, Any]] = {}
    for r in rows:
        params = r.get("params") or {}
        if r.get("state") != "DONE" or "level" not in params:
            continue
        point = {k: v for k, v in params.items() if k not in ("level", "mesh.h")}
        key = json.dumps([r["job_id"], r["family"], point], sort_keys=True, default=str)
        g = groups.setdefault(key, {"job": r["job"], "job_id": r["job_id"],
                                    "family": r["family"], "params": point, "levels": []})
        g["levels"].append(r)
    for g in groups.values():
        g["levels"].sort(key=lambda r: r["params"]["level"])
    return list(groups.values())


def _planned_levels(store, job_ids: set[str]) -> dict[str, int]:
    """``convergence.levels`` of each job's spec (the study's planned size)."""
    from sqlalchemy import select

    from ..store.models import Job

    out = {}
    with store.read() as s:
        for jid, spec in s.execute(select(Job.job_id, Job.spec).where(Job.job_id.in_(job_ids))):
            conv = (spec or {}).get("convergence") if isinstance(spec, dict) else None
            if isinstance(conv, dict) and isinstance(conv.get("levels"), int):
                out[jid] = conv["levels"]
    return out


def _num(v: Any) -> float | None:
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return float(v)
    return None


def accuracy_report(store, jobs: Iterable[str], out_dir: str | Path,
                    families: Iterable[str] = (), formal_order: float = 2.0
                    ) -> tuple[list[Path], str]:
    """Write ``accuracy.csv``, ``accuracy.txt`` and ``accuracy.png`` for the convergence studies.

    One study per job, family and parameter point (runs carrying a ``level`` parameter, i.e.
    jobs with ``convergence``). Ω0, ΔΩ/Ω0 at λ_max and G are each extrapolated by
    :func:`richardson` over the mesh h of the runs (``mesh.h``, in R); the estimator's reason is
    written instead of numbers when it refuses. A two-level estimate (assumed ``formal_order``)
    is made only for a study planned with two levels, never for an unfinished one. The plot shows the estimated error of Ω0
    (relative, |Ω0,i − Ω0,∞|/|Ω0,∞|) against wall time, log–log, one line per family.

    Returns:
        (files written, the text table); no files when there is no finished study.
    """
    from ..store.query import query_rows
    from ._plot import pyplot, save, write_csv

    out = Path(out_dir)
    rows = query_rows(store, jobs=list(jobs), families=list(families), states=["DONE"])
    studies = study_points(rows)
    if not studies:
        return [], ""
    planned = _planned_levels(store, {st["job_id"] for st in studies})
    out.mkdir(parents=True, exist_ok=True)
    header = ["job", "family", "params", "level", "h", "dofs", "wall_time_s"]
    for _, lab in QUANTITIES:
        header += [lab, f"{lab}_order", f"{lab}_richardson", f"{lab}_error", f"{lab}_note"]
    csv_rows, text_blocks, curves = [], [], []
    for st in studies:
        lv = st["levels"]
        hs = [float(r["params"].get("mesh.h", r.get("h") or math.nan)) for r in lv]
        n_planned = planned.get(st["job_id"])
        missing = n_planned is not None and len(lv) < n_planned
        est = {}
        for key, _ in QUANTITIES:
            vals = [_num(r.get(key)) for r in lv]
            if any(v is None for v in vals):
                est[key] = _refuse(f"{key} missing on some level", hs,
                                   [math.nan if v is None else v for v in vals],
                                   "missing-value")
            elif missing and len(lv) < 3:
                est[key] = _refuse(f"incomplete study: {len(lv)} of {n_planned} levels DONE",
                                   hs, vals, "incomplete")
            else:  # the two-level estimate only for a study planned with two levels
                est[key] = richardson(hs, vals,
                                      formal_order=formal_order if n_planned == 2 else None)
                if missing and est[key].ok:
                    est[key].method += f" ({len(lv)} of {n_planned} levels DONE)"
        params = " ".join(f"{k}={v}" for k, v in st["params"].items())
        trows = []
        for i, r in enumerate(lv):
            row = [st["job"], st["family"], params, r["params"]["level"], hs[i], r.get("dofs"),
                   _num(r.get("wall_time_s"))]
            trow = [r["params"]["level"], hs[i], r.get("dofs"), _num(r.get("wall_time_s"))]
            for key, _ in QUANTITIES:
                e = est[key]
                row += [_num(r.get(key)), e.order, e.limit, e.errors[i] if e.ok else None,
                        "" if e.ok else e.reason]
                trow += [_num(r.get(key)), e.errors[i] if e.ok else None]
            csv_rows.append(row)
            trows.append(trow)
        theader = ["level", "h/R", "dofs", "wall_s"]
        for _, lab in QUANTITIES:
            theader += [lab, "err"]
        block = [f"{st['job']} · {st['family']}" + (f" · {params}" if params else "")]
        block.append(_text_table(theader, trows))
        for key, lab in QUANTITIES:
            e = est[key]
            if e.ok:
                block.append(f"  {lab}: {e.method}, order p = {e.order:.3g}, "
                             f"extrapolated {e.limit:.8g}")
            else:
                block.append(f"  {lab}: no estimate: {e.reason}")
        text_blocks.append("\n".join(block))
        e0 = est["omega0"]
        if e0.ok and e0.limit:
            pts = [(w, err / abs(e0.limit), r["params"]["level"]) for r, w, err in
                   zip(lv, (_num(r.get("wall_time_s")) for r in lv), e0.errors)
                   if w is not None and w > 0 and err and err > 0]
            if pts:
                curves.append((st["family"] + (f" ({params})" if params else ""), pts))
    text = "\n\n".join(text_blocks) + "\n"
    files = [write_csv(out / "accuracy.csv", header, csv_rows)]
    (out / "accuracy.txt").write_text(text, encoding="utf-8")
    files.append(out / "accuracy.txt")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    for lab, pts in curves:  # in level order (wall time need not grow: start-up cost)
        (line,) = ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", label=lab)
        for x, y, level in pts:
            ax.annotate(f"L{level}", (x, y), textcoords="offset points", xytext=(4, 4),
                        fontsize=6, color=line.get_color())
    if not curves:
        ax.text(0.5, 0.5, "no Richardson estimate of Ω0\n(see accuracy.txt)",
                ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("wall time, s")
    ax.set_ylabel("estimated relative error of Ω0")
    ax.grid(alpha=0.3, which="both")
    if curves:
        ax.legend(fontsize=7)
    files.append(save(fig, out / "accuracy.png"))
    return files, text
