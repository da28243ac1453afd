"""``lmee report optimize``: an optimisation's objective against evaluation and its path through
parameter space (PNG + CSV), read from the store. No DOLFINx, no MPI."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable

from sqlalchemy import select

from ..store.engine import Store
from ..store.models import Job
from ..store.queue import resolve_jobs
from ._plot import pyplot, save, slug, write_csv


def optimization_jobs(store: Store, jobs: Iterable[str]) -> list[tuple[str, dict]]:
    """(job id, optimisation spec document) of the named jobs (all, if none) that are
    optimisations."""
    with store.read() as s:
        ids = resolve_jobs(s, jobs) if jobs else None
        q = select(Job.job_id, Job.spec).order_by(Job.created_at)
        if ids is not None:
            q = q.where(Job.job_id.in_(ids))
        return [(jid, spec["optimize"]) for jid, spec in s.execute(q)
                if isinstance(spec, dict) and "optimize" in spec]


def optimize_report(store: Store, jobs: Iterable[str], out_dir: str | Path,
                    families: Iterable[str] = ()) -> list[Path]:
    """Write ``optimize-<name>-<id>.csv``, ``…-objective.png`` and ``…-path.png`` for each
    optimisation among ``jobs`` (every one if empty); ``<id>`` is the first 8 hex digits of the
    job id after ``opt-``.

    The CSV has one row per candidate in proposal order: n, batch, run_id, the free parameters,
    state, quantity (G or ΔΩ/Ω0(λ)), error (its estimate; empty: none), error_note, objective
    |q − target|, best_so_far, wall_time_s, failure_class. The objective plot marks each
    candidate (error bars where there is an estimate; FAILED runs along the top), the best so
    far and the tolerance. The path plot shows the candidates in parameter space, coloured by
    evaluation, the best one starred: one panel per pair of free parameters (one parameter:
    its value against evaluation).

    Returns:
        The files written.
    """
    from ..optimize.history import answer, load
    from ..optimize.spec import optimize_from_data

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fams = set(families)
    written: list[Path] = []
    for jid, doc in optimization_jobs(store, jobs):
        spec = optimize_from_data(doc)
        if fams and spec.geometry.family not in fams:
            continue
        hist = load(store, spec, jid)
        if not hist.candidates:
            continue
        ans = answer(hist)
        stem = f"optimize-{slug(spec.name)}-{jid[4:12]}"  # two optimisations may share a name
        keys = list(spec.free)
        best, rows = math.inf, []
        for c in hist.candidates:
            if c.objective is not None:
                best = min(best, c.objective)
            rows.append([c.position + 1, c.batch, c.run_id, *[c.values[k] for k in keys],
                         c.state, c.quantity, c.error, c.error_note, c.objective,
                         None if math.isinf(best) else best, c.wall_time_s, c.failure_class])
        written.append(write_csv(out / f"{stem}.csv",
                                 ["n", "batch", "run_id", *keys, "state", "quantity", "error",
                                  "error_note", "objective", "best_so_far", "wall_time_s",
                                  "failure_class"], rows))
        written.append(_objective_plot(out / f"{stem}-objective.png", spec, hist, ans))
        written.append(_path_plot(out / f"{stem}-path.png", spec, hist, ans))
    return written


def _qname(spec) -> str:
    o = spec.objective
    return "G" if o.kind != "dR" else f"ΔΩ/Ω0(λ={o.lam:g})"


def _objective_plot(path: Path, spec, hist, ans) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    q = _qname(spec)
    scored = hist.scored()
    xs = [c.position + 1 for c in scored]
    ys = [c.objective for c in scored]
    es = [c.error if c.error is not None else 0.0 for c in scored]
    floor = max(min([y for y in ys if y > 0] or [spec.objective.tolerance]) / 3, 1e-6)
    ax.errorbar(xs, [max(y, floor) for y in ys], yerr=[es, es], fmt="o", ms=4, capsize=2,
                color="tab:blue", label=f"|{q} − target| (error bar: estimate)")
    run, best = [], math.inf
    for c in hist.candidates:
        if c.objective is not None:
            best = min(best, c.objective)
        run.append(best)
    n = [c.position + 1 for c in hist.candidates]
    ax.step(n, [max(b, floor) if math.isfinite(b) else float("nan") for b in run], where="post",
            color="tab:orange", label="best so far")
    ax.axhline(spec.objective.tolerance, color="tab:green", ls="--", lw=1,
               label=f"tolerance {spec.objective.tolerance:g}")
    bad = [c.position + 1 for c in hist.candidates if c.state == "FAILED"
           or (c.state == "DONE" and c.objective is None)]
    if bad:
        top = max(ys + [spec.objective.tolerance]) * 1.5
        ax.plot(bad, [top] * len(bad), "x", color="tab:red", label="failed run")
    ax.set_yscale("log")
    ax.set_xlabel("evaluation (candidate run, in proposal order)")
    ax.set_ylabel(f"|{q} − target|")
    b = ans.best
    title = spec.name
    if b is not None:
        pm = f" ± {b.error:.2g}" if b.error is not None else " (no error estimate)"
        title += f": best {q} = {b.quantity:.4g}{pm}"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return save(fig, path)


def _path_plot(path: Path, spec, hist, ans) -> Path:
    plt = pyplot()
    keys = list(spec.free)
    cs = [c for c in hist.candidates if all(c.values.get(k) is not None for k in keys)]
    order = [c.position + 1 for c in cs]
    best = ans.best
    if len(keys) == 1:
        fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
        k = keys[0]
        sc = ax.scatter(order, [c.values[k] for c in cs], c=order, cmap="viridis", s=18)
        ax.plot(order, [c.values[k] for c in cs], color="0.7", lw=0.7, zorder=0)
        if best is not None:
            ax.plot([best.position + 1], [best.values[k]], "*", color="tab:red", ms=13,
                    label="best")
            ax.legend(fontsize=7)
        ax.set_xlabel("evaluation")
        ax.set_ylabel(k)
        b = spec.free[k]
        ax.set_ylim(b.low, b.high)
        fig.colorbar(sc, ax=ax, label="evaluation")
        return save(fig, path)
    m = len(keys) - 1
    fig, axes = plt.subplots(m, m, figsize=(max(6.4, 3.2 * m + 1.2), max(4.6, 3.0 * m)),
                             dpi=110, squeeze=False)
    sc = None
    for i in range(m):          # row: parameter i + 1
        for j in range(m):      # column: parameter j
            ax = axes[i][j]
            if j > i:
                ax.axis("off")
                continue
            kx, ky = keys[j], keys[i + 1]
            x = [c.values[kx] for c in cs]
            y = [c.values[ky] for c in cs]
            ax.plot(x, y, color="0.75", lw=0.6, zorder=0)
            sc = ax.scatter(x, y, c=order, cmap="viridis", s=16,
                            marker="o", edgecolors="none")
            bad = [c for c in cs if c.state == "FAILED"]
            if bad:
                ax.scatter([c.values[kx] for c in bad], [c.values[ky] for c in bad],
                           marker="x", color="tab:red", s=20)
            if best is not None:
                ax.plot([best.values[kx]], [best.values[ky]], "*", color="tab:red", ms=12)
            ax.set_xlim(spec.free[kx].low, spec.free[kx].high)
            ax.set_ylim(spec.free[ky].low, spec.free[ky].high)
            if i == m - 1:
                ax.set_xlabel(kx)
            if j == 0:
                ax.set_ylabel(ky)
    if sc is not None:
        fig.colorbar(sc, ax=[a for row in axes for a in row], label="evaluation", shrink=0.8)
    fig.suptitle(f"{spec.name}: candidates in parameter space (★ best, × failed)", fontsize=9)
    fig.savefig(path, bbox_inches="tight")  # the colour bar spans the panels: no tight_layout
    plt.close(fig)
    return path
