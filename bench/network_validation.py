"""Network model against the finite elements on the same scenes.

    .venv/bin/python bench/network_validation.py --db sqlite:////tmp/network-val.db \
        --job network-validation-linear --job network-validation-random --law affine --law LAW

For every finished finite-element run (``solver.model: fem``) of the given jobs, the same scene
(its stored canonical spec, so the same droplets: the near-tangent rule, the backbone) is run
again with the network model and each ``--law`` (in-process, in milliseconds), and compared:
|ΔΩ/Ω0(network) − ΔΩ/Ω0(FEM)| at λ = 1.2 and 1.5, and |G(network) − G(FEM)|. Printed: one row
per run, then per family and law the mean and the worst of each difference (Markdown tables),
and the network's own error estimate beside the worst difference it should cover.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections import defaultdict

from lmee_hpc.network.model import run_network
from lmee_hpc.spec.job import RunSpec
from lmee_hpc.store import open_store
from lmee_hpc.store.query import curve_rows, query_rows


def _at(curve, lam):
    for p in curve:
        if abs(p["lambda"] - lam) < 1e-9:
            return p["dR"]
    return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--db", required=True)
    ap.add_argument("--job", action="append", required=True)
    ap.add_argument("--law", action="append", default=None)
    ap.add_argument("--json", help="write the rows here")
    a = ap.parse_args()
    laws = a.law or ["affine"]
    os.environ["LMEE_DB"] = a.db
    store = open_store(a.db, create=False)
    rows = [r for r in query_rows(store, jobs=a.job, states=["DONE"])
            if not (r["params"] or {}).get("solver.model") == "network"]
    from sqlalchemy import select

    from lmee_hpc.store.models import Run
    out = []
    with store.read() as s:
        scenes = {rid: sc for rid, sc in s.execute(select(Run.run_id, Run.scene).where(
            Run.run_id.in_([r["run_id"] for r in rows])))}
    for r in rows:
        sc = json.loads(scenes[r["run_id"]])
        if sc.get("solver", {}).get("model", "fem") != "fem" or r.get("percolates") is False:
            continue
        curve = curve_rows(store, jobs=[r["job_id"]], where=None)
        curve = [p for p in curve if p["run_id"] == r["run_id"]]
        for law in laws:
            net = dict(sc)
            net["solver"] = {**sc.get("solver", {}), "model": "network", "link_law": law}
            spec = RunSpec.model_validate(net)
            res = run_network(spec)
            ncurve = [{"lambda": st.lam, "dR": st.dR} for st in res.steps]
            row = {"run_id": r["run_id"][:10], "family": r["family"], "job": r["job"],
                   "params": {k: v for k, v in (r["params"] or {}).items()
                              if k not in ("solver.model",)},
                   "law": law if law == "affine" else law[:12], "n_droplets": r["n_droplets"],
                   "G_fem": r["gauge_factor"], "G_net": res.gauge_factor,
                   "est": res.error_estimate, "t_fem_s": r["wall_time_s"],
                   "t_net_s": res.wall_time_s}
            for lam in (1.2, 1.5):
                f, n = _at(curve, lam), _at(ncurve, lam)
                row[f"dR_fem_{lam}"], row[f"dR_net_{lam}"] = f, n
                row[f"diff_{lam}"] = None if f is None or n is None else abs(n - f)
            row["diff_G"] = (abs(res.gauge_factor - r["gauge_factor"])
                             if res.gauge_factor is not None and r["gauge_factor"] is not None
                             else None)
            out.append(row)
    store.dispose()
    print("| family | params | law | droplets | ΔΩ/Ω0(1.2) FEM / net | ΔΩ/Ω0(1.5) FEM / net | "
          "G FEM / net | net estimate | FEM s / net s |")
    print("|---|---|---|---|---|---|---|---|---|")
    f4 = (lambda v: "—" if v is None else f"{v:.3f}")
    for o in out:
        p = " ".join(f"{k}={v}" for k, v in o["params"].items() if k != "seed") + (
            f" seed={o['params']['seed']}" if "seed" in o["params"] else "")
        print(f"| {o['family']} | {p} | {o['law']} | {o['n_droplets']} | "
              f"{f4(o['dR_fem_1.2'])} / {f4(o['dR_net_1.2'])} | "
              f"{f4(o['dR_fem_1.5'])} / {f4(o['dR_net_1.5'])} | {f4(o['G_fem'])} / "
              f"{f4(o['G_net'])} | {f4(o['est'])} | {o['t_fem_s']:.0f} / {o['t_net_s']:.3f} |")
    print()
    print("| family | law | runs | mean / worst \\|Δ ΔΩ/Ω0(1.2)\\| | mean / worst "
          "\\|Δ ΔΩ/Ω0(1.5)\\| | mean / worst \\|ΔG\\| | mean net estimate (1.5) |")
    print("|---|---|---|---|---|---|---|")
    groups = defaultdict(list)
    for o in out:
        groups[(o["family"], o["law"])].append(o)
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
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
