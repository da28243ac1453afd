"""Strong scaling: the same ≥ 500,000-dof scene on 1 and 2 MPI ranks, efficiency per stage.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/strong_scaling.py [--h H] [--repeat N]
    mpirun -n 2 .venv/bin/python bench/strong_scaling.py --child     # one measurement, JSON line

Scene (default): tetrahedral chain, k = 1.7, θ = 45°, n = 3 cells, λ_max = 1 (Ω0 only: the
pipeline builds no mechanics), potential of degree 2, mesh h = 0.095 R at the liquid metal
(h_far = 1 R; the scene's mirror plane z = 0 is used): about 0.54 M electrostatic dofs on the LM
submesh (0.48 M at h = 0.1 R), solved by CG + BoomerAMG. This is the part of a run that is meant to scale; the mechanics' MUMPS LU of a
Taylor–Hood system this size does not fit the budget of this machine (see RESULTS.md).

The parent process (no MPI in it) first runs one untimed warm-up on 1 rank at a coarse mesh (fills
the JIT cache, ~/.cache/fenics, so no run compiles forms), then alternates ``mpirun -n 1`` and
``mpirun -n 2`` runs of this script with ``--child`` (``--repeat`` pairs; the best time per stage
and rank count is kept) and prints, per stage of ``result.timings``, T1, T2 and the parallel
efficiency T1/(2·T2). Meshing is gmsh on rank 0 followed by the distribution of the mesh, so it
does not scale by construction. The 1-minute load average is printed before and after: the two
cores may be shared with other work. Because a shared machine slows the 2-rank run more than the
1-rank one, the CPU time summed over ranks is printed too ("work efficiency" CPU1/CPU2; a rank
spinning in MPI while it waits still counts, so it is a lower bound).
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

STAGES = ("geometry", "mesh", "forms", "electrostatics", "total")
#: PETSc events inside the electrostatics stage (max over ranks): AMG set-up, CG iterations
EVENTS = ("PCSetUp", "KSPSolve")


def spec_data(args) -> dict:
    return {"geometry": {"family": args.family, "k": 1.7, "theta": 45.0, "n": args.n},
            "loading": {"lambda_max": 1.0, "steps": 1},
            "mesh": {"h": args.h, "h_far": 1.0},
            "solver": {"electro_degree": 2}}


def child(args) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from mpi4py import MPI
    from petsc4py import PETSc

    from lmee_hpc.pipeline import run_scene
    from lmee_hpc.spec import SceneSpec

    comm = MPI.COMM_WORLD
    spec = SceneSpec.model_validate(spec_data(args))
    PETSc.Log.begin()
    comm.Barrier()
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_scene(spec, comm)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    cpu_sum = comm.allreduce(cpu, op=MPI.SUM)
    events = {k: comm.allreduce(float(PETSc.Log.Event(k).getPerfInfo()["time"]), op=MPI.MAX)
              for k in EVENTS}
    if comm.rank == 0:
        print(json.dumps({"ranks": comm.size, "timings": res.timings, "wall": wall,
                          "cpu_sum": cpu_sum, "events": events,
                          "dofs": res.dofs, "cells": res.cells, "omega0": res.omega0_dimless,
                          "fallbacks": res.checks.get("electro_direct_fallbacks"),
                          "memory_mb": res.memory_peak_mb}), flush=True)
    return 0


def load() -> str:
    """The 1-, 5- and 15-minute load averages (the machine may be shared)."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def launch(args, ranks: int, h: float | None = None) -> dict:
    mpirun = shutil.which("mpirun") or "mpirun"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = [mpirun, "-n", str(ranks), "--bind-to", "core", sys.executable, os.path.abspath(__file__),
           "--child", "--family", args.family, "--n", str(args.n), "--h", str(h or args.h)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.stderr.write(out.stdout + out.stderr)
        raise SystemExit(f"strong_scaling: the {ranks}-rank run failed ({out.returncode})")
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    return json.loads(lines[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help="one measurement on this communicator")
    ap.add_argument("--family", default="tetrahedral", choices=("tetrahedral", "diamond",
                                                                 "pentahedral"))
    ap.add_argument("--n", type=int, default=3, help="junction-to-junction cells (default 3)")
    ap.add_argument("--h", type=float, default=0.095, help="element size at the LM, in R")
    ap.add_argument("--repeat", type=int, default=2, help="pairs of 1- and 2-rank runs")
    args = ap.parse_args(argv)
    if args.child:
        return child(args)

    print(f"strong scaling: {args.family} k = 1.7, θ = 45°, n = {args.n}, λ_max = 1, "
          f"electro_degree 2, h = {args.h:g} R, h_far = 1 R; Python {platform.python_version()}, "
          f"OPENBLAS_NUM_THREADS=1, mpirun --bind-to core; load average before: {load()}",
          flush=True)
    launch(args, 1, h=max(args.h, 0.5))  # warm-up: fills the JIT cache
    runs: dict[int, list[dict]] = {1: [], 2: []}
    for i in range(args.repeat):
        for ranks in (1, 2):
            r = launch(args, ranks)
            runs[ranks].append(r)
            print(f"  run {i + 1}/{args.repeat}, {ranks} rank(s): total "
                  f"{r['timings']['total']:.1f} s, electrostatics "
                  f"{r['timings'].get('electrostatics', 0.0):.1f} s, load {load()}", flush=True)
    best = {n: {k: min(r["timings"].get(k, 0.0) for r in rs) for k in STAGES}
            for n, rs in runs.items()}
    for n, rs in runs.items():
        best[n].update({k: min(r["events"][k] for r in rs) for k in EVENTS})
    for n, rs in runs.items():
        best[n]["other"] = min(r["timings"]["total"] - sum(v for k, v in r["timings"].items()
                                                             if k != "total") for r in rs)
    cpu = {n: min(r["cpu_sum"] for r in rs) for n, rs in runs.items()}
    r1 = runs[1][0]
    print(f"electrostatics dofs {r1['dofs']['electrostatics']:,}, cells {r1['cells']:,}, Ω0·σR "
          f"{r1['omega0']:.8g} (1 rank) / {runs[2][0]['omega0']:.8g} (2 ranks), peak memory "
          f"{max(r['memory_mb'] for r in runs[1]):.0f} / {max(r['memory_mb'] for r in runs[2]):.0f}"
          f" MB per rank; load average after: {load()}")
    header = ("stage", "T1 [s]", "T2 [s]", "speed-up", "efficiency T1/(2·T2)")
    rows = []
    labels = {"PCSetUp": "  of it PCSetUp (AMG set-up)", "KSPSolve": "  of it KSPSolve (CG)"}
    for k in (*STAGES[:-1], *EVENTS, "other", "total"):
        t1, t2 = best[1][k], best[2][k]
        rows.append((labels.get(k, k), f"{t1:.2f}", f"{t2:.2f}", f"{t1 / t2:.2f}" if t2 > 0 else "-",
                     f"{100 * t1 / (2 * t2):.0f} %" if t2 > 1e-3 else "-"))
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    fmt = lambda row: "  ".join(c.ljust(w) if i == 0 else c.rjust(w)  # noqa: E731
                                for i, (c, w) in enumerate(zip(row, widths)))
    print("\n".join([fmt(header), fmt(["-" * w for w in widths]), *map(fmt, rows)]))
    print(f"CPU time of the whole run summed over ranks: {cpu[1]:.1f} s (1 rank), {cpu[2]:.1f} s "
          f"(2 ranks): work efficiency {100 * cpu[1] / cpu[2]:.0f} % (a rank that spins in MPI "
          "while it waits counts that as work: a lower bound)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
