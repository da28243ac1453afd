"""``lmee report accuracy``: the convergence studies of the store as tables and a plot.

The estimators live in :mod:`lmee_hpc.errorest.extrapolation` (NumPy only), below the pipeline
that also uses them; this module reads the store and imports matplotlib (Agg) inside the
function. Nothing here imports MPI, PETSc or DOLFINx.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

from .. import errorest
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
        point = {k: v for k, v in params.items() if k not in ("level", "mesh.h", "mesh.refine")}
        key = json.dumps([r["job_id"], r["family"], point], sort_keys=True, default=str)
        g = groups.setdefault(key, {"job": r["job"], "job_id": r["job_id"],
                                    "family": r["family"], "params": point, "levels": []})
        g["levels"].append(r)
    for g in groups.values():
        g["levels"].sort(key=lambda r: r["params"]["level"])
    return list(groups.values())


def _planned_levels(store, job_ids: set[str]) -> dict[str, tuple[int, bool]]:
    """``convergence.levels`` and ``nested`` of each job's spec (the study's planned size)."""
    from sqlalchemy import select

    from ..store.models import Job

    out = {}
    with store.read() as s:
        for jid, spec in s.execute(select(Job.job_id, Job.spec).where(Job.job_id.in_(job_ids))):
            conv = (spec or {}).get("convergence") if isinstance(spec, dict) else None
            if isinstance(conv, dict) and isinstance(conv.get("levels"), int):
                out[jid] = (conv["levels"], bool(conv.get("nested", False)))
    return out


def _num(v: Any) -> float | None:
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return float(v)
    return None


def _level_h(r: dict[str, Any]) -> float:
    """A level's mesh size in R: ``mesh.h`` of a remeshed study, the result's h (mesh.h /
    2^refine) of a nested one."""
    v = (r.get("params") or {}).get("mesh.h", r.get("h"))
    return float(v) if isinstance(v, (int, float)) else math.nan


def warm_seconds(r: dict[str, Any], cost: str = "wall") -> float | None:
    """Seconds of a run without its start-up cost (form compilation or loading, ``t_forms``):
    what a run costs once the form cache is warm. ``cost``: "wall" (``wall_time_s``) or "cpu"
    (``cpu_time_s``, summed over ranks: unaffected by other jobs on a shared machine)."""
    w = _num(r.get("cpu_time_s" if cost == "cpu" else "wall_time_s"))
    if w is None:
        return None
    return max(w - (_num(r.get("t_forms")) or 0.0), 0.0)


def study_estimates(st: dict[str, Any], n_planned: int | None, nested: bool = False
                    ) -> dict[str, tuple[Richardson, str]]:
    """The estimate of each quantity of :data:`QUANTITIES` over a study's levels, with its
    ``error_method`` label (:func:`lmee_hpc.errorest.estimate`: two levels → two-level,
    three → Richardson, four or more → least squares)."""
    lv = st["levels"]
    hs = [_level_h(r) for r in lv]
    missing = n_planned is not None and len(lv) < n_planned
    out = {}
    for key, _ in QUANTITIES:
        vals = [_num(r.get(key)) for r in lv]
        if missing and len(lv) < 3:
            e = _refuse(f"incomplete study: {len(lv)} of {n_planned} levels DONE", hs,
                        [math.nan if v is None else v for v in vals], "incomplete")
            out[key] = (e, errorest.method_label(errorest.study_method(n_planned,
                                                                            nested=nested), e))
            continue
        e, label = errorest.estimate(hs, vals, n_planned if not missing else len(lv), nested)
        if e.code == "missing-value":
            e.reason = f"{key} missing on some level"
        if missing and e.ok:
            label += f" ({len(lv)} of {n_planned} levels DONE)"
        out[key] = (e, label)
    return out


def accuracy_report(store, jobs: Iterable[str], out_dir: str | Path,
                    families: Iterable[str] = (), formal_order: float = 2.0,
                    cost: str = "wall") -> tuple[list[Path], str]:
    """Write ``accuracy.csv``, ``accuracy.txt`` and ``accuracy.png`` for the convergence studies.

    One study per job, family and parameter point (runs carrying a ``level`` parameter, i.e.
    jobs with ``convergence``). Ω0, ΔΩ/Ω0 at λ_max and G are each estimated over the levels'
    mesh sizes (``mesh.h``, or mesh.h/2^refine for nested levels, in R) by
    :func:`lmee_hpc.errorest.estimate` — two levels: two-level with the assumed
    ``formal_order``; three: Richardson with the observed order; four or more: least squares
    with an uncertainty — and the estimator's reason is written instead of numbers when it
    refuses. Wall times are shown warm (``wall_s``: without the start-up cost of form
    compilation, shown apart as ``startup_s``; ``cpu_s`` is the CPU time). The plot shows the
    estimated error of G against the warm cost (``cost``: "wall" seconds, or "cpu" seconds
    summed over ranks, which other jobs on a shared machine do not stretch), log–log, one line
    per study (Ω0 where a study has no G).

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
    header = ["job", "family", "params", "nested", "level", "h", "dofs", "wall_time_s",
              "warm_wall_time_s", "startup_s", "cpu_time_s"]
    for _, lab in QUANTITIES:
        header += [lab, f"{lab}_method", f"{lab}_order", f"{lab}_extrapolated", f"{lab}_error",
                   f"{lab}_uncertainty", f"{lab}_note"]
    csv_rows, text_blocks, curves = [], [], []
    for st in studies:
        lv = st["levels"]
        hs = [_level_h(r) for r in lv]
        n_planned, nested = planned.get(st["job_id"], (None, False))
        if n_planned == 2 and formal_order != errorest.FORMAL_ORDER:
            est = {k: (richardson(hs, [_num(r.get(k)) for r in lv], formal_order=formal_order),
                       errorest.two_level_method(formal_order)) for k, _ in QUANTITIES}
            est = {k: (e, errorest.method_label(m, e)) for k, (e, m) in est.items()}
        else:
            est = study_estimates(st, n_planned, nested)
        params = " ".join(f"{k}={v}" for k, v in st["params"].items())
        trows = []
        for i, r in enumerate(lv):
            warm = warm_seconds(r)
            row = [st["job"], st["family"], params, nested, r["params"]["level"], hs[i],
                   r.get("dofs"), _num(r.get("wall_time_s")), warm, _num(r.get("t_forms")),
                   _num(r.get("cpu_time_s"))]
            trow = [r["params"]["level"], hs[i], r.get("dofs"), warm, _num(r.get("t_forms")),
                    _num(r.get("cpu_time_s"))]
            for key, _ in QUANTITIES:
                e, label = est[key]
                row += [_num(r.get(key)), label, e.order, e.limit, e.errors[i] if e.ok else None,
                        e.uncertainty, "" if e.ok else e.reason]
                trow += [_num(r.get(key)), e.errors[i] if e.ok else None]
            csv_rows.append(row)
            trows.append(trow)
        theader = ["level", "h/R", "dofs", "wall_s", "startup_s", "cpu_s"]
        for _, lab in QUANTITIES:
            theader += [lab, "err"]
        kind = "nested levels" if nested else "remeshed levels"
        block = [f"{st['job']} · {st['family']}" + (f" · {params}" if params else "")
                 + f" · {kind}"]
        block.append(_text_table(theader, trows))
        for key, lab in QUANTITIES:
            e, label = est[key]
            if e.ok:
                unc = f" ± {e.uncertainty:.2g} (standard error)" if e.uncertainty is not None \
                    else ""
                block.append(f"  {lab}: {label}, order p = {e.order:.3g}, extrapolated "
                             f"{e.limit:.8g}{unc}; error of the finest level "
                             f"{e.errors[-1]:.2g}")
            else:
                block.append(f"  {lab}: no estimate ({label}): {e.reason}")
        text_blocks.append("\n".join(block))
        key = "gauge_factor" if est["gauge_factor"][0].ok else "omega0"
        e = est[key][0]
        if e.ok and e.limit:
            scale = 1.0 if key == "gauge_factor" else abs(e.limit)
            pts = [(w, err / scale, r["params"]["level"]) for r, w, err in
                   zip(lv, (warm_seconds(r, cost) for r in lv), e.errors)
                   if w is not None and w > 0 and err and err > 0]
            if pts:
                what = "" if key == "gauge_factor" else " [Ω0, relative]"
                curves.append((st["family"] + (f" ({params})" if params else "") + what, pts))
    text = "\n\n".join(text_blocks) + "\n"
    files = [write_csv(out / "accuracy.csv", header, csv_rows)]
    (out / "accuracy.txt").write_text(text, encoding="utf-8")
    files.append(out / "accuracy.txt")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    for lab, pts in curves:  # in level order
        (line,) = ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", label=lab)
        for x, y, level in pts:
            ax.annotate(f"L{level}", (x, y), textcoords="offset points", xytext=(4, 4),
                        fontsize=6, color=line.get_color())
    if not curves:
        ax.text(0.5, 0.5, "no estimate of G or Ω0\n(see accuracy.txt)",
                ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("CPU time without start-up (warm form cache), s" if cost == "cpu"
                  else "wall time without start-up (warm form cache), s")
    ax.set_ylabel("estimated error of G")
    ax.grid(alpha=0.3, which="both")
    if curves:
        ax.legend(fontsize=7)
    files.append(save(fig, out / "accuracy.png"))
    return files, text
