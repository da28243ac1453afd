"""Solver cost of the reference scene, stage by stage.

    .venv/bin/python bench/reference_scene.py [--h H] [--steps N] [--lambda-max L] [--fillet RHO]
    mpirun -n 2 .venv/bin/python bench/reference_scene.py       # same scene on 2 ranks

Reference scene: linear chain, k = 1.7, n = 4 links (five droplets), fluid-cavity liquid metal,
λ from 1 to 2 in 10 steps, default mesh (h = 0.3 R at the LM surface, h_far = 1 R). It goes
through :func:`lmee_hpc.pipeline.run_scene` twice in one process: the first run compiles the forms
(or loads them from the JIT cache, ~/.cache/fenics) and warms the process, the second shows the
cost with everything warm. Both are reported.

Printed per run: dofs (mechanics, electrostatics), cells, Newton iterations per load step,
seconds per stage from ``result.timings`` and the electrostatics share of the total. A failed run
(a typed :class:`lmee_hpc.errors.LmeeError`) prints its failure class, message and the λ reached,
and the script exits with status 1. Set OPENBLAS_NUM_THREADS=1 (one BLAS thread per MPI rank).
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

from lmee_hpc.errors import LmeeError  # noqa: E402
from lmee_hpc.pipeline import run_scene  # noqa: E402
from lmee_hpc.spec import SceneSpec  # noqa: E402

STAGES = ("geometry", "mesh", "forms", "assembly", "factorisation", "solve", "extension",
          "electrostatics",
          "io", "total")


def scene_spec(h: float | None, steps: int, lambda_max: float, fillet: float | None = None
               ) -> SceneSpec:
    data = {"geometry": {"family": "linear", "k": 1.7, "n": 4},
            "loading": {"lambda_max": lambda_max, "steps": steps}, "mesh": {}}
    if h is not None:
        data["mesh"]["h"] = h
    if fillet is not None:
        data["mesh"]["neck_fillet"] = fillet
    return SceneSpec.model_validate(data)


def run_once(spec: SceneSpec, comm, label: str, say) -> tuple[object | None, str]:
    ld = spec.loading
    reached = {"lam": 1.0, "step": 0}

    def progress(i, n, lam):
        reached.update(lam=lam, step=i)
        say(f"  [{label}] step {i}/{n} λ = {lam:.4f}")

    t0 = time.perf_counter()
    try:
        res = run_scene(spec, comm, progress=progress)
    except LmeeError as exc:
        step = reached["step"] + 1
        target = 1.0 + (ld.lambda_max - 1.0) * step / ld.steps
        where = f", stepper at λ = {exc.context['lam']:.6g}" if "lam" in exc.context else ""
        say(f"  [{label}] FAILED {exc.failure_class}: {exc.message}")
        say(f"  [{label}] λ reached: {reached['lam']:.6g} (last completed step "
            f"{reached['step']}/{ld.steps}); failed in step {step} towards λ = {target:.6g}"
            f"{where}; after {time.perf_counter() - t0:.1f} s")
        return None, exc.failure_class
    return res, ""


def table(results: dict[str, object]) -> str:
    labels = list(results)
    rows = []
    first = next(iter(results.values()))
    rows.append(("mechanics dofs", *[f"{r.dofs['mechanics']:,}" for r in results.values()]))
    rows.append(("electrostatics dofs", *[f"{r.dofs['electrostatics']:,}" for r in results.values()]))
    rows.append(("cells", *[f"{r.cells:,}" for r in results.values()]))
    rows.append(("mirror planes", *[",".join(r.symmetry) or "none" for r in results.values()]))
    rows.append(("ranks", *[str(r.ranks) for r in results.values()]))
    rows.append(("Newton its / step", *[" ".join(str(s.newton_iterations) for s in r.steps)
                                        for r in results.values()]))
    rows.append(("cut-backs (total)", *[str(sum(s.cutbacks for s in r.steps))
                                        for r in results.values()]))
    rows.append(("electrostatics solver", *[r.solver_options.get("electrostatics", "")
                                            for r in results.values()]))
    rows.append(("CG its / step", *[" ".join(str(s.electro_iterations) for s in r.steps)
                                    if r.solver_options.get("electrostatics") == "cg+boomeramg"
                                    else "–" for r in results.values()]))
    for key in STAGES:
        rows.append((f"t {key} [s]", *[f"{r.timings.get(key, 0.0):.2f}" for r in results.values()]))
    other = [r.timings["total"] - sum(v for k, v in r.timings.items() if k != "total")
             for r in results.values()]
    rows.append(("t other [s]", *[f"{o:.2f}" for o in other]))
    rows.append(("electrostatics share", *[
        f"{100 * r.timings.get('electrostatics', 0.0) / r.timings['total']:.1f} %"
        for r in results.values()]))
    rows.append(("peak memory [MB]", *[f"{r.memory_peak_mb:.0f}" for r in results.values()]))
    rows.append(("Ω0 [ohm]", *[f"{r.omega0:.6g}" for r in results.values()]))
    rows.append(("G", *[f"{r.gauge_factor:.10f}" for r in results.values()]))
    rows.append((f"ΔΩ/Ω0 at λ = {first.lambda_max:g}",
                 *[f"{r.dR_at_lambda_max:.5f}" for r in results.values()]))
    header = ("", *labels)
    widths = [max(len(str(row[i])) for row in [header, *rows]) for i in range(len(header))]
    fmt = lambda row: "  ".join(str(c).ljust(w) if i == 0 else str(c).rjust(w)  # noqa: E731
                                for i, (c, w) in enumerate(zip(row, widths)))
    return "\n".join([fmt(header), fmt(tuple("-" * w for w in widths)), *map(fmt, rows)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=None,
                    help="element size at the LM surface, in R (default: the spec default)")
    ap.add_argument("--steps", type=int, default=10, help="load steps (default 10)")
    ap.add_argument("--lambda-max", type=float, default=2.0, help="final stretch (default 2)")
    ap.add_argument("--fillet", type=float, default=None,
                    help="mesh.neck_fillet: radius of the neck rims, in R (default: the spec default, "
                         "0.15; 0 for sharp necks)")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    say = (lambda s: print(s, flush=True)) if comm.rank == 0 else (lambda s: None)

    spec = scene_spec(args.h, args.steps, args.lambda_max, args.fillet)
    import dolfinx
    say(f"reference scene: linear k = 1.7, n = 4, λ 1 → {args.lambda_max:g} in {args.steps} "
        f"steps, h = {spec.mesh.h:g} R, h_far = {spec.mesh.h_far:g} R, neck fillet "
        f"{spec.mesh.neck_fillet:g} R, "
        f"{spec.material.lm_model}; {comm.size} rank(s), DOLFINx {dolfinx.__version__}, "
        f"Python {platform.python_version()}, OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS')}")
    results = {}
    for label in ("run 1 (first)", "run 2 (repeat)"):
        res, failure = run_once(spec, comm, label, say)
        if res is None:
            if results:
                say(table(results))
            return 1
        results[label] = res
    say(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
