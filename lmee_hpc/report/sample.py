"""``lmee report sample``: sample-scale gauge factor against φ and against γ_path.

For random ensembles (typically ``solver.model: network`` at 10⁴–10⁶ droplets) and, for
reference, deterministic patterns run in the same store:

* ``sample-G-phi.png``: G against the volume fraction φ, one series per radius law (and model),
  the mean over the percolating seeds with its 95 % interval (Student t, n − 1 dof);
* ``sample-G-gamma.png``: G of every random sample against its γ_path (path of least
  resistance), Pouillet's G = 2 marked, and the G(γ_path) curve of every deterministic family in
  the selected jobs (a meandering sawtooth has γ_path = cot θ; patterns whose path is straight,
  γ_path = ∞, are left out): the paper's tortuosity estimate of G is that curve read at the
  sample's γ_path; the figure shows whether random samples fall on it;
* ``sample.csv``: one row per group (family, model, radius law, φ) with n, mean, 95 % interval
  of G, γ_path and τ.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable

from ..store.engine import Store
from ..store.query import query_rows, t975
from ._plot import pyplot, save, write_csv

__all__ = ["sample_report"]


def _law(params: dict[str, Any]) -> str:
    r = params.get("radii")
    if isinstance(r, str):
        try:
            r = json.loads(r)
        except ValueError:
            return r
    if isinstance(r, dict) and r.get("law") == "lognormal":
        return f"lognormal cv={r.get('cv', 0.2):g}"
    return "monodisperse" if not r else str(r.get("law", r))


def _model(row: dict[str, Any]) -> str:
    p = row.get("params") or {}
    return str(p.get("solver.model", p.get("model", "fem" if row.get("dofs") is None else "")))


def _float(v) -> float | None:
    """A stored number (±inf may come back as the strings "inf"/"-inf")."""
    try:
        return None if v is None else float(v)
    except (TypeError, ValueError):
        return None


def _mean_ci(values: list[float]) -> tuple[float, float | None]:
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, None
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    return m, t975(n - 1) * sd / math.sqrt(n)


def sample_report(store: Store, jobs: Iterable[str], out_dir: str | Path,
                  families: Iterable[str] = ()) -> list[Path]:
    """Write the files of the module docstring; returns them (none without finished runs)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = [r for r in query_rows(store, jobs=list(jobs), families=list(families),
                                  states=["DONE"])
            if r.get("percolates") is not False and r.get("gauge_factor") is not None]
    if not rows:
        return []
    for r in rows:
        if isinstance(r.get("params"), str):
            r["params"] = json.loads(r["params"])
    rand = [r for r in rows if r["family"] == "random"]
    det = [r for r in rows if r["family"] != "random"]
    groups: dict[tuple, list[dict]] = {}
    for r in rand:
        key = ("random", r["job"], _law(r["params"]), float(r["params"].get("phi", math.nan)))
        groups.setdefault(key, []).append(r)
    table = []
    for (fam, job, law, phi), grp in sorted(groups.items(), key=lambda kv: kv[0][1:]):
        rec = {"family": fam, "job": job, "radii": law, "phi": phi, "n": len(grp)}
        for key in ("gauge_factor", "gamma_path", "tortuosity"):
            vals = [_float(g[key]) for g in grp if _float(g.get(key)) is not None
                    and math.isfinite(_float(g[key]))]
            if vals:
                m, half = _mean_ci(vals)
                rec[f"{key}_mean"], rec[f"{key}_ci95"] = m, half
        table.append(rec)
    files = [write_csv(out / "sample.csv",
                       ["family", "job", "radii", "phi", "n", "G_mean", "G_ci95",
                        "gamma_path_mean", "gamma_path_ci95", "tau_mean", "tau_ci95"],
                       ([t["family"], t["job"], t["radii"], t["phi"], t["n"],
                         t.get("gauge_factor_mean"), t.get("gauge_factor_ci95"),
                         t.get("gamma_path_mean"), t.get("gamma_path_ci95"),
                         t.get("tortuosity_mean"), t.get("tortuosity_ci95")] for t in table))]
    plt = pyplot()
    if table:
        fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
        series: dict[tuple, list[dict]] = {}
        for t in table:
            series.setdefault((t["job"], t["radii"]), []).append(t)
        for (job, law), pts in series.items():
            pts.sort(key=lambda t: t["phi"])
            ax.errorbar([t["phi"] for t in pts], [t["gauge_factor_mean"] for t in pts],
                        yerr=[t.get("gauge_factor_ci95") or 0.0 for t in pts], marker="o",
                        capsize=3, label=f"{law} ({job})")
        ax.axhline(2.0, color="k", ls="--", lw=0.8, label="Pouillet, G = 2")
        ax.set_xlabel("volume fraction φ")
        ax.set_ylabel("gauge factor G (mean, 95 % interval)")
        ax.legend(fontsize=7)
        files.append(save(fig, out / "sample-G-phi.png"))
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    if rand:
        phis = sorted({float(r["params"].get("phi", math.nan)) for r in rand})
        cmap = plt.get_cmap("viridis")
        for i, phi in enumerate(phis):
            sel = [r for r in rand if float(r["params"].get("phi", math.nan)) == phi
                   and _float(r.get("gamma_path")) is not None
                   and math.isfinite(_float(r["gamma_path"]))]
            ax.scatter([_float(r["gamma_path"]) for r in sel], [r["gauge_factor"] for r in sel], s=10,
                       color=cmap(i / max(len(phis) - 1, 1)), label=f"random φ = {phi:g}")
    by_job: dict[tuple, list[dict]] = {}
    for r in det:
        g = _float(r.get("gamma_path"))
        if g is None or not math.isfinite(g):  # straight paths (γ = ∞) have no place here
            continue
        r["gamma_path"] = g
        by_job.setdefault((r["job"], r["family"]), []).append(r)
    for (job, fam), pts in by_job.items():
        pts.sort(key=lambda r: r["gamma_path"])
        ax.plot([r["gamma_path"] for r in pts], [r["gauge_factor"] for r in pts], "-s", ms=3,
                label=f"{fam} G(γ_path) ({job}): the tortuosity estimate")
    ax.axhline(2.0, color="k", ls="--", lw=0.8, label="Pouillet, G = 2")
    ax.set_xscale("log")
    ax.set_xlabel("γ_path = Σ|Δx| / Σ|Δ⊥| along the path of least resistance")
    ax.set_ylabel("gauge factor G")
    ax.legend(fontsize=7)
    files.append(save(fig, out / "sample-G-gamma.png"))
    return files
