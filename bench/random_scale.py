"""Random cluster at scale: ≥ 200 backbone droplets, ≥ 1 M electrostatic dofs, to λ = 1.5, on 1 and
2 MPI ranks; droplets, dofs, memory, seconds per stage and parallel efficiency.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/random_scale.py            # the full thing
    .venv/bin/python bench/random_scale.py --lambda-max 1                     # Ω0 only (no mechanics)
    .venv/bin/python bench/random_scale.py --L 8 --h 0.5 --mechanics direct   # reduced scene
    .venv/bin/python bench/random_scale.py --mesh-only --ranks 1              # meshing alone
    mpirun -n 2 .venv/bin/python bench/random_scale.py --child ...            # one run, JSON line
    .venv/bin/python bench/random_scale.py --iterations 3.6,4,5,6.35,8 --h 0.5  # Krylov series
    .venv/bin/python bench/random_scale.py --project A.log B.log …  # weak scaling, projection

Scene (default): penetrable monodisperse droplets in a cube L = 14 R at φ = 0.35, seed 0: 314
placed, 225 on the current-carrying backbone (the default ``mechanics_droplets: backbone``),
margin 1 R; mesh h = 0.2 R at the liquid metal, h_far = 2 R; potential of degree 2 (3.3 M dofs on
the LM submesh); λ_max = 1.5 in 5 steps, mechanics solver ``auto`` (MUMPS while it fits in memory).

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
STAGES = ("geometry", "mesh", "forms", "assembly", "factorisation", "solve", "extension",
          "lm_remesh", "electrostatics", "other", "total")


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
        # the Taylor–Hood mechanics space this mesh would carry: P2 vectors at vertices and
        # edge midpoints, a P1 pressure at vertices (the cluster pressures are a handful more)
        topo = ms.mesh.topology
        topo.create_entities(1)
        n_v, n_e = (topo.index_map(d).size_global for d in (0, 1))
        out = {"timings": timings, "dofs": {"mechanics": 3 * (n_v + n_e) + n_v},
               "cells": topo.index_map(3).size_global, "n_droplets": scene.n_droplets}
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


#: what a projected cluster run is sized by: the largest memory per rank a cluster node offers
#: per core, and the load steps of the job (λ 1 → 1.5 in steps of 0.1, as measured)
NODE_MB_PER_CORE = 4000.0
PROJECT_STEPS = 5


def raw_runs(paths: list[str]) -> list[dict]:
    """The runs of earlier invocations of this script: the ``raw:`` lines of their output."""
    runs = []
    for path in paths:
        with open(path) as fh:
            runs += [json.loads(ln.split("raw:", 1)[1]) for ln in fh
                     if ln.lstrip().startswith("raw:")]
    return runs


def per_newton(run: dict) -> dict:
    """One solved run reduced to what weak scaling compares: mechanics dofs per rank, mechanics
    seconds (Jacobian assembly + factorisation or preconditioner set-up + solves) per Newton
    iteration and per load step, seconds of the liquid-metal extension per load step, Krylov
    iterations per Newton iteration, and the peak memory of the largest rank. The load step is
    the unit that compares solvers: MUMPS keeps its factors over several cheap Newton iterations,
    the Krylov solver needs fewer, dearer ones."""
    t, newton = run["timings"], run["newton"]
    n_newton, steps = sum(newton), len(newton)
    mech = sum(t.get(k, 0.0) for k in ("assembly", "factorisation", "solve"))
    return {"ranks": run["ranks"], "solver": run.get("solver"), "dofs": run["dofs"]["mechanics"],
            "per_rank": run["dofs"]["mechanics"] / run["ranks"], "droplets": run["n_droplets"],
            "newton": n_newton, "steps": steps, "s_newton": mech / n_newton, "s_step": mech / steps,
            "s_extension": t.get("extension", 0.0) / steps,
            "krylov": sum(run.get("krylov") or [0]) / n_newton,
            "s_krylov": mech / max(1, sum(run.get("krylov") or [0])), "mb": max(run["memory_mb"])}


def _power_fit(x, y):
    """y = a·x^b by least squares in log–log (two points: through both)."""
    import numpy as np

    b, log_a = np.polyfit(np.log(x), np.log(y), 1)
    return float(np.exp(log_a)), float(b)


def fit(solved: list[dict], solver: str) -> dict | None:
    """The cost laws of one solver from the runs reduced by :func:`per_newton`: mechanics s per
    load step a·m^b, extension s per step ae·m^be and peak MB per rank am·m^bm through the
    1-rank runs; the growth of that memory and the efficiency of one doubling of the ranks (the
    1-rank law over the measured 2-rank value, at the dofs per rank of the 2-rank runs within the
    1-rank runs' range); Newton iterations per load step; the 1-rank range of dofs per rank.
    None without two 1-rank runs and a 2-rank run."""
    import numpy as np

    every = [r for r in solved if r["solver"] == solver]
    one = [r for r in every if r["ranks"] == 1]
    two = [r for r in every if r["ranks"] == 2]
    if len(one) < 2 or not two:
        return None
    # the weak-scaling partners: 2-rank runs within the 1-rank runs' range of dofs per rank
    # (below it a 2-rank run measures strong scaling of a small problem, not weak scaling)
    lo1, hi1 = min(r["per_rank"] for r in one), max(r["per_rank"] for r in one)
    two = [r for r in two if lo1 * 0.95 <= r["per_rank"] <= hi1 * 1.05] or two
    a, b = _power_fit([r["per_rank"] for r in one], [r["s_step"] for r in one])
    ae, be = _power_fit([r["per_rank"] for r in one], [r["s_extension"] for r in one])
    am, bm = _power_fit([r["per_rank"] for r in one], [r["mb"] for r in one])
    # memory per rank at fixed dofs per rank: MUMPS's factors grow with the whole problem (fill
    # like n^{4/3}: 2^{1/3} = 1.26 per doubling), so the measured growth compounds; a Krylov
    # solver's memory per rank does not grow, and the measured step from 1 to 2 ranks (ghosts,
    # communication buffers) is taken once
    grow = float(np.mean([r["mb"] / (am * r["per_rank"] ** bm) for r in two]))
    eff = float(np.mean([a * r["per_rank"] ** b / r["s_step"] for r in two]))
    model = {}
    if solver == "iterative":  # a Krylov solver: its cost per iteration, too
        ak, bk = _power_fit([r["per_rank"] for r in one], [r["s_krylov"] for r in one])
        model = {"ak": ak, "bk": bk,
                 "eff_flat": float(np.mean([ak * r["per_rank"] ** bk / r["s_krylov"]
                                            for r in two])),
                 "krylov_step": max(r["krylov"] * r["newton"] / r["steps"] for r in every)}
    return {**model, "a": a, "b": b, "ae": ae, "be": be, "am": am, "bm": bm, "grow": grow,
            "compound": solver == "direct", "eff": eff,
            "per_step": float(np.mean([r["newton"] / r["steps"] for r in every])),
            "lo": lo1, "hi": hi1}


def plan(model: dict, n: float, ref: dict) -> dict:
    """Ranks, memory and hours of a run of n mechanics dofs under ``model`` (see project());
    ``ref`` is the mesh-only run the meshing time and rank-0 memory are scaled from."""
    def mb(k):
        grow = model["grow"] ** k if model.get("compound") else model["grow"] ** min(k, 1)
        return model["am"] * (n / 2 ** k) ** model["bm"] * grow

    k = 0
    while n / 2 ** k > model["hi"]:  # into the measured range of dofs per rank
        k += 1
    while mb(k) > NODE_MB_PER_CORE and n / 2 ** (k + 1) >= model["lo"]:  # and no further
        k += 1
    m = n / 2 ** k
    slow = model["eff"] ** k
    newton = PROJECT_STEPS * model["a"] * m ** model["b"] / slow
    ext = PROJECT_STEPS * model["ae"] * m ** model["be"] / slow
    scale = n / ref["dofs"]["mechanics"]
    t_mesh = ref["timings"]["mesh"] * scale
    wall = (t_mesh + newton + ext) / 3600
    out = {"ranks": 2 ** k, "per_rank": m, "mb": mb(k), "fits": mb(k) <= NODE_MB_PER_CORE,
           "mesh_mb": max(ref["memory_mb"]) * scale, "mesh_h": t_mesh / 3600,
           "mechanics_h": (newton + ext) / 3600, "wall_h": wall, "core_h": wall * 2 ** k}
    if "ak" in model:  # the Krylov count held at its largest measured value instead
        flat = (PROJECT_STEPS * model["krylov_step"] * model["ak"] * m ** model["bk"]
                / model["eff_flat"] ** k)
        out["wall_h_flat"] = (t_mesh + flat + ext) / 3600
    return out


def project(args) -> int:
    """Weak-scaling table of solved runs (``--project LOG …``: outputs of this script) and the
    projected cluster runs built on it.

    Per solver, the 1-rank runs give the mechanics cost of a load step and the extension's as
    power laws of the dofs per rank, s(m) = a·m^b; each 2-rank run, set against that law at its
    own dofs per rank, gives the weak-scaling efficiency e = s₁(m)/s₂(m) of one doubling. A
    target of n mechanics dofs is given P = 2^k ranks, the fewest whose dofs per rank are within
    the 1-rank runs' range and whose projected memory per rank (the same kind of law, with the
    measured growth from 1 to 2 ranks: compounded per doubling for MUMPS, whose fill grows with
    the whole problem, once for the Krylov solver) fits ``NODE_MB_PER_CORE``; where no such P
    exists it is the most ranks within the range, and the memory is marked "(over)": such a run
    needs nodes with more memory per rank, fewer ranks per node (:func:`fit`, :func:`plan`).
    Its wall time is

        T = T_mesh + S·(s(n/P) + s_ext(n/P))/e^k,

    with S = ``PROJECT_STEPS`` load steps (each of the measured Newton iterations per step) and
    T_mesh the serial meshing (gmsh on rank 0) scaled from the measured mesh-only run by dofs.
    In weak scaling the problem grows with the ranks, so e holds two things: the parallel
    efficiency and, for the Krylov solver, the growth of its iteration count with the cube. For
    that solver a second column holds the count at its largest measured value instead (cost per
    Krylov iteration, with the efficiency of a doubling at a fixed count): the two bracket the
    projection if the count stops growing, as it does on the finer-featured meshes. Carrying the
    1 → 2 rank efficiency through every doubling is the assumption that sets the error of the
    projection: on a cluster the first doublings share a node's memory bandwidth as here, later
    ones add network latency instead."""
    runs = raw_runs(args.project)
    solved = [per_newton(r) for r in runs if r.get("newton")]
    meshed = [r for r in runs if not r.get("newton") and "mesh" in r["timings"]]
    if not solved:
        raise SystemExit("random_scale --project: no solved runs (raw: lines with Newton counts)")
    print("\nWeak scaling: mechanics seconds per load step against mechanics dofs per rank\n")
    print("| solver | ranks | backbone droplets | mechanics dofs | dofs per rank | Newton its "
          "(steps) | Krylov its per Newton it | s per Newton it | mechanics s per step | "
          "extension s per step | peak MB per rank |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(solved, key=lambda r: (r["solver"] or "", r["per_rank"], r["ranks"])):
        print(f"| {r['solver']} | {r['ranks']} | {r['droplets']} | {r['dofs']:,} | "
              f"{r['per_rank']:,.0f} | {r['newton']} ({r['steps']}) | {r['krylov']:.0f} | "
              f"{r['s_newton']:.2f} | {r['s_step']:.1f} | {r['s_extension']:.1f} | "
              f"{r['mb']:,.0f} |")
    if args.figure:
        weak_figure(solved, args.figure)
        print(f"\nfigure: {args.figure}")
    if not meshed:
        raise SystemExit("random_scale --project: no mesh-only run among the logs (the targets "
                         "are sized from one: --mesh-only --ranks 1 at the target's h)")
    ref = max(meshed, key=lambda r: r["cells"])
    per_droplet = ref["dofs"]["mechanics"] / ref["n_droplets"]
    targets = [(int(d), int(d) * per_droplet) for d in args.targets.split(",")]
    print()
    for solver in sorted({r["solver"] for r in solved}):
        model = fit(solved, solver)
        if model is None:
            print(f"{solver}: needs two 1-rank runs and a 2-rank run to project; skipped")
            continue
        print(f"{solver}: mechanics s per load step = {model['a']:.3g}·m^{model['b']:.2f}, "
              f"extension s per step = {model['ae']:.3g}·m^{model['be']:.2f}, peak MB per rank = "
              f"{model['am']:.3g}·m^{model['bm']:.2f} × {model['grow']:.2f} per doubling "
              f"(m: dofs per rank, measured "
              f"{model['lo']:,.0f}–{model['hi']:,.0f}); weak-scaling efficiency per doubling "
              f"{model['eff']:.0%}; {model['per_step']:.1f} Newton its per step")
        if "ak" in model:
            print(f"{solver}: s per Krylov iteration = {model['ak']:.3g}·m^{model['bk']:.2f}, "
                  f"efficiency per doubling at a fixed count {model['eff_flat']:.0%}; largest "
                  f"measured count {model['krylov_step']:.0f} Krylov its per load step")
        flat = "ak" in model
        print("\n| target | mechanics dofs | ranks | dofs per rank | memory per rank MB | "
              "rank 0 meshing MB | mesh (rank 0) h | mechanics h | wall h | core-hours |"
              + (" wall h, Krylov count flat |" if flat else ""))
        print("|---|---|---|---|---|---|---|---|---|---|" + ("---|" if flat else ""))
        for droplets, n in targets:
            p = plan(model, n, ref)
            over = "" if p["fits"] else " (over)"
            print(f"| {droplets} backbone droplets | {n:,.0f} | {p['ranks']} | "
                  f"{p['per_rank']:,.0f} | {p['mb']:,.0f}{over} | {p['mesh_mb']:,.0f} | "
                  f"{p['mesh_h']:.2f} | "
                  f"{p['mechanics_h']:.2f} | {p['wall_h']:.2f} | {p['core_h']:,.0f} |"
                  + (f" {p['wall_h_flat']:.2f} |" if flat else ""))
        print()
    print(f"Targets sized from the mesh-only run of {ref['n_droplets']} backbone droplets: "
          f"{ref['cells']:,} cells, {ref['dofs']['mechanics']:,} mechanics dofs "
          f"({per_droplet:,.0f} per droplet, taken as proportional), meshed in "
          f"{ref['timings']['mesh']:.0f} s with {max(ref['memory_mb']):,.0f} MB on rank 0; gmsh "
          "meshes on rank 0 alone, so that rank needs the meshing memory at any rank count.")
    return 0


def weak_figure(solved: list[dict], path: str) -> None:
    """Mechanics seconds per load step against mechanics dofs per rank, one marker per rank
    count and one colour per solver, with the 1-rank power law of each solver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for colour, solver in zip(("C0", "C1", "C2"), sorted({r["solver"] for r in solved})):
        mine = [r for r in solved if r["solver"] == solver]
        for ranks, marker in ((1, "o"), (2, "s")):
            sel = [r for r in mine if r["ranks"] == ranks]
            ax.plot([r["per_rank"] for r in sel], [r["s_step"] for r in sel], marker,
                    color=colour, mfc="none" if ranks == 2 else colour,
                    label=f"{solver}, {ranks} rank{'s' if ranks > 1 else ''}")
        one = [r for r in mine if r["ranks"] == 1]
        if len(one) >= 2:
            a, b = _power_fit([r["per_rank"] for r in one], [r["s_step"] for r in one])
            m = np.geomspace(min(r["per_rank"] for r in mine), max(r["per_rank"] for r in mine))
            ax.plot(m, a * m ** b, "-", color=colour, lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("mechanics dofs per rank")
    ax.set_ylabel("mechanics s per load step (Δλ = 0.1)")
    ax.set_title("Weak scaling of the mechanics on random cubes", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    for name in ("neck_fillet", "feature_size", "rim_size"):
        if getattr(args, name) is not None:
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
    ap.add_argument("--project", nargs="+", metavar="LOG", help="weak-scaling table and cluster "
                    "projection from the output of earlier runs of this script (see project())")
    ap.add_argument("--figure", metavar="PNG", help="with --project: write the weak-scaling "
                    "figure here")
    ap.add_argument("--targets", default="225,1000", help="backbone droplet counts to project "
                    "(--project), comma-separated")
    args = ap.parse_args(argv)
    if args.project:
        return project(args)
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
