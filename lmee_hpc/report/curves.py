"""``lmee report curves``: ΔΩ/Ω0 against λ per job, one curve per run, with Pouillet's line."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from sqlalchemy import select

from ..store.engine import Store
from ..store.models import Job
from ..store.query import curve_rows
from ..store.queue import resolve_jobs
from ._plot import label, pyplot, slug, write_csv


def curves_report(store: Store, jobs: Iterable[str], out_dir: str | Path,
                  families: Iterable[str] = ()) -> list[Path]:
    """Write ``curves-<job>.png`` and ``curves-<job>.csv`` for each job.

    The CSV has one row per curve point: job, run_id, the swept parameters, lambda, dR
    (ΔΩ/Ω0), pouillet (λ² − 1), stress (nominal, Pa) and stress_dimless (P/μ).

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
                  ["job", "run_id", *keys, "lambda", "dR", "pouillet", "stress", "stress_dimless"],
                  ([name, r["run_id"], *[r["params"].get(k) for k in keys], r["lambda"], r["dR"],
                    r["lambda"] ** 2 - 1.0, r["stress"], r["stress_dimless"]] for r in rows))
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
            ax.plot(lam, dR, marker="o", ms=3, label=label(pts[0]["params"], swept))
        grid = [1.0 + (lam_max - 1.0) * i / 50 for i in range(51)]
        ax.plot(grid, [g * g - 1.0 for g in grid], "k--", lw=1, label="Pouillet λ² − 1")
        ax.set_xlabel("stretch λ")
        ax.set_ylabel("ΔΩ/Ω₀")
        ax.set_title(f"{name}: resistance change")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"{stem}.png")
        plt.close(fig)
        written += [out / f"{stem}.png", out / f"{stem}.csv"]
    return written
