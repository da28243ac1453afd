"""Table of the horseshoe layouts (jobs/horseshoe-layouts.yaml): the pattern G of each link order
and half-period arrangement, for the seed paper's three cases, with what the layout's path
does (droplets on the path of least resistance, accidental links).

    python docs/scripts/horseshoe_layouts.py --db sqlite:///lmee.db > layouts.md

It reads the runs through the same pairing as ``lmee report pattern`` (periods 1 and 2).
"""

from __future__ import annotations

import argparse

from lmee_hpc.geometry import build_scene
from lmee_hpc.geometry.families import family_layout
from lmee_hpc.report.pattern import pattern_rows
from lmee_hpc.spec.scene import HorseshoeGeometry
from lmee_hpc.store import open_store
from lmee_hpc.store.query import query_rows

CASES = {(1.7, 1.7, 90.0, 80.0): "0.68", (1.7, 1.9, 60.0, 40.0): "1.47",
         (1.7, 1.9, 50.0, 25.0): "2.02"}


def _path(order: str, halves: str, k1, k2, t1, t2) -> str:
    g = HorseshoeGeometry(k1=k1, k2=k2, theta1=t1, theta2=t2, link_order=order, halves=halves,
                          periods=2, electrodes="end_droplets")
    s = build_scene(g)
    intended = {tuple(map(int, p)) for p in family_layout(g).links}
    extra = len({tuple(map(int, p)) for p in s.links} - intended)
    return f"{len(s.path.nodes)}/{s.n_droplets}" + (f", +{extra}" if extra else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default="sqlite:///lmee.db")
    ap.add_argument("--job", default="horseshoe-layouts")
    args = ap.parse_args()
    runs = query_rows(open_store(args.db, create=False), jobs=[args.job], states=["DONE"])
    params = {r["run_id"]: r["params"] for r in runs}
    table: dict[tuple[str, str], dict[str, str]] = {}
    for r in pattern_rows(runs):
        p = params[r["run_a"]]
        case = CASES[(p["k1"], p["k2"], p["theta1"], p["theta2"])]
        key = (p["link_order"], p["halves"])
        path = _path(p["link_order"], p["halves"], p["k1"], p["k2"], p["theta1"], p["theta2"])
        table.setdefault(key, {})[case] = f"{r['G_pattern']:.3f} ({path})"
    print("| link order | halves | γ = 0.68 | γ = 1.47 | γ = 2.02 |")
    print("|---|---|---|---|---|")
    for (order, halves), cells in sorted(table.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        print(f"| {order} | {halves} | " + " | ".join(cells.get(c, "–") for c in
                                                    ("0.68", "1.47", "2.02")) + " |")


if __name__ == "__main__":
    main()
