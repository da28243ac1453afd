"""Percolation checks of the network model: continuum threshold and conductivity exponent.

    OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python bench/network_percolation.py \
        --out bench/figures

Spanning: Boolean unit spheres in cubes of side L = 10, 20, 40, 80 R (``--sizes``), at
φ = 0.25 … 0.33, ``--samples`` cubes per point (independent seeds); P_L(φ) with Wilson 95 %
intervals, the maximum-likelihood midpoint φ₅₀(L) of an erf fit with its standard error, the
crossings of consecutive sizes, and the finite-size extrapolation φ₅₀(L) = φ_c + b·L^−1/ν
(ν = 0.876) weighted by the standard errors. Conductivity: cubes of side ``--cond-L`` at
φ = 0.32 … 0.45, ``--cond-seeds`` seeds per point, σ_eff/σ with the λ = 1 link law, and t from
ln σ against ln(φ − φ_c) (φ_c = 0.2896 fixed). Writes ``percolation_spanning.png`` and
``percolation_conductivity.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from lmee_hpc.network.percolation import (NU, PHI_C, conductivity, crossing, fit_exponent,
                                          fit_midpoint, spans, wilson)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", nargs="+", type=float, default=[10, 20, 40, 80])
    ap.add_argument("--samples", nargs="+", type=int, default=[400, 400, 200, 80])
    ap.add_argument("--phis", nargs="+", type=float,
                    default=[0.25, 0.26, 0.27, 0.28, 0.29, 0.30, 0.31, 0.32, 0.33])
    ap.add_argument("--cond-L", type=float, default=50.0)
    ap.add_argument("--cond-seeds", type=int, default=10)
    ap.add_argument("--cond-phis", nargs="+", type=float,
                    default=[0.32, 0.33, 0.34, 0.36, 0.38, 0.40, 0.42, 0.45])
    ap.add_argument("--out", default="bench/figures")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    curves = {}
    print("| L/R | samples | " + " | ".join(f"φ={p:.2f}" for p in a.phis) +
          " | φ₅₀ ± se | width |")
    print("|---|---|" + "---|" * len(a.phis) + "---|---|")
    mids = []
    for L, ns in zip(a.sizes, a.samples):
        k = [sum(spans(p, L, 1_000_000 * int(L) + 1000 * i + s) for s in range(ns))
             for i, p in enumerate(a.phis)]
        m = fit_midpoint(a.phis, k, [ns] * len(k))
        mids.append((L, m))
        curves[L] = (ns, k)
        print(f"| {L:g} | {ns} | " + " | ".join(f"{v / ns:.3f}" for v in k) +
              f" | {m.phi50:.4f} ± {m.se:.4f} | {m.width:.4f} |", flush=True)
    print()
    Ls = sorted(curves)
    for L1, L2 in zip(Ls, Ls[1:]):
        c = crossing(a.phis, [v / curves[L1][0] for v in curves[L1][1]],
                     [v / curves[L2][0] for v in curves[L2][1]])
        print(f"crossing of P_{L1:g} and P_{L2:g}: φ = {c if c is None else round(c, 4)}")
    x = np.array([L ** (-1.0 / NU) for L, _ in mids])
    y = np.array([m.phi50 for _, m in mids])
    w = np.array([1.0 / m.se ** 2 for _, m in mids])
    A = np.vstack([np.ones_like(x), x]).T
    cov = np.linalg.inv(A.T @ (w[:, None] * A))
    coef = cov @ A.T @ (w * y)
    chi2 = float(np.sum(w * (y - A @ coef) ** 2)) / max(len(x) - 2, 1)
    se = math.sqrt(cov[0, 0] * max(chi2, 1.0))
    print(f"finite-size extrapolation φ₅₀(L) = φ_c + b L^(-1/ν): φ_c = {coef[0]:.4f} ± {se:.4f} "
          f"(Lorenz & Ziff: {PHI_C:.4f}), b = {coef[1]:.3f}, χ²/dof = {chi2:.2f}")
    t_span = time.perf_counter() - t0

    t1 = time.perf_counter()
    sig, sse = [], []
    for i, p in enumerate(a.cond_phis):
        v = np.array([conductivity(p, a.cond_L, 7_000_000 + 1000 * i + s)
                      for s in range(a.cond_seeds)])
        sig.append(v.mean())
        sse.append(v.std(ddof=1) / math.sqrt(len(v)))
        print(f"σ(φ = {p:.2f}) = {v.mean():.5f} ± {sse[-1]:.5f} (spanning {np.count_nonzero(v)}"
              f"/{len(v)})", flush=True)
    good = [j for j, p in enumerate(a.cond_phis) if sig[j] > 0]
    t, tse = fit_exponent([a.cond_phis[j] for j in good], [sig[j] for j in good],
                          [sse[j] for j in good])
    print(f"conductivity exponent t = {t:.2f} ± {tse:.2f} (3D universality ≈ 2.0), "
          f"L = {a.cond_L:g} R, φ − φ_c ∈ [{a.cond_phis[good[0]] - PHI_C:.3f}, "
          f"{a.cond_phis[good[-1]] - PHI_C:.3f}]")
    t_cond = time.perf_counter() - t1
    print(f"wall time: spanning {t_span:.0f} s, conductivity {t_cond:.0f} s")
    (out / "percolation.json").write_text(json.dumps({
        "phis": a.phis, "curves": {str(L): curves[L] for L in curves},
        "midpoints": [(L, m.phi50, m.se, m.width) for L, m in mids],
        "phi_c_extrapolated": [coef[0], se], "cond_phis": a.cond_phis, "sigma": sig,
        "sigma_se": sse, "t": [t, tse], "cond_L": a.cond_L}, indent=1))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for L in Ls:
        ns, k = curves[L]
        lo_hi = [wilson(v, ns) for v in k]
        p = [v / ns for v in k]
        ax.errorbar(a.phis, p, yerr=[[pi - lh[0] for pi, lh in zip(p, lo_hi)],
                                     [lh[1] - pi for pi, lh in zip(p, lo_hi)]],
                    marker="o", ms=3, capsize=2, label=f"L = {L:g} R ({ns} samples)")
    ax.axvline(PHI_C, color="k", ls="--", lw=0.8, label=f"φ_c = {PHI_C:.4f} (Lorenz & Ziff)")
    ax.set_xlabel("volume fraction φ")
    ax.set_ylabel("spanning probability P_L(φ) (95 % Wilson)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "percolation_spanning.png", dpi=120)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    xs = np.array([a.cond_phis[j] - PHI_C for j in good])
    ax.errorbar(xs, [sig[j] for j in good], yerr=[sse[j] for j in good], fmt="o", capsize=2,
                label=f"network, L = {a.cond_L:g} R, {a.cond_seeds} seeds")
    c0 = math.exp(np.mean(np.log([sig[j] for j in good]) - t * np.log(xs)))
    ax.loglog(xs, c0 * xs ** t, "-", label=f"fit t = {t:.2f} ± {tse:.2f}")
    ax.loglog(xs, c0 * xs ** t * (xs / xs[-1]) ** (2.0 - t), ":", label="t = 2.0")
    ax.set_xlabel("φ − φ_c")
    ax.set_ylabel("σ_eff / σ_LM")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "percolation_conductivity.png", dpi=120)


if __name__ == "__main__":
    main()
