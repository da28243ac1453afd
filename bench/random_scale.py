"""Random cluster at scale: ≥ 200 backbone droplets, ≥ 1 M electrostatic dofs, to λ = 1.5, on 1 and
2 MPI ranks; droplets, dofs, memory, seconds per stage and parallel efficiency.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/random_scale.py            # the full thing
    .venv/bin/python bench/random_scale.py --lambda-max 1                     # Ω0 only (no mechanics)
    .venv/bin/python bench/random_scale.py --L 8 --h 0.5 --mechanics direct   # reduced scene
    .venv/bin/python bench/random_scale.py --mesh-only --ranks 1              # meshing alone
    mpirun -n 2 .venv/bin/python bench/random_scale.py --child ...            # one run, JSON line
    .venv/bin/python bench/random_scale.py --iterations 3.6,4,5,6.35,8 --h 0.5  # Krylov series

Scene (default): penetrable monodisperse droplets in a cube L = 14 R at φ = 0.35, seed 0: 314
placed, 225 on the current-carrying backbone (the default ``mechanics_droplets: backbone``),
margin 1 R; mesh h = 0.2 R at the liquid metal, h_far = 2 R; potential of degree 2 (3.3 M dofs on
the LM submesh); λ_max = 1.5 in 5 steps, mechanics solver ``auto`` (iterative above 300 k dofs).

The parent process (no MPI in it) places the droplets itself to print the network figures, then
runs ``mpirun -n R`` of this script with ``--child`` for each R of ``--ranks`` and prints one
column per rank count: dofs, cells, peak memory per rank (max over ranks; rank 0 also holds the
gmsh model), seconds per stage of ``result.timings`` (the meshing split into its gmsh stages), and
the parallel efficiency T1/(R·T_R). Meshing runs gmsh on rank 0 only and then distributes the mesh,
so it does not scale by construction. The 1-minute load average is printed before and after each
run: the machine may be shared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time

MESH_STAGES = ("fuse", "clip_fragment", "checks", "generate", "distribute")
STAGES = ("geometry", "mesh", "forms", "assembly", "factorisation", "solve", "electrostatics",
          "other", "total")


def spec_data(args) -> dict:
    return {"geometry": {"family": "random", "Lx": args.L, "Ly": args.L, "Lz": args.L,
                         "phi": args.phi, "seed": args.seed, "process": "penetrable",
                         "margin": args.margin},
            "loading": {"lambda_max": args.lambda_max, "steps": args.steps},
            "mesh": {"h": args.h, "h_far": args.h_far,
                     **{name: getattr(args, name) for name in ("neck_fillet", "feature_size",
                                                                "rim_size")
                        if getattr(args, name, None) is not None}},
            "solver": {"mechanics": args.mechanics, "electro_degree": args.degree,
                       "timeout_s": None}}


def child(args) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import resource

    from mpi4py import MPI

    import lmee_hpc.mesh as mesh_pkg
    from lmee_hpc.spec import SceneSpec

    comm = MPI.COMM_WORLD
    spec = SceneSpec.model_validate(spec_data(args))
    seen = {}
    build_mesh = mesh_pkg.build_mesh

    def capture(*a, **k):  # the pipeline imports build_mesh from the package at call time
        ms = build_mesh(*a, **k)
        seen.update(stages=ms.stages, info=ms.info, volumes=ms.volumes)
        return ms

    mesh_pkg.build_mesh = capture
    comm.Barrier()
    t0 = time.perf_counter()
    if args.mesh_only:
        from lmee_hpc.geometry import build_scene

        t = time.perf_counter()
        scene = build_scene(spec.geometry)
        timings = {"geometry": time.perf_counter() - t}
        ms = capture(scene, spec.mesh, comm)
        timings["mesh"] = ms.seconds
        timings["total"] = time.perf_counter() - t0
        out = {"timings": timings, "dofs": {}, "cells": ms.mesh.topology.index_map(3).size_global,
               "n_droplets": scene.n_droplets}
    else:
        from lmee_hpc.pipeline import run_scene

        res = run_scene(spec, comm)
        out = {"timings": res.timings, "dofs": res.dofs, "cells": res.cells,
               "n_droplets": res.n_droplets, "omega0": res.omega0_dimless,
               "dR": res.dR_at_lambda_max, "G": res.gauge_factor,
               "newton": [s.newton_iterations for s in res.steps],
               "krylov": [s.krylov_iterations for s in res.steps],
               "solver": res.solver_options.get("mechanics"),
               "checks": {k: v for k, v in res.checks.items() if k != "mesh_volumes"}}
    rss = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, root=0)
    if comm.rank == 0:
        out.update(ranks=comm.size, wall=time.perf_counter() - t0, memory_mb=rss,
                   mesh_stages=seen.get("stages", {}), mesh_info=seen.get("info", {}),
                   lm_mesh_rel_error=seen.get("volumes", {}).get("lm_mesh_rel_error"))
        print(json.dumps(out, default=str), flush=True)
    return 0


#: block-preconditioner variants of ``--iterations`` (options under the mechanics prefix)
VARIANTS = {
    "default": {},
    "exact_u": {"fieldsplit_u_pc_type": "lu", "fieldsplit_u_pc_factor_mat_solver_type": "mumps"},
    "gamg_sm4": {"fieldsplit_u_mg_levels_ksp_max_it": 4,
                 "fieldsplit_u_mg_levels_ksp_chebyshev_esteig": "0,0.05,0,1.1"},
    "hypre": {"fieldsplit_u_pc_type": "hypre", "fieldsplit_u_pc_hypre_type": "boomeramg",
              "fieldsplit_u_pc_hypre_boomeramg_coarsen_type": "HMIS",
              "fieldsplit_u_pc_hypre_boomeramg_interp_type": "ext+i",
              "fieldsplit_u_pc_hypre_boomeramg_strong_threshold": 0.5,
              "fieldsplit_u_pc_hypre_boomeramg_agg_nl": 1,
              "fieldsplit_u_pc_hypre_boomeramg_nodal_coarsen": 4,
              "fieldsplit_u_pc_hypre_boomeramg_vec_interp_variant": 2,
              "fieldsplit_u_pc_hypre_boomeramg_P_max": 4},
}


def iterations(args) -> int:
    """Krylov iterations of the first Newton correction (λ 1 → 1.05) of cubes of growing L with
    the block preconditioner and each variant of ``--variants``: one solve for the residual and
    one per liquid-metal cluster (X = A⁻¹B), from zero, to the solver's relative tolerance.
    One rank, in this process; prints one line per cube and variant, then a table."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from mpi4py import MPI
    from petsc4py import PETSc

    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.spec import SceneSpec

    rows = []
    for L in (float(v) for v in args.iterations.split(",")):
        args.L = L
        spec = SceneSpec.model_validate(spec_data(args))
        t0 = time.perf_counter()
        scene = build_scene(spec.geometry)
        ms = build_mesh(scene, spec.mesh, MPI.COMM_SELF)
        t_mesh = time.perf_counter() - t0
        meeting = sum(1 for r in ms.rims if r.rho > 0 and r.meets)
        rounded = sum(1 for r in ms.rims if r.rho > 0)
        for name in args.variants.split(","):
            mech = Mechanics(ms, linear_solver="iterative")
            opts = PETSc.Options()
            prefix = mech.ksp.getOptionsPrefix()
            for key, value in VARIANTS[name].items():
                opts[f"{prefix}{key}"] = value
            mech.ksp.setFromOptions()
            mech.set_stretch(1.05)
            mech.initial_guess(1.05, 1.0, None)
            mech._assemble_residual()
            mech._assemble_jacobian()
            t1 = time.perf_counter()
            mech.linear.set_operator(mech.A)
            mech.ksp.setUp()
            t_setup = time.perf_counter() - t1
            its, secs = [], []
            for b, x in [(mech.b, mech.dw), *zip(mech._B, mech._X)]:
                t1 = time.perf_counter()
                reason = mech.linear.solve(b, x)
                secs.append(time.perf_counter() - t1)
                n = mech.ksp.getIterationNumber()
                its.append(n if reason > 0 else f"{n} (failed, reason {reason})")
            row = dict(L=L, droplets=scene.n_droplets, rims=rounded, meeting=meeting,
                       features=ms.info.get("small_features"),
                       dofs=mech.dofs, kept=mech.linear.is_u.getSize() + mech.linear.is_p.getSize(),
                       variant=name, its=its, setup_s=t_setup, solve_s=sum(secs), mesh_s=t_mesh)
            print("  raw:", json.dumps(row), flush=True)
            rows.append(row)
            for key in VARIANTS[name]:
                opts.delValue(f"{prefix}{key}")
            mech.destroy()
    names = args.variants.split(",")
    print("\n| L/R | droplets | rims (meeting) | dofs (kept) | "
          + " | ".join(f"{n}: its per solve, s" for n in names) + " |")
    print("|---|---|---|---|" + "---|" * len(names))
    for L in dict.fromkeys(r["L"] for r in rows):
        sel = {r["variant"]: r for r in rows if r["L"] == L}
        f = sel[names[0]]
        cells = [f"{'/'.join(map(str, sel[n]['its']))}, {sel[n]['solve_s']:.1f}" for n in names]
        print(f"| {L:g} | {f['droplets']} | {f['rims']} ({f['meeting']}) | "
              f"{f['dofs']:,} ({f['kept']:,}) | " + " | ".join(cells) + " |")
    return 0


