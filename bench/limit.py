"""Limit benchmark: the share of a mid-size run's wall time spent in PETSc's linear algebra.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/limit.py [--lambda-max 1.3] [--steps 3] [--h H]

Scene: the reference scene of bench/reference_scene.py (linear chain, k = 1.7, n = 4, fluid-cavity
liquid metal, default mesh, both mirror planes), λ 1 → 1.3 in 3 load steps, one rank. It goes
through :func:`lmee_hpc.pipeline.run_scene` twice in one process ("first" also loads the compiled
forms from the JIT cache, "repeat" is warm); both are reported.

Linear algebra is read from PETSc's own log (``PETSc.Log.begin()``; per run, the difference of
each event's ``getPerfInfo()["time"]`` before and after):

* ``PCSetUp`` — MUMPS analysis + numerical factorisation (mechanics; electrostatic fallback) and
  BoomerAMG set-up (electrostatics); of it ``MatLUFactorSym`` and ``MatLUFactorNum``;
* ``KSPSolve`` — MUMPS triangular solves (``MatSolve``) and the CG iterations;
* ``KSPSetUp``.

PETSc calls ``PCSetUp`` after closing the ``KSPSetUp`` event and ``KSPSetUp`` before opening the
``KSPSolve`` event, so these three do not overlap and add up (checked with PETSc's nested log,
``-log_view :file.xml:ascii_xml``, on PETSc 3.18 and 3.22). Everything else is the rest of
``result.timings["total"]``: assembly (DOLFINx kernels + PETSc matrix assembly, whose own events
``MatAssemblyBegin/End``, ``MatZeroEntries``, ``MatZeroRows``, ``MatAXPY`` are shown), form
compilation, meshing, the electrostatic stage outside its solves, I/O and Python (stepping,
predictor, diagnostics, set-up of spaces and boundary conditions).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

from lmee_hpc.pipeline import run_scene  # noqa: E402
from lmee_hpc.spec import SceneSpec  # noqa: E402

LINEAR_ALGEBRA = ("PCSetUp", "KSPSolve", "KSPSetUp")
DETAIL = ("MatLUFactorSym", "MatLUFactorNum", "MatSolve")
ASSEMBLY = ("MatAssemblyBegin", "MatAssemblyEnd", "MatZeroEntries", "MatZeroRows", "MatAXPY")


def event_times(names) -> dict[str, float]:
    """Cumulative seconds of each PETSc event on this rank (0 for an event never registered)."""
    out = {}
    for name in names:
        try:
            out[name] = float(PETSc.Log.Event(name).getPerfInfo()["time"])
        except Exception:  # noqa: BLE001  (unknown in this PETSc: not logged)
            out[name] = 0.0
    return out


def scene_spec(h: float | None, steps: int, lambda_max: float) -> SceneSpec:
    data = {"geometry": {"family": "linear", "k": 1.7, "n": 4},
            "loading": {"lambda_max": lambda_max, "steps": steps}}
    if h is not None:
        data["mesh"] = {"h": h}
    return SceneSpec.model_validate(data)


def measured_run(spec, comm):
    names = LINEAR_ALGEBRA + DETAIL + ASSEMBLY
    before = event_times(names)
    res = run_scene(spec, comm)
    after = event_times(names)
    ev = {k: comm.allreduce(after[k] - before[k], op=MPI.MAX) for k in names}
    return res, ev


def rows_for(res, ev) -> list[tuple[str, float]]:
    """(label, seconds) rows; shares are of result.timings["total"]."""
    t = res.timings
    total = t["total"]
    la = sum(ev[k] for k in LINEAR_ALGEBRA)
    mech_la = t.get("factorisation", 0.0) + t.get("solve", 0.0)  # around ksp.setUp/solve
    es_la = max(la - mech_la, 0.0)  # the electrostatic solves (CG + AMG, MUMPS fallback)
    es_rest = max(t.get("electrostatics", 0.0) - es_la, 0.0)
    named = (t.get("geometry", 0.0) + t.get("mesh", 0.0) + t.get("forms", 0.0)
             + t.get("assembly", 0.0) + es_rest + t.get("io", 0.0))
    return [
        ("linear algebra (PETSc)", la),
        ("  PCSetUp (LU factorisation, AMG set-up)", ev["PCSetUp"]),
        ("    MatLUFactorSym (MUMPS analysis)", ev["MatLUFactorSym"]),
        ("    MatLUFactorNum (MUMPS factorisation)", ev["MatLUFactorNum"]),
        ("  KSPSolve (LU solves, CG)", ev["KSPSolve"]),
        ("    MatSolve (MUMPS triangular solves)", ev["MatSolve"]),
        ("  KSPSetUp", ev["KSPSetUp"]),
        ("  of it: electrostatics (CG + AMG)", es_la),
        ("everything else", total - la),
        ("  assembly (lmee timings)", t.get("assembly", 0.0)),
        ("    PETSc Mat assembly/zeroing events", sum(ev[k] for k in ASSEMBLY)),
        ("  electrostatics outside its solves", es_rest),
        ("  mesh (gmsh + distribution)", t.get("mesh", 0.0)),
        ("  forms (compile/load + spaces)", t.get("forms", 0.0)),
        ("  geometry", t.get("geometry", 0.0)),
        ("  io", t.get("io", 0.0)),
        ("  Python, set-up, diagnostics (rest)", total - la - named),
        ("total (run_scene)", total),
    ]


def table(results: dict[str, tuple]) -> str:
    labels = list(results)
    per = {lab: rows_for(*results[lab]) for lab in labels}
    first = per[labels[0]]
    header = ["", *[f"{lab} [s]" for lab in labels], *[f"{lab} share" for lab in labels]]
    body = []
    for i, (name, _) in enumerate(first):
        vals = [per[lab][i][1] for lab in labels]
        totals = [results[lab][0].timings["total"] for lab in labels]
        body.append([name, *[f"{v:.2f}" for v in vals],
                     *[f"{100 * v / tot:.1f} %" for v, tot in zip(vals, totals)]])
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    fmt = lambda row: "  ".join(c.ljust(w) if i == 0 else c.rjust(w)  # noqa: E731
                                for i, (c, w) in enumerate(zip(row, widths)))
    return "\n".join(ln.rstrip() for ln in [fmt(header), fmt(["-" * w for w in widths]),
                                              *map(fmt, body)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=None, help="element size at the LM, in R")
    ap.add_argument("--steps", type=int, default=3, help="load steps (default 3)")
    ap.add_argument("--lambda-max", type=float, default=1.3, help="final stretch (default 1.3)")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    say = (lambda s: print(s, flush=True)) if comm.rank == 0 else (lambda s: None)
    PETSc.Log.begin()
    spec = scene_spec(args.h, args.steps, args.lambda_max)
    import dolfinx
    say(f"limit: reference scene (linear k = 1.7, n = 4, fluid_cavity), λ 1 → "
        f"{args.lambda_max:g} in {args.steps} steps, h = {spec.mesh.h:g} R; {comm.size} rank(s), "
        f"DOLFINx {dolfinx.__version__}, PETSc "
        f"{'.'.join(map(str, PETSc.Sys.getVersion()))}, Python {platform.python_version()}, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    results = {}
    for label in ("first", "repeat"):
        t0 = time.perf_counter()
        results[label] = measured_run(spec, comm)
        say(f"  [{label}] {time.perf_counter() - t0:.1f} s")
    res = results["repeat"][0]
    say(f"mechanics dofs {res.dofs['mechanics']:,}, electrostatics dofs "
        f"{res.dofs['electrostatics']:,}, Newton its / step "
        f"{' '.join(str(s.newton_iterations) for s in res.steps)}, CG its / step "
        f"{' '.join(str(s.electro_iterations) for s in res.steps)}")
    say(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
