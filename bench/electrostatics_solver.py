"""Electrostatics: MUMPS Cholesky against CG + BoomerAMG, by problem size.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/electrostatics_solver.py [--h 0.4 0.3 ...]

Scene: the reference chain (linear, k = 1.7, n = 4, default rims), undeformed, potential of
degree 2 on the liquid-metal submesh, at a series of mesh sizes h. For each size and solver,
one :meth:`Electrostatics.resistance` (assembly of the stiffness, the solve, the energy) is
timed, best of ``--repeat``; the first call of each is untimed (it compiles or loads the forms
and, for MUMPS, makes the symbolic analysis that later calls reuse). Printed per size: potential
dofs, the two times, their ratio and the relative difference of the resistances. The ratio is
what ``solver.electrostatics: auto`` rests on (direct below
:data:`lmee_hpc.physics.electrostatics.AUTO_ITERATIVE_DOFS`).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from mpi4py import MPI  # noqa: E402

from lmee_hpc.geometry import build_scene  # noqa: E402
from lmee_hpc.mesh import build_mesh  # noqa: E402
from lmee_hpc.physics.electrostatics import AUTO_ITERATIVE_DOFS, Electrostatics  # noqa: E402
from lmee_hpc.spec import SceneSpec  # noqa: E402


def timed(es: Electrostatics, repeat: int) -> tuple[float, float]:
    omega = es.resistance()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        omega = es.resistance()
        best = min(best, time.perf_counter() - t0)
    return best, omega


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.4, 0.3, 0.2, 0.15, 0.12, 0.1])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    if comm.rank == 0:
        print(f"# {platform.node()}, {comm.size} rank(s), auto threshold {AUTO_ITERATIVE_DOFS} "
              "dofs")
        print(f"{'h':>6} {'dofs':>9} {'direct [s]':>11} {'CG+AMG [s]':>11} {'AMG/direct':>11} "
              f"{'|ΔΩ|/Ω':>9}")
    for h in args.h:
        spec = SceneSpec.model_validate({"geometry": {"family": "linear", "k": 1.7, "n": 4},
                                         "loading": {"lambda_max": 1.0, "steps": 1},
                                         "mesh": {"h": h}})
        ms = build_mesh(build_scene(spec.geometry), spec.mesh, comm)
        row = {}
        for kind in ("direct", "iterative"):
            es = Electrostatics(ms, None, solver=kind)
            row[kind] = timed(es, args.repeat)
            dofs = es.dofs
            es.destroy()
        (td, od), (ti, oi) = row["direct"], row["iterative"]
        if comm.rank == 0:
            print(f"{h:6.3f} {dofs:9d} {td:11.4f} {ti:11.4f} {ti / td:11.2f} "
                  f"{abs(od - oi) / oi:9.1e}", flush=True)


if __name__ == "__main__":
    main()
