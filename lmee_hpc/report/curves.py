"""``lmee report curves``: ΔΩ/Ω0 against λ per job, one curve per run, with Pouillet's line."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from sqlalchemy import select

from ..store.engine import Store
from ..store.models import Job
from ..store.query import curve_rows
from ..store.queue import resolve_jobs
from ._plot import label, pyplot, save, slug, write_csv


def curves_report(store: Store, jobs: Iterable[str], out_dir: str | Path,
                  families: Iterable[str] = ()) -> list[Path]:
    """Write ``curves-<job>.png`` and ``curves-<job>.csv`` for each job.

    The CSV has one row per curve point: job, run_id, the swept parameters, lambda, dR
    (ΔΩ/Ω0), pouillet (λ² − 1), stress (nominal, Pa), stress_dimless (P/μ), and the run's
    error_estimate and error_method (``none`` when the run has no estimate). In the plot, a
    run whose estimate is of ΔΩ/Ω0 at λ_max (λ_max > 1) gets an error bar at its last point.

    Args:
        store: the open database.
        jobs: job names or ids (empty: every job).
        out_dir: output folder (created).
        families: restrict to these families.

    Returns:
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with store.read() as s:
        ids = resolve_jobs(s, jobs) if jobs else list(s.scalars(select(Job.job_id)))
        meta = {j.job_id: (j.name, list(j.swept or [])) for j in
                s.scalars(select(Job).where(Job.job_id.in_(ids)))}
    written: list[Path] = []
    for job_id in ids:
        name, swept = meta[job_id]
        rows = curve_rows(store, jobs=[job_id], families=families, states=["DONE"])
        if not rows:
            continue
        stem = f"curves-{slug(name)}-{job_id[:8]}"
        keys = swept or sorted({k for r in rows for k in r["params"]})
        write_csv(out / f"{stem}.csv",
                  ["job", "run_id", *keys, "lambda", "dR", "pouillet", "stress", "stress_dimless",
                   "error_estimate", "error_method"],
                  ([name, r["run_id"], *[r["params"].get(k) for k in keys], r["lambda"], r["dR"],
                    r["lambda"] ** 2 - 1.0, r["stress"], r["stress_dimless"],
                    r["error_estimate"], r["error_method"]] for r in rows))
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
        by_run: dict[str, list[dict]] = {}
        for r in rows:
            by_run.setdefault(r["run_id"], []).append(r)
        lam_max = 1.0
        for pts in by_run.values():
            lam = [p["lambda"] for p in pts]
            dR = [p["dR"] if isinstance(p["dR"], float) else float("nan") for p in pts]
            lam_max = max(lam_max, max(lam))
            (line,) = ax.plot(lam, dR, marker="o", ms=3, label=label(pts[0]["params"], swept))
            err = pts[-1]["error_estimate"]
            if isinstance(err, float) and len(pts) > 1:  # the estimate is of ΔΩ/Ω0 at λ_max
                ax.errorbar([lam[-1]], [dR[-1]], yerr=[err], color=line.get_color(), capsize=3)
        grid = [1.0 + (lam_max - 1.0) * i / 50 for i in range(51)]
        ax.plot(grid, [g * g - 1.0 for g in grid], "k--", lw=1, label="Pouillet λ² − 1")
        ax.set_xlabel("stretch λ")
        ax.set_ylabel("ΔΩ/Ω₀")
        ax.set_title(f"{name}: resistance change")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        written += [save(fig, out / f"{stem}.png"), out / f"{stem}.csv"]
    return written
