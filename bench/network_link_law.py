"""The link law against angle: one neck from the finite elements beside two estimates.

    .venv/bin/python bench/network_link_law.py --db sqlite:////tmp/network-cal/cal.db \
        --job network-calibration-small --plot docs/figures/network_link_law.png

For every finished ``pair`` run of the job (two linked droplets at angle θ to the stretch axis in
an elastomer box, resistance between the droplets' mid-plane terminals): ΔΩ/Ω0 at λ_max and G
from the finite elements, next to the affine estimate G = 2cos²θ − sin²θ (a thin wire carried by
the stretch) and the small-strain Eshelby estimate of :func:`lmee_hpc.network.law.eshelby_gauge`
(liquid droplets that stretch 5/3 as much as the matrix while their centres follow it). Prints a
Markdown table; ``--plot`` draws G against θ for each k with both estimates.
"""

from __future__ import annotations

import argparse
import math

from lmee_hpc.network.fit import calibration_points
from lmee_hpc.network.law import eshelby_gauge
from lmee_hpc.pipeline import gauge_factor
from lmee_hpc.store import open_store


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--db", required=True)
    ap.add_argument("--job", action="append", required=True)
    ap.add_argument("--plot")
    a = ap.parse_args()
    store = open_store(a.db, create=False)
    _, pts = calibration_points(store, a.job)
    store.dispose()
    pts = sorted((p for p in pts if p.family == "pair"),
                 key=lambda p: (p.params["ratio"], p.params["k"], p.params["theta"]))
    rows = []
    for p in pts:
        k, th = p.params["k"], p.params["theta"]
        G, _ = gauge_factor(p.lam, [f - 1.0 for f in p.f])
        c2 = math.cos(math.radians(th)) ** 2
        rows.append({"k": k, "theta": th, "ratio": p.params["ratio"], "rho": p.params["rho"],
                     "omega0": p.omega0, "lam_max": p.lam[-1], "dR": p.f[-1] - 1.0,
                     "dR_affine": p.lam[-1] ** 2 * c2 + (1 - c2) / p.lam[-1] - 1.0,
                     "G": G, "G_affine": 2 * c2 - (1 - c2),
                     "G_eshelby": float(eshelby_gauge(k, th))})
    print("| k | θ (°) | q | ρ/R | Ω0·σR (FE) | ΔΩ/Ω0(λmax) FE | affine | G FE | G affine | "
          "G Eshelby |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['k']:g} | {r['theta']:g} | {r['ratio']:g} | {r['rho']:g} | "
              f"{r['omega0']:.4f} | {r['dR']:.4f} (λ = {r['lam_max']:g}) | {r['dR_affine']:.4f} | "
              f"{r['G']:.3f} | {r['G_affine']:.3f} | {r['G_eshelby']:.3f} |")
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np
        fig, ax = plt.subplots(figsize=(6, 4.2))
        th = np.linspace(0, 90, 91)
        ax.plot(th, 2 * np.cos(np.radians(th)) ** 2 - np.sin(np.radians(th)) ** 2, "k-",
                lw=1, label="affine wire 2cos²θ − sin²θ")
        ks = sorted({r["k"] for r in rows})
        for i, k in enumerate(ks):
            sel = [r for r in rows if r["k"] == k and r["ratio"] == 1.0]
            col = f"C{i}"
            ax.plot([r["theta"] for r in sel], [r["G"] for r in sel], "o-", color=col,
                    label=f"FE pair, k = {k:g}")
            ax.plot(th, eshelby_gauge(k, th), ":", color=col, label=f"Eshelby, k = {k:g}")
        ax.axhline(0, color="grey", lw=0.5)
        ax.set_xlabel("angle θ of the link to the stretch axis (°)")
        ax.set_ylabel("gauge factor of one link G_link")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)


if __name__ == "__main__":
    main()
