"""Pictures of the current density in the liquid metal, from the XDMF files of stored runs:
``docs/figures/fields/sawtooth-theta<θ>.png``, one per run of ``jobs/fields-sawtooth.yaml``
(sawtooth, k = 1.7, n = 4, θ = 20° and 60°), each at λ = 1 and λ = 1.5.

    .venv/bin/python docs/scripts/field_figures.py [--db sqlite:///fields.db] [--skip-run]

Runs the job with ``lmee run`` (skipped with ``--skip-run`` when the database already has it),
reads each run's ``<run_id>.lm.xdmf`` with meshio, as any XDMF reader would, and draws the
liquid metal's section by its mirror plane z = 0 in the deformed configuration (x = X + u):
every boundary face of the liquid-metal mesh on that plane, coloured by the current density |j|
of its cell (in σV/R, V the applied voltage). matplotlib with the Agg backend: no display needed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
JOB = ROOT / "jobs" / "fields-sawtooth.yaml"
FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


def mirror_section(points, tets, tol=1e-9):
    """(faces, cells): the triangles of tetrahedra with a face on z = 0, and their cells."""
    on = np.abs(points[tets][:, :, 2]) < tol
    cells = np.flatnonzero(on.sum(axis=1) == 3)
    faces = np.array([tets[c][on[c]] for c in cells]).reshape(-1, 3)
    return faces, cells


def read_states(xdmf: Path, lambdas):
    """{λ: (deformed points, tets, current density per cell)} for the states at ``lambdas``."""
    import meshio

    out = {}
    with meshio.xdmf.TimeSeriesReader(str(xdmf)) as r:
        points, cells = r.read_points_cells()
        tets = cells[0].data
        for k in range(r.num_steps):
            t, point, cell = r.read_data(k)
            for lam in lambdas:
                if abs(t - lam) < 1e-9:
                    out[lam] = (points + point["displacement"], tets,
                                cell["current_density"][0])
    return out


def stored_runs(db: str, job: str):
    """[(θ, run_id, HDF5 path, {λ: ΔΩ/Ω0})] of the job's DONE runs."""
    from lmee_hpc.store import open_store
    from lmee_hpc.store.query import curve_rows, query_rows

    store = open_store(db, create=False)
    try:
        rows = query_rows(store, jobs=[job], states=["DONE"])
        curves = curve_rows(store, jobs=[job])
    finally:
        store.dispose()
    out = []
    for row in rows:
        dR = {round(c["lambda"], 9): c["dR"] for c in curves if c["run_id"] == row["run_id"]}
        out.append((float(row["params"]["theta"]), row["run_id"], Path(row["arrays_path"]), dR))
    return sorted(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default=f"sqlite:///{ROOT / 'docs' / '_build' / 'fields' / 'lmee.db'}")
    ap.add_argument("--skip-run", action="store_true", help="use the runs already stored")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "fields")
    args = ap.parse_args(argv)
    if not args.skip_run:
        if args.db.startswith("sqlite:///"):
            Path(args.db[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
        lmee = Path(sys.executable).with_name("lmee")
        subprocess.run([str(lmee), "run", str(JOB), "--db", args.db], check=True)
    lambdas = (1.0, 1.5)
    runs = stored_runs(args.db, "fields-sawtooth")
    states = {theta: read_states(h5.with_name(f"{rid}.lm.xdmf"), lambdas)
              for theta, rid, h5, _ in runs}
    vmax = max(float(s[2].max()) for st in states.values() for s in st.values())
    args.out.mkdir(parents=True, exist_ok=True)
    for theta, rid, h5, dR in runs:
        # λ = 1 above λ = 1.5, on one x scale, so that the stretch shows as it is
        sections = {}
        for lam in lambdas:
            x, tets, j = states[theta][lam]
            faces, cells = mirror_section(x, tets, tol=1e-6)
            sections[lam] = (x[faces][:, :, :2], j[cells])
        lo = np.min([p[..., :].reshape(-1, 2).min(axis=0) for p, _ in sections.values()], axis=0)
        hi = np.max([p[..., :].reshape(-1, 2).max(axis=0) for p, _ in sections.values()], axis=0)
        heights = [float(np.ptp(p[..., 1])) + 0.4 for p, _ in sections.values()]
        width = float(hi[0] - lo[0]) + 0.4
        fig_w = 7.5
        fig_h = min(9.0, 1.4 + 0.62 * fig_w * sum(heights) / width)
        fig, axs = plt.subplots(2, 1, figsize=(fig_w, fig_h), constrained_layout=True,
                                gridspec_kw={"height_ratios": heights})
        for ax, lam in zip(axs, lambdas):
            polys = PolyCollection(sections[lam][0], array=sections[lam][1], cmap="viridis",
                                   clim=(0.0, vmax), edgecolors="face", linewidths=0.2)
            ax.add_collection(polys)
            ys = sections[lam][0][..., 1]
            ax.set_xlim(lo[0] - 0.2, hi[0] + 0.2)
            ax.set_ylim(ys.min() - 0.2, ys.max() + 0.2)
            ax.set_aspect("equal")
            ax.set_ylabel("y / R")
            ax.set_title(f"λ = {lam:g}" + (f", ΔΩ/Ω0 = {dR[round(lam, 9)]:.3f}" if lam != 1.0
                                          else ""), fontsize=10)
        axs[-1].set_xlabel("x / R")
        fig.colorbar(polys, ax=axs, shrink=0.9, label="|j| / (σV/R)")
        fig.suptitle(f"sawtooth k = 1.7, θ = {theta:g}°, n = 4: |j| in the liquid metal, "
                     f"section z = 0 (run {rid[:12]})", fontsize=10)
        target = args.out / f"sawtooth-theta{theta:g}.png"
        fig.savefig(target, dpi=110)
        plt.close(fig)
        print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
