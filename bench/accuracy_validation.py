"""Validation of the error estimators against exact values and a much finer reference solution.

    lmee run jobs/accuracy-cylinder.yaml --db URL        # nested studies of 3+ levels
    lmee run jobs/accuracy-linear.yaml --db URL
    .venv/bin/python bench/accuracy_validation.py --db URL accuracy-cylinder accuracy-linear

For each named job (a nested convergence study, ``convergence: {nested: true}``: the level-0
gmsh mesh refined ``i`` times, :mod:`lmee_hpc.mesh.refine`), the stored levels 0 … N−1 are read
from the store. The reference
is the exact value where there is one (the cylinder: Ω0 = L/(σπr²), ΔΩ/Ω0 = λ² − 1, G = 2) and
otherwise the finest level N−1, which is 4× finer than level N−3: only levels at least 4×
coarser than the reference are validated against it, so the reference's own error (1/16 of
theirs at order 2) does not decide the comparison. For every quantity (Ω0, ΔΩ/Ω0 at λ_max, G)
and validated level the table gives the estimate of each method — the two-level nested
estimate with the assumed order p = 2 from levels (i, i+1), and Richardson with the observed
order from (i, i+1, i+2) when those are all coarser than the reference — the true error
|f_i − f_ref|, and the ratio estimate / true error (1 = exact; the aim is 1/3 … 3).

Printed: per level dofs, wall and CPU seconds, start-up (form) seconds; then the table as
Markdown. ``--json`` also writes every number. No solve happens here: the cost of the levels is
what ``lmee run`` recorded.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

from lmee_hpc.errorest import FORMAL_ORDER, richardson

QUANTITIES = ("omega0", "dR_at_lambda_max", "gauge_factor")


def exact_values(row: dict) -> dict | None:
    """Exact Ω0·σR, ΔΩ/Ω0 and G of a cylinder run (None for other families): a straight
    cylinder stretched homogeneously has Ω = λ²·L/(σπr²)."""
    if row["family"] != "cylinder":
        return None
    p, lam = row["params"], row["lambda_max"]
    return {"omega0": p["length"] / (math.pi * p["r"] ** 2),
            "dR_at_lambda_max": lam * lam - 1.0, "gauge_factor": 2.0}


def load(store, job: str) -> dict:
    """The levels of a stored nested study (one parameter point), level order."""
    from lmee_hpc.store.query import query_rows

    rows = [r for r in query_rows(store, jobs=[job], states=["DONE"])
            if "level" in (r.get("params") or {})]
    if not rows:
        raise SystemExit(f"{job}: no DONE levels in the store")
    rows.sort(key=lambda r: r["params"]["level"])
    levels = [{"level": r["params"]["level"], "h": r["h"], "dofs": r["dofs"],
               "cells": r["cells"], "wall_s": r["wall_time_s"], "cpu_s": r.get("cpu_time_s"),
               "startup_s": r.get("t_forms", 0.0), "omega0": r["omega0_dimless"],
               "dR_at_lambda_max": r["dR_at_lambda_max"], "gauge_factor": r["gauge_factor"]}
              for r in rows]
    return {"name": job, "family": rows[0]["family"], "levels": levels,
            "exact": exact_values(rows[0])}


def table(study: dict) -> list[dict]:
    """Rows (quantity, level, method, estimate, true error, ratio) for every level whose true
    error is known well enough: all levels against an exact value, else the levels at least 4×
    coarser than the finest (the reference)."""
    lv, exact = study["levels"], study["exact"]
    n = len(lv)
    usable = n if exact else n - 1          # levels that may enter an estimate
    checked = range(n) if exact else range(n - 2)
    rows = []
    for q in QUANTITIES:
        f = [x[q] for x in lv]
        h = [x["h"] for x in lv]
        ref = exact[q] if exact else f[-1]
        for i in checked:
            true = abs(f[i] - ref)
            ests = []
            if i >= 1:  # the estimate a run at level i gets from its nested coarse level
                e = richardson(h[i - 1:i + 1], f[i - 1:i + 1], formal_order=FORMAL_ORDER)
                ests.append((f"two_level_nested(p={FORMAL_ORDER:g}) from L{i - 1}", e, 1))
            if i + 1 < usable:  # level i's error from the pair (i, i+1)
                e = richardson(h[i:i + 2], f[i:i + 2], formal_order=FORMAL_ORDER)
                ests.append((f"two_level_nested(p={FORMAL_ORDER:g}) with L{i + 1}", e, 0))
            if i + 2 < usable:
                e = richardson(h[i:i + 3], f[i:i + 3])
                ests.append((f"richardson L{i}–L{i + 2}", e, 0))
            if i >= 2:  # the finest level of a three-level study
                e = richardson(h[i - 2:i + 1], f[i - 2:i + 1])
                ests.append((f"richardson L{i - 2}–L{i}", e, 2))
            for method, e, k in ests:
                est = e.errors[k] if e.ok else None
                rows.append({"scene": study["name"], "quantity": q, "level": i, "h": h[i],
                             "method": method, "estimate": est, "order": e.order,
                             "true": true, "reference": "exact" if exact else f"L{n - 1}",
                             "ratio": (est / true) if est is not None and true > 0 else None,
                             "reason": e.reason})
    return rows


def _g(v, fmt=".2e"):
    return "–" if v is None else format(v, fmt)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("jobs", nargs="+", help="names or ids of nested convergence jobs")
    ap.add_argument("--db", required=True, help="database URL of the solved studies")
    ap.add_argument("--json", help="write every number to this file")
    args = ap.parse_args(argv)
    from lmee_hpc.store import open_store

    store = open_store(args.db, create=False)
    try:
        studies = [load(store, j) for j in args.jobs]
    finally:
        store.dispose()
    print(f"# {platform.node()} · Python {platform.python_version()} · "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    rows = []
    for st in studies:
        for lv in st["levels"]:
            print(f"{st['name']} L{lv['level']}: h = {lv['h']:.4g} R, {lv['cells']} cells, "
                  f"{lv['dofs']} dofs, {lv['wall_s']:.1f} s wall, "
                  f"{_g(lv['cpu_s'], '.1f')} s CPU, start-up {lv['startup_s']:.2f} s; "
                  + ", ".join(f"{q} = {lv[q]:.8g}" for q in QUANTITIES))
        rows += table(st)
    print("\n| study | quantity | level (h/R) | method | estimate | true error | reference | "
          "estimate/true |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = _g(r["ratio"], ".2f") if r["estimate"] is not None else f"refused: {r['reason']}"
        print(f"| {r['scene']} | {r['quantity']} | L{r['level']} ({r['h']:.3g}) | {r['method']} | "
              f"{_g(r['estimate'])} | {_g(r['true'])} | {r['reference']} | {ratio} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"studies": studies, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
