"""``lmee report gamma``: gauge factor G against tortuosity γ, ensemble mean ± spread."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

from ..store.engine import Store
from ..store.query import query_rows, stats
from ._plot import pyplot, write_csv


def _gamma_of(row: dict[str, Any]) -> tuple[float | None, str]:
    """The family's γ when finite, else the path γ (random scenes), else None (straight)."""
    for key in ("gamma", "gamma_path"):
        v = row.get(key)
        if isinstance(v, (int, float)) and math.isfinite(v):
            return float(v), key
    return None, "inf"


def gamma_report(store: Store, jobs: Iterable[str], out_dir: str | Path,
                 families: Iterable[str] = ()) -> list[Path]:
    """Write ``gamma.png`` and ``gamma.csv``: G against γ per parameter point.

    Points pool the seeds of stochastic families: mean, sample std, standard error and count.
    Straight paths (γ = ∞) appear in the CSV with an empty γ and are left out of the plot.

    Returns:
        The files written (none if no run is DONE).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = query_rows(store, jobs=list(jobs), families=list(families), states=["DONE"])
    for r in rows:
        r["gamma_x"], r["gamma_source"] = _gamma_of(r)
    if not rows:
        return []
    points = stats(rows, ["gauge_factor", "gamma_x"])
    src = {}
    for r in rows:
        src.setdefault(r["family"], r["gamma_source"])
    write_csv(out / "gamma.csv",
              ["job", "family", "params", "gamma", "G_mean", "G_std", "G_sem", "G_ci95_low",
               "G_ci95_high", "count"],
              ([p["job"], p["family"], " ".join(f"{k}={v}" for k, v in p["params"].items()),
                p["gamma_x_mean"], p["gauge_factor_mean"], p["gauge_factor_std"],
                p["gauge_factor_sem"], p["gauge_factor_ci95_low"], p["gauge_factor_ci95_high"],
                p["gauge_factor_count"]] for p in points))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    fams = sorted({p["family"] for p in points})
    for fam in fams:
        pts = [p for p in points if p["family"] == fam and p["gamma_x_mean"] is not None
               and p["gauge_factor_mean"] is not None]
        if not pts:
            continue
        pts.sort(key=lambda p: p["gamma_x_mean"])
        ax.errorbar([p["gamma_x_mean"] for p in pts], [p["gauge_factor_mean"] for p in pts],
                    yerr=[p["gauge_factor_std"] or 0.0 for p in pts], fmt="o", capsize=3,
                    label=fam)
    ax.axhline(2.0, color="k", ls="--", lw=1, label="Pouillet G = 2")
    ax.set_xlabel("tortuosity γ")
    ax.set_ylabel("gauge factor G = d(ΔΩ/Ω₀)/dλ at λ = 1")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "gamma.png")
    plt.close(fig)
    return [out / "gamma.png", out / "gamma.csv"]
