"""Network model against the finite elements on the same scenes: the tables of docs/network.md.

    .venv/bin/python bench/network_validation.py --db sqlite:////tmp/network-val.db \
        --job network-validation-linear --job network-validation-random --law affine --law LAW

The comparison is :func:`lmee_hpc.network.validate.compare` (what ``lmee network validate``
stores): for every finished finite-element run of the jobs, the same scene with the network model
and each ``--law``. Printed: one row per run, then per family and law the mean and the worst of
|Δ ΔΩ/Ω0| at λ = 1.2 and 1.5 and of |ΔG| (Markdown tables), and the network's own (fit-only)
error estimate beside them. Nothing is stored.
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict

from lmee_hpc.network.validate import compare
from lmee_hpc.store import open_store


def _diff(o, lam):
    f, n = o["dR_fem"].get(lam), o["dR_net"].get(lam)
    return None if f is None or n is None else abs(n - f)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--db", required=True)
    ap.add_argument("--job", action="append", required=True)
    ap.add_argument("--law", action="append", default=None)
    ap.add_argument("--json", help="write the rows here")
    a = ap.parse_args()
    store = open_store(a.db, create=False)
    try:
        out = [o for law in (a.law or ["affine"]) for o in compare(store, a.job, law)]
    finally:
        store.dispose()
    for o in out:
        o["diff_1.2"], o["diff_1.5"] = _diff(o, 1.2), _diff(o, 1.5)
        o["diff_G"] = (abs(o["G_net"] - o["G_fem"])
                       if o["G_net"] is not None and o["G_fem"] is not None else None)
    print("| family | params | law | droplets | ΔΩ/Ω0(1.2) FEM / net | ΔΩ/Ω0(1.5) FEM / net | "
          "G FEM / net | net estimate | FEM s / net s |")
    print("|---|---|---|---|---|---|---|---|---|")
    f4 = (lambda v: "—" if v is None else f"{v:.3f}")
    for o in out:
        p = " ".join(f"{k}={v}" for k, v in o["params"].items() if k != "seed") + (
            f" seed={o['params']['seed']}" if "seed" in o["params"] else "")
        print(f"| {o['family']} | {p} | {o['law'][:12]} | {o['n_droplets']} | "
              f"{f4(o['dR_fem'].get(1.2))} / {f4(o['dR_net'].get(1.2))} | "
              f"{f4(o['dR_fem'].get(1.5))} / {f4(o['dR_net'].get(1.5))} | {f4(o['G_fem'])} / "
              f"{f4(o['G_net'])} | {f4(o['est'])} | {o['t_fem_s']:.0f} / {o['t_net_s']:.3f} |")
    print()
    print("| family | law | runs | mean / worst \\|Δ ΔΩ/Ω0(1.2)\\| | mean / worst "
          "\\|Δ ΔΩ/Ω0(1.5)\\| | mean / worst \\|ΔG\\| | mean net estimate (1.5) |")
    print("|---|---|---|---|---|---|---|")
    groups = defaultdict(list)
    for o in out:
        groups[(o["family"], o["law"][:12])].append(o)
    for (fam, law), g in groups.items():
        cells = []
        for key in ("diff_1.2", "diff_1.5", "diff_G"):
            v = [o[key] for o in g if o[key] is not None and math.isfinite(o[key])]
            cells.append(f"{sum(v) / len(v):.3f} / {max(v):.3f}" if v else "—")
        est = [o["est"] for o in g if o["est"] is not None]
        print(f"| {fam} | {law} | {len(g)} | {' | '.join(cells)} | "
              f"{(sum(est) / len(est)) if est else float('nan'):.3f} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