def load() -> str:
    """The 1-, 5- and 15-minute load averages (the machine may be shared)."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def launch(args, ranks: int) -> dict:
    mpirun = shutil.which("mpirun") or "mpirun"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = [mpirun, "-n", str(ranks), "--bind-to", "core", sys.executable, os.path.abspath(__file__),
           "--child", *forward(args)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.stderr.write(out.stdout[-4000:] + out.stderr[-4000:])
        raise SystemExit(f"random_scale: the {ranks}-rank run failed ({out.returncode})")
    return json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])


def forward(args) -> list[str]:
    out = []
    for name in ("L", "phi", "seed", "margin", "h", "h_far", "lambda_max", "steps", "mechanics",
                 "degree"):
        out += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    return out + (["--mesh-only"] if args.mesh_only else [])


def network(args) -> str:
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.spec import SceneSpec

    t0 = time.perf_counter()
    g = SceneSpec.model_validate(spec_data(args)).geometry
    s = build_scene(g)
    n = s.network
    path = s.path
    return (f"{len(n.radii)} droplets placed (φ = {n.phi_achieved:.4f} for {g.phi}), "
            f"{len(n.backbone)} on the backbone, {len(n.spanning)} in spanning clusters, "
            f"{len(s.links)} necks in the scene, coordination {n.coordination_number:.2f}; "
            + (f"γ_path {path.gamma_path:.3f}, τ {path.tortuosity:.3f}; " if path else
               "does not percolate; ") + f"placement {time.perf_counter() - t0:.1f} s")


def table(runs: dict[int, dict]) -> str:
    ranks = sorted(runs)
    header = ["", *[f"{r} rank{'s' if r > 1 else ''}" for r in ranks]]
    if len(ranks) > 1:
        header.append(f"efficiency T{ranks[0]}/({ranks[-1]}·T{ranks[-1]})")
    rows = []

    def add(label, vals, eff=None):
        rows.append([label, *vals] + ([eff] if len(ranks) > 1 else []))

    first = runs[ranks[0]]
    add("droplets in the scene", [str(runs[r]["n_droplets"]) for r in ranks], "")
    add("cells", [f"{runs[r]['cells']:,}" for r in ranks], "")
    for k in ("mechanics", "electrostatics"):
        if k in first["dofs"]:
            add(f"dofs {k}", [f"{runs[r]['dofs'][k]:,}" for r in ranks], "")
    add("peak memory per rank [MB]",
        ["/".join(f"{m:.0f}" for m in runs[r]["memory_mb"]) for r in ranks], "")
    for r in ranks:
        t = runs[r]["timings"]
        t["other"] = t["total"] - sum(v for k, v in t.items() if k not in ("total", "other"))
    for k in STAGES:
        if not any(k in runs[r]["timings"] for r in ranks):
            continue
        vals = [runs[r]["timings"].get(k, 0.0) for r in ranks]
        eff = (f"{100 * vals[0] / (ranks[-1] / ranks[0] * vals[-1]):.0f} %"
               if len(ranks) > 1 and vals[-1] > 1e-3 else "-")
        add(f"{k} [s]", [f"{v:.1f}" for v in vals], eff)
        if k == "mesh":
            for m in MESH_STAGES:
                mv = [runs[r]["mesh_stages"].get(m, 0.0) for r in ranks]
                add(f"  {m} [s]", [f"{v:.1f}" for v in mv], "")
    if "omega0" in first:
        add("Ω0·σR", [f"{runs[r]['omega0']:.8g}" for r in ranks], "")
        if first.get("G") is not None:
            add("ΔΩ/Ω0 at λ_max", [f"{runs[r]['dR']:.6g}" for r in ranks], "")
            add("G", [f"{runs[r]['G']:.4g}" for r in ranks], "")
            add("Newton its per step", [" ".join(map(str, runs[r]["newton"])) for r in ranks], "")
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    fmt = lambda row: "  ".join(c.ljust(w) if i == 0 else c.rjust(w)  # noqa: E731
                                for i, (c, w) in enumerate(zip(row, widths)))
    return "\n".join([fmt(header), fmt(["-" * w for w in widths]), *map(fmt, rows)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help="one run on this communicator")
    ap.add_argument("--L", type=float, default=14.0, help="cube edge of the composite, in R")
    ap.add_argument("--phi", type=float, default=0.35)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--margin", type=float, default=1.0, help="lateral elastomer margin, in R")
    ap.add_argument("--h", type=float, default=0.2, help="element size at the LM, in R")
    ap.add_argument("--h-far", type=float, default=2.0, help="element size far from the LM")
    ap.add_argument("--lambda-max", type=float, default=1.5)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--mechanics", default="auto", choices=("auto", "direct", "iterative"))
    ap.add_argument("--degree", type=int, default=2, help="Lagrange degree of the potential")
    ap.add_argument("--ranks", default="1,2", help="rank counts to run, comma-separated")
    ap.add_argument("--mesh-only", action="store_true", help="place and mesh, no solves")
    ap.add_argument("--iterations", metavar="L,L,…", help="Krylov iteration series over these "
                    "cube edges (one rank; see iterations())")
    ap.add_argument("--variants", default="default,exact_u",
                    help=f"preconditioner variants of --iterations: {', '.join(VARIANTS)}")
    ap.add_argument("--neck-fillet", type=float, default=None, help="rim radius ρ (R); "
                    "default: the scene default, 0.15 R")
    ap.add_argument("--feature-size", type=float, default=None, help="mesh.feature_size: "
                    "cells at sub-cell CAD features, fraction of h (default: none)")
    ap.add_argument("--rim-size", type=float, default=None, help="mesh.rim_size: largest "
                    "cell on a rim, multiple of its ρ (default: none)")
    args = ap.parse_args(argv)
    if args.child:
        return child(args)
    if args.iterations:
        return iterations(args)

    print(f"random_scale: L = {args.L:g} R, φ = {args.phi}, seed {args.seed}, margin "
          f"{args.margin:g} R, h = {args.h:g} R, h_far = {args.h_far:g} R, λ_max = "
          f"{args.lambda_max:g} ({args.steps} steps), mechanics {args.mechanics}, potential "
          f"degree {args.degree}{', mesh only' if args.mesh_only else ''}; Python "
          f"{platform.python_version()}, OPENBLAS_NUM_THREADS=1, mpirun --bind-to core",
          flush=True)
    print(network(args), flush=True)
    runs = {}
    for r in (int(v) for v in args.ranks.split(",")):
        before = load()
        t0 = time.perf_counter()
        runs[r] = launch(args, r)
        print("  raw:", json.dumps(runs[r]), flush=True)
        print(f"  {r} rank(s): {time.perf_counter() - t0:.0f} s wall, load average {before} → "
              f"{load()}; mesh {runs[r]['mesh_info']}, meshed LM volume off by "
              f"{runs[r]['lm_mesh_rel_error']:.2%}", flush=True)
    print(table(runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
