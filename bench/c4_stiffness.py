"""Check C4 (docs/theory/checks.md): effective stiffness of a non-percolating random liquid-metal
composite against (1 − φ)^{5/3}·μ·(λ − λ⁻²) (Lefèvre & Lopez-Pamies 2017), per sample and as an
ensemble mean.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/c4_stiffness.py [--L 8] [--h 0.5] [--seeds 0,1]
    .venv/bin/python bench/c4_stiffness.py --phi 0.1 --L 10 --seeds 0,1,2 --mechanics iterative

Each sample: penetrable monodisperse droplets at φ in a cube of edge L (in R), **every** droplet
in the mechanics (``mechanics_droplets: all``), an elastomer margin of 0.5 R (the smallest the
spec allows), fluid-cavity liquid metal; a sample that percolates is skipped and said so (C4 is
about isolated inclusions). The mechanics is driven directly — mesh → Mechanics → advance, as in
``lmee_hpc.pipeline.solve_scene`` but without electrostatics, which a non-percolating sample does
not have — and the nominal stress P = reaction / reference cross-section is compared with the
prediction at the liquid-metal fraction of the *meshed* box, φ_mesh = |LM mesh| / |box| (the
composition the discrete model actually has; the exact union fraction φ_exact is printed too, the
two differ by the chord sag of the faceted droplets, ~h²/6 of the LM volume).

The grips are frictionless (u_x fixed, lateral motion free), i.e. mirror planes for the field:
droplets cut by them behave as in a composite mirrored there. The lateral faces are free and the
box is not periodic: the margin and the band within one radius of the composite region's side
(no droplet centre there) are poorer in liquid metal than the bulk, which stiffens the sample
slightly for its average φ (the modulus is convex in φ). Both effects shrink with L.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time

import numpy as np


def sample(phi: float, seed: int, args, comm):
    """One sample; None if it percolates. Collective over ``comm``."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance
    from lmee_hpc.spec.random import RandomGeometry
    from lmee_hpc.spec.scene import MeshOptions

    t0 = time.perf_counter()
    g = RandomGeometry(Lx=args.L, Ly=args.L, Lz=args.L, phi=phi, seed=seed,
                       process=args.process, mechanics_droplets="all", margin=0.5)
    scene = build_scene(g)
    if scene.percolates:
        return None
    ms = build_mesh(scene, MeshOptions(h=args.h, h_far=args.h_far), comm)
    t_mesh = time.perf_counter() - t0
    v = ms.volumes
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))
    timings: dict = {}
    mech = Mechanics(ms, linear_solver=args.mechanics, timings=timings)
    ratios, history = [], [1.0]
    try:
        for lam in args.lams:
            advance(mech, history[-1], lam, history, min_increment=1e-3, max_cutbacks=10)
            ratios.append(mech.reaction() / area / (lam - lam ** -2))
        dofs = mech.dofs
    finally:
        mech.destroy()
    return {"phi": phi, "seed": seed, "droplets": scene.n_droplets,
            "clusters": len(ms.lm_clusters), "phi_exact": v["lm_exact"] / v["box"],
            "phi_mesh": v["lm_mesh"] / v["box"], "dofs": dofs, "ratios": ratios,
            "t_mesh": t_mesh, "t_total": time.perf_counter() - t0,
            "memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phi", default="0.1,0.2", help="target volume fractions, comma-separated")
    ap.add_argument("--seeds", default="0,1", help="seeds, comma-separated")
    ap.add_argument("--L", type=float, default=8.0, help="cube edge of the composite, in R")
    ap.add_argument("--h", type=float, default=0.5, help="element size at the LM, in R")
    ap.add_argument("--h-far", type=float, default=1.0)
    ap.add_argument("--process", default="penetrable", choices=("penetrable", "cherry_pit"))
    ap.add_argument("--lams", default="1.2,1.5", help="stretches at which P is compared")
    ap.add_argument("--mechanics", default="direct", choices=("direct", "iterative", "auto"))
    args = ap.parse_args(argv)
    args.lams = [float(v) for v in args.lams.split(",")]
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    say = print if comm.rank == 0 else (lambda *a, **k: None)
    say(f"c4_stiffness: L = {args.L:g} R, h = {args.h:g} R, h_far = {args.h_far:g} R, "
        f"{args.process}, margin 0.5 R, mechanics {args.mechanics}, {comm.size} rank(s), "
        f"Python {platform.python_version()}", flush=True)
    lam_cols = [f"P/P0 λ={lam:g}" for lam in args.lams]
    header = ["φ", "seed", "droplets", "clusters", "φ_exact", "φ_mesh", "dofs", *lam_cols,
              "(1−φ_mesh)^5/3", "dev. [%]", "time [s]"]
    rows, per_phi = [], {}
    for phi in (float(v) for v in args.phi.split(",")):
        for seed in (int(v) for v in args.seeds.split(",")):
            r = sample(phi, seed, args, comm)
            if r is None:
                say(f"  φ = {phi}, seed {seed}: percolates, skipped", flush=True)
                continue
            pred = (1.0 - r["phi_mesh"]) ** (5.0 / 3.0)
            dev = [100 * (x - pred) / pred for x in r["ratios"]]
            per_phi.setdefault(phi, []).append((r, pred))
            rows.append([f"{phi:g}", str(seed), str(r["droplets"]), str(r["clusters"]),
                         f"{r['phi_exact']:.4f}", f"{r['phi_mesh']:.4f}", f"{r['dofs']:,}",
                         *(f"{x:.4f}" for x in r["ratios"]), f"{pred:.4f}",
                         " / ".join(f"{d:+.1f}" for d in dev), f"{r['t_total']:.0f}"])
            say(f"  φ = {phi}, seed {seed}: done in {r['t_total']:.0f} s (mesh {r['t_mesh']:.0f} "
                f"s), peak memory {r['memory_mb']:.0f} MB", flush=True)
    for phi, items in per_phi.items():
        if len(items) < 2:
            continue
        mean = [float(np.mean([r["ratios"][k] for r, _ in items])) for k in range(len(args.lams))]
        pred = float(np.mean([p for _, p in items]))
        rows.append([f"{phi:g}", "mean", "", "", "", "", "", *(f"{m:.4f}" for m in mean),
                     f"{pred:.4f}", " / ".join(f"{100 * (m - pred) / pred:+.1f}" for m in mean),
                     ""])
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    fmt = lambda row: "  ".join(c.rjust(w) for c, w in zip(row, widths))  # noqa: E731
    say("\n".join([fmt(header), fmt(["-" * w for w in widths]), *map(fmt, rows)]))
    say("P/P0 = nominal stress / (μ(λ − λ⁻²)); dev. = (P/P0 − (1−φ_mesh)^5/3)/(1−φ_mesh)^5/3 at "
        "each λ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
