"""Validation of the error estimators against exact values and a much finer reference solution.

    nice -n 10 .venv/bin/python bench/accuracy_validation.py cylinder linear [--json out.json]

For each named scene, the nested levels 0 … N−1 (the level-0 gmsh mesh refined ``i`` times,
:mod:`lmee_hpc.mesh.refine`) are solved with :func:`lmee_hpc.pipeline.run_scene`. The reference
is the exact value where there is one (the cylinder: Ω0 = L/(σπr²), ΔΩ/Ω0 = λ² − 1, G = 2) and
otherwise the finest level N−1, which is 4× finer than level N−3: only levels at least 4×
coarser than the reference are validated against it, so the reference's own error (1/16 of
theirs at order 2) does not decide the comparison. For every quantity (Ω0, ΔΩ/Ω0 at λ_max, G)
and validated level the table gives the estimate of each method — the two-level nested
estimate with the assumed order p = 2 from levels (i, i+1), and Richardson with the observed
order from (i, i+1, i+2) when those are all coarser than the reference — the true error
|f_i − f_ref|, and the ratio estimate / true error (1 = exact; the aim is 1/3 … 3).

Printed: per level dofs, wall and CPU seconds, start-up (form) seconds; then the table as
Markdown. ``--json`` also writes every number. The scenes are the accuracy jobs' (jobs/accuracy-
*.yaml) reference scenes on their nested base meshes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from mpi4py import MPI  # noqa: E402

from lmee_hpc.errorest import FORMAL_ORDER, richardson  # noqa: E402
from lmee_hpc.pipeline import run_scene  # noqa: E402
from lmee_hpc.spec import SceneSpec  # noqa: E402

LOADING = {"lambda_max": 1.2, "steps": 2}
#: name → (scene without mesh.refine, levels to solve, exact values or None)
SCENES = {
    "cylinder": ({"geometry": {"family": "cylinder", "r": 0.5, "length": 6.0},
                  "mesh": {"h": 0.6, "h_far": 2.0, "order": 2}}, 3,
                 {"omega0": 6.0 / (math.pi * 0.25), "dR_at_lambda_max": 1.2 ** 2 - 1.0,
                  "gauge_factor": 2.0}),
    "cylinder-p1": ({"geometry": {"family": "cylinder", "r": 0.5, "length": 6.0},
                     "mesh": {"h": 0.6, "h_far": 2.0, "order": 1}}, 3,
                    {"omega0": 6.0 / (math.pi * 0.25), "dR_at_lambda_max": 1.2 ** 2 - 1.0,
                     "gauge_factor": 2.0}),
    "linear": ({"geometry": {"family": "linear", "k": 1.7, "n": 1},
                "mesh": {"h": 1.0, "h_far": 2.0, "order": 2, "neck_fillet": 0.15}}, 3, None),
    "sawtooth": ({"geometry": {"family": "sawtooth", "k": 1.7, "theta": 40.0, "n": 1},
                  "mesh": {"h": 1.0, "h_far": 2.0, "order": 2, "neck_fillet": 0.15}}, 3, None),
}
QUANTITIES = ("omega0", "dR_at_lambda_max", "gauge_factor")


def level_spec(scene: dict, level: int) -> SceneSpec:
    doc = json.loads(json.dumps(scene))
    doc["mesh"]["refine"] = level
    doc["loading"] = dict(LOADING)
    doc.setdefault("solver", {})["mechanics"] = "direct"
    return SceneSpec.model_validate(doc)


def solve(name: str, say) -> dict:
    scene, n, exact = SCENES[name]
    levels = []
    for i in range(n):
        spec = level_spec(scene, i)
        t0, c0 = time.perf_counter(), time.process_time()
        r = run_scene(spec, MPI.COMM_WORLD)
        lv = {"level": i, "h": spec.mesh.h_effective, "dofs": sum(r.dofs.values()),
              "cells": r.cells, "wall_s": time.perf_counter() - t0,
              "cpu_s": time.process_time() - c0, "startup_s": r.timings.get("forms", 0.0),
              **{q: float(getattr(r, q if q != "omega0" else "omega0_dimless")) for q in QUANTITIES}}
        levels.append(lv)
        say(f"{name} L{i}: h = {lv['h']:.4g} R, {lv['cells']} cells, {lv['dofs']} dofs, "
            f"{lv['wall_s']:.1f} s wall, {lv['cpu_s']:.1f} s CPU, start-up {lv['startup_s']:.2f} s; "
            + ", ".join(f"{q} = {lv[q]:.8g}" for q in QUANTITIES))
    return {"name": name, "scene": scene, "loading": LOADING, "levels": levels, "exact": exact}


def table(study: dict) -> list[dict]:
    """Rows (quantity, level, method, estimate, true error, ratio)."""
    lv, exact = study["levels"], study["exact"]
    n = len(lv)
    rows = []
    for q in QUANTITIES:
        f = [x[q] for x in lv]
        h = [x["h"] for x in lv]
        ref = exact[q] if exact else f[-1]
        last = n - 1 if exact else n - 2  # levels ≥ 4× coarser than the reference
        for i in range(last):
            true = abs(f[i] - ref)
            ests = []
            e2 = richardson(h[i:i + 2], f[i:i + 2], formal_order=FORMAL_ORDER)
            ests.append((f"two_level_nested(p={FORMAL_ORDER:g}) L{i},L{i + 1}", e2))
            if i + 2 < (n if exact else n - 1):
                ests.append((f"richardson L{i}–L{i + 2}", richardson(h[i:i + 3], f[i:i + 3])))
            for method, e in ests:
                est = e.errors[0] if e.ok else None
                rows.append({"scene": study["name"], "quantity": q, "level": i, "h": h[i],
                             "method": method, "estimate": est,
                             "order": e.order, "true": true,
                             "reference": "exact" if exact else f"L{n - 1}",
                             "ratio": (est / true) if est is not None and true > 0 else None,
                             "reason": e.reason})
    return rows


def _g(v, fmt=".2e"):
    return "–" if v is None else format(v, fmt)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenes", nargs="+", choices=sorted(SCENES))
    ap.add_argument("--json", help="write every number to this file")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD

    def say(msg):
        if comm.rank == 0:
            print(msg, flush=True)

    say(f"# {platform.node()} · Python {platform.python_version()} · {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    studies, rows = [], []
    for name in args.scenes:
        st = solve(name, say)
        studies.append(st)
        rows += table(st)
    say("\n| scene | quantity | level (h/R) | method | estimate | true error | reference | estimate/true |")
    say("|---|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = _g(r["ratio"], ".2f") if r["estimate"] is not None else f"refused: {r['reason']}"
        say(f"| {r['scene']} | {r['quantity']} | L{r['level']} ({r['h']:.3g}) | {r['method']} | "
            f"{_g(r['estimate'])} | {_g(r['true'])} | {r['reference']} | {ratio} |")
    if args.json and comm.rank == 0:
        with open(args.json, "w") as fh:
            json.dump({"studies": studies, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
