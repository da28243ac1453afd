"""Network model at sample scale: time and memory against droplet count, 10³ … 10⁶ droplets.

    OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python bench/network_scale.py
    .venv/bin/python bench/network_scale.py --sizes 1e3 1e4 --solvers     # + direct vs AMG-CG
    .venv/bin/python bench/network_scale.py --child 1e5                   # one run, JSON line

Scene: a cube of Boolean penetrable monodisperse droplets (``placement: boolean``) at φ = 0.35,
side L = (N·(4π/3)/η)^(1/3) R with η = −ln(1 − φ) so that the expected count is N, seed 0, the
affine link law, λ_max = 1.5 in one load step (two Kirchhoff solves, and one more, at λ_max,
for the error estimate of the affine law). Wall time and CPU time are both
printed: on a shared machine the wall time includes waiting for a core. Each size runs in its own process (a clean peak RSS), the
full ``run_scene`` of a ``solver.model: network`` spec: placement, Monte Carlo φ, network
(KD-tree links, components), the solves, the path of least resistance. Printed: droplets,
links kept, seconds per stage, peak memory, and the log–log slope of total time against N.
``--solvers`` also times one Kirchhoff solve with SuperLU and with pyamg CG at each size (what
:data:`lmee_hpc.network.kirchhoff.DIRECT_LIMIT` is chosen from). ``--plot FILE`` draws the
log–log plot.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

PHI = 0.35


def side(n: float) -> float:
    return (n * 4.0 / 3.0 * math.pi / -math.log1p(-PHI)) ** (1.0 / 3.0)


def child(n: float, solvers: bool) -> dict:
    import resource

    import numpy as np

    from lmee_hpc.pipeline import run_scene
    from lmee_hpc.spec.job import RunSpec
    L = round(side(n), 3)
    spec = RunSpec.model_validate({
        "geometry": {"family": "random", "placement": "boolean", "Lx": L, "Ly": L, "Lz": L,
                     "phi": PHI, "seed": 0, "max_droplets": 10_000_000},
        "solver": {"model": "network"}, "loading": {"lambda_max": 1.5, "steps": 1}})
    t0 = time.perf_counter()
    r = run_scene(spec, None)
    total = time.perf_counter() - t0
    net = r.checks["network"]
    out = {"N": r.n_droplets, "L": L, "nodes": net["nodes"], "links": net["links"],
           "dR_1.5": r.dR_at_lambda_max, "err": r.error_estimate, "omega0": r.omega0_dimless,
           "placement_s": net["placement_s"], "geometry_s": r.timings["geometry"],
           "solve_s": r.timings["solve"], "path_s": r.timings["path"], "total_s": total,
           "method": net["solve_method"], "cg_its": net["cg_iterations"],
           "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
           "cpu_s": resource.getrusage(resource.RUSAGE_SELF).ru_utime
           + resource.getrusage(resource.RUSAGE_SELF).ru_stime}
    if solvers:
        from lmee_hpc.network.graph import boolean_placement, build_network
        from lmee_hpc.network.kirchhoff import solve
        from lmee_hpc.network.law import contact_proxy, link_states
        c, rr = boolean_placement(spec.geometry)
        nw = build_network(c, rr, L)
        st = link_states(nw.centres, nw.radii, nw.links)
        g = 1.0 / st.omega0
        gl = 1.0 / np.maximum(contact_proxy(nw.centres[nw.lo, 0], nw.radii[nw.lo]), 1e-9)
        gh = 1.0 / np.maximum(contact_proxy(L - nw.centres[nw.hi, 0], nw.radii[nw.hi]), 1e-9)
        for m in ("direct", "amg"):
            if m == "direct" and nw.n > 300_000:
                out["direct_s"] = None
                continue
            s = solve(nw.n, nw.links, g, nw.lo, gl, nw.hi, gh, method=m)
            out[f"{m}_s"] = s.seconds
            out[f"{m}_omega"] = s.omega
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e3, 1e4, 1e5, 1e6])  # droplets
    ap.add_argument("--child", type=float)
    ap.add_argument("--solvers", action="store_true")
    ap.add_argument("--plot")
    ap.add_argument("--replot", help="read the JSON lines of an earlier run's output instead of "
                                     "running")
    a = ap.parse_args()
    if a.child:
        print(json.dumps(child(a.child, a.solvers)))
        return
    rows = []
    if a.replot:
        with open(a.replot) as fh:
            rows = [json.loads(line) for line in fh if line.startswith("{")]
        a.sizes = []
    for n in a.sizes:
        cmd = [sys.executable, __file__, "--child", str(n)] + (["--solvers"] if a.solvers else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        print(json.dumps(rows[-1]), flush=True)
    print(f"\nmachine: {platform.node()} {os.cpu_count()} cores, Python {platform.python_version()}")
    print("| droplets N | L/R | nodes kept | links | placement s | geometry s | solves s | "
          "path s | total s (wall) | CPU s | peak MB | Kirchhoff | ΔΩ/Ω0(1.5) ± est |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['N']} | {r['L']:.1f} | {r['nodes']} | {r['links']} | {r['placement_s']:.2f} "
              f"| {r['geometry_s']:.2f} | {r['solve_s']:.2f} | {r['path_s']:.2f} | "
              f"{r['total_s']:.2f} | {r.get('cpu_s', float('nan')):.1f} | {r['peak_mb']:.0f} | {r['method']} {r['cg_its']} | "
              f"{r['dR_1.5']:.4f} ± {r['err']:.3f} |")
    if len(rows) > 1:
        import numpy as np
        x = np.log([r["N"] for r in rows])
        y = np.log([r["total_s"] for r in rows])
        print(f"log–log slope of total time: {np.polyfit(x, y, 1)[0]:.2f}")
    if a.solvers:
        print("\n| N | SuperLU s | pyamg CG s | Ω0 relative difference |")
        print("|---|---|---|---|")
        for r in rows:
            d = r.get("direct_s")
            diff = abs(r["direct_omega"] - r["amg_omega"]) / r["amg_omega"] if d else None
            print(f"| {r['N']} | {'—' if d is None else f'{d:.3f}'} | {r['amg_s']:.3f} | "
                  f"{'—' if diff is None else f'{diff:.1e}'} |")
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5, 4))
        n = [r["N"] for r in rows]
        for key, lab in (("total_s", "total, wall"), ("cpu_s", "total, CPU"),
                         ("geometry_s", "placement + network, wall"),
                         ("solve_s", "Kirchhoff solves, wall")):
            if all(key in r for r in rows):
                ax.loglog(n, [r[key] for r in rows], "o-", label=lab)
        ax.loglog(n, [rows[-1]["cpu_s"] * v / n[-1] for v in n], "k:", label="∝ N")
        ax.axhline(600, color="r", lw=0.8, ls="--", label="10 min")
        ax.set_xlabel("droplets N")
        ax.set_ylabel("time, s (wall on a shared machine; CPU)")
        ax.legend(fontsize=8)
        ax.set_title("network model, φ = 0.35, λ = 1 → 1.5")
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)


if __name__ == "__main__":
    main()
