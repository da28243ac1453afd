"""Richardson extrapolation of a mesh-convergence study, and ``lmee report accuracy``.

The estimator (:func:`richardson`) uses NumPy only; the report (:func:`accuracy_report`) reads the
store and imports matplotlib (Agg) inside the function. Nothing here imports MPI, PETSc or DOLFINx.

The maths
---------
A quantity f computed on a mesh of size h behaves, in the asymptotic range, as

    f(h) = f∞ + C h^p + o(h^p).

Take the three finest levels h1 < h2 < h3 (level 1 finest) with values f1, f2, f3. With a constant
ratio r = h2/h1 = h3/h2 the observed order is

    p = ln((f3 − f2)/(f2 − f1)) / ln r

(the differences of the coarser pair over those of the finer pair), the extrapolated value is

    f∞ = f1 + (f1 − f2)/(r^p − 1),

and the error estimate of level i is |f_i − f∞|. When the ratio is not constant (r21 = h2/h1,
r32 = h3/h2 differ), p solves the fixed-point equation of Celik et al. (2008, "Procedure for
estimation and reporting of uncertainty due to discretization in CFD applications"):

    p = |ln|e32/e21| + ln((r21^p − s)/(r32^p − s))| / ln r21,   s = sign(e32/e21),

with e21 = f2 − f1, e32 = f3 − f2; it is solved by iteration and f∞ = f1 + (f1 − f2)/(r21^p − 1).

With exactly two levels no order can be observed; :func:`richardson` then needs
``formal_order`` (the order the discretisation should reach, e.g. 2 for the resistance from P2
potentials on a P1 geometry once the geometry error dominates) and returns the two-level estimate
f∞ = f1 + (f1 − f2)/(r^p − 1) with that p, marked ``method="two_level"``. It trusts the order
blindly: use it only as a rough size of the error.

When the estimate is not trustworthy
------------------------------------
* The differences f1 − f2 and f2 − f3 change sign (oscillating, non-monotone convergence): the
  meshes are not in the asymptotic range and no order can be defined. The estimator refuses.
* The observed order is outside a plausible range (default 0.5 ≤ p ≤ 6): the levels are
  pre-asymptotic, or the differences are at round-off / solver-tolerance level, so the ratio of
  differences is noise. The estimator refuses.
* The differences are zero (to relative 1e-14): nothing to extrapolate; refused with that reason.
* Fewer than three levels and no formal order: refused.
* Even when accepted, the estimate assumes one dominant error term. Unstructured meshes refined
  by changing the target size h are not nested, so the "ratio" is only nominal and the estimate
  carries the mesh generator's noise; the error of the coarsest level in particular may be
  under- or over-estimated. Treat the numbers as an order of magnitude with one significant digit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

#: Observed orders outside this range are taken as "not in the asymptotic range".
P_MIN, P_MAX = 0.5, 6.0


@dataclass
class Richardson:
    """Outcome of :func:`richardson`.

    Attributes:
        ok: True when an extrapolation was made.
        reason: why not (``ok`` False), else "".
        code: the reason as a short tag (``non-monotone``, ``order-out-of-range``,
            ``no-difference``, ``too-few-levels``, ``bad-mesh-sizes``, ``non-finite``, or the
            caller's own), else "".
        method: "richardson" (three or more levels), "two_level" (assumed order), or None.
        order: observed (or assumed) order p.
        limit: extrapolated value f∞.
        errors: |f_i − f∞| per level, in the order the levels were given.
        h: the mesh sizes, in the order given.
        values: the values, in the order given.
    """

    ok: bool
    reason: str = ""
    code: str = ""
    method: str | None = None
    order: float | None = None
    limit: float | None = None
    errors: list[float | None] = field(default_factory=list)
    h: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)


def _refuse(reason: str, h, f, code: str = "refused") -> Richardson:
    return Richardson(ok=False, reason=reason, code=code, errors=[None] * len(f), h=list(h),
                      values=list(f))


def _solve_order(e21: float, e32: float, r21: float, r32: float) -> float:
    """Observed order for a non-constant ratio (fixed-point iteration of Celik et al. 2008)."""
    q = e32 / e21
    s = 1.0 if q > 0 else -1.0
    p = abs(math.log(abs(q))) / math.log(r21)
    for _ in range(200):
        num, den = r21 ** p - s, r32 ** p - s
        if num <= 0 or den <= 0:
            break
        p_new = abs(math.log(abs(q)) + math.log(num / den)) / math.log(r21)
        if abs(p_new - p) < 1e-14 * max(1.0, p):
            return p_new
        p = p_new
    return p


def richardson(h: Sequence[float], values: Sequence[float], formal_order: float | None = None,
               p_range: tuple[float, float] = (P_MIN, P_MAX), rtol_same: float = 1e-14
               ) -> Richardson:
    """Observed order, extrapolated value and per-level error of a mesh-convergence sequence.

    Args:
        h: mesh sizes of the levels (any order; the three finest are used for p and f∞).
        values: the quantity on each level, same order as ``h``.
        formal_order: order assumed for a two-level estimate (only used with two levels).
        p_range: plausible observed orders; outside it the estimator refuses.
        rtol_same: differences below this (relative to |f1|) count as zero.

    Returns:
        A :class:`Richardson`; when ``ok`` is False, ``reason`` says why and there are no numbers.
    """
    h_arr = np.asarray(h, dtype=float)
    f_arr = np.asarray(values, dtype=float)
    if h_arr.shape != f_arr.shape or h_arr.ndim != 1:
        raise ValueError("h and values must be 1-D sequences of the same length")
    n = len(h_arr)
    if n and not (np.all(np.isfinite(h_arr)) and np.all(np.isfinite(f_arr))):
        return _refuse("non-finite mesh size or value", h, values, "non-finite")
    if np.any(h_arr <= 0):
        return _refuse("mesh sizes must be positive", h, values, "bad-mesh-sizes")
    if len(set(h_arr.tolist())) != n:
        return _refuse("two levels have the same mesh size", h, values, "bad-mesh-sizes")
    order = np.argsort(h_arr)  # finest first
    hs, fs = h_arr[order], f_arr[order]
    if n < 2 or (n == 2 and formal_order is None):
        return _refuse(f"{n} level(s): need 3 for an observed order (or 2 with an assumed "
                       f"formal order)", h, values, "too-few-levels")
    scale = max(abs(fs[0]), np.finfo(float).tiny)
    f1, f2 = float(fs[0]), float(fs[1])
    r21 = float(hs[1] / hs[0])
    if n == 2:
        p = float(formal_order)
        method = "two_level"
        if abs(f1 - f2) <= rtol_same * scale:
            return _refuse("the two levels give the same value: nothing to extrapolate",
                           h, values, "no-difference")
    else:
        f3 = float(fs[2])
        r32 = float(hs[2] / hs[1])
        e21, e32 = f2 - f1, f3 - f2
        if abs(e21) <= rtol_same * scale or abs(e32) <= rtol_same * scale:
            return _refuse("differences between levels at round-off level: nothing to "
                           "extrapolate", h, values, "no-difference")
        if (e21 > 0) != (e32 > 0):
            return _refuse("non-monotone: the differences between levels change sign (no "
                           "asymptotic range)", h, values, "non-monotone")
        if math.isclose(r21, r32, rel_tol=1e-9):
            p = math.log(e32 / e21) / math.log(r21)
        else:
            p = _solve_order(e21, e32, r21, r32)
        method = "richardson"
        lo, hi = p_range
        if not (lo <= p <= hi) or not math.isfinite(p):
            return _refuse(f"observed order p = {p:.3g} outside the plausible range "
                           f"[{lo:g}, {hi:g}] (not in the asymptotic range)", h, values,
                           "order-out-of-range")
    limit = f1 + (f1 - f2) / (r21 ** p - 1.0)
    errors = [float(abs(v - limit)) for v in f_arr]
    return Richardson(ok=True, method=method, order=float(p), limit=float(limit), errors=errors,
                      h=[float(x) for x in h_arr], values=[float(x) for x in f_arr])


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
