"""Pictures of the droplets of every geometry family, from :func:`lmee_hpc.geometry.build_scene`
(no mesher, no solver): ``docs/figures/geometry/<family>.png``.

    .venv/bin/python docs/scripts/geometry_figures.py [--out docs/figures/geometry] [FAMILY ...]

Each family is drawn at its spec defaults (custom: ``jobs/data/custom-centres.csv``; random:
L = 8 × 6 × 6 R, φ = 0.35, seed 1: seed 0 does not percolate), in the x–y plane and, for the three-dimensional families, also
in the x–z plane. Circles are the droplets' outlines (radius R), grey lines the links computed from
the overlaps, the red line the electrode-to-electrode path of least resistance; the box is dashed
and the end faces x = 0 and x = L (grips and electrodes) are drawn thick. Laterally the view ends
1 R beyond the droplets (the box's elastomer margin, 3 R by default, is cut off).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

FAMILIES = ["cylinder", "linear", "sawtooth", "horseshoe", "rectangular", "diamond",
            "tetrahedral", "pentahedral", "custom", "random"]
THREE_D = {"tetrahedral", "pentahedral", "random"}


def geometry(family: str) -> dict:
    if family == "custom":
        with open(ROOT / "jobs" / "data" / "custom-centres.csv") as f:
            rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith(("#", "x"))]
        return {"family": "custom", "centres": [tuple(float(v) for v in r[:3]) for r in rows],
                **({"radii": [float(r[3]) for r in rows]} if all(len(r) > 3 for r in rows) else {})}
    if family == "random":
        return {"family": "random", "Lx": 8.0, "Ly": 6.0, "Lz": 6.0, "phi": 0.35, "seed": 1}
    return {"family": family}


def _fmt(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return "∞" if math.isinf(v) else f"{v:.3g}"


def extent(scene, axis: int) -> tuple[float, float]:
    """Lateral range shown: the droplets plus 1 R (the box margin beyond it is cut off)."""
    if scene.cylinder_radius is not None:
        r = scene.cylinder_radius
        return -r - 1.0, r + 1.0
    c = scene.network.centres if scene.network is not None else scene.centres
    r = scene.network.radii if scene.network is not None else scene.radii
    lo = max(float(np.min(c[:, axis] - r)) - 1.0, float(scene.box_lo[axis]))
    hi = min(float(np.max(c[:, axis] + r)) + 1.0, float(scene.box_hi[axis]))
    return lo, hi


def draw(ax, scene, axes=(0, 1)):
    a, b = axes
    lo, hi = scene.box_lo, scene.box_hi
    ax.add_patch(Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b], fill=False, ls="--",
                           lw=0.8, ec="0.4"))
    for x in (lo[0], hi[0]):
        ax.plot([x, x], [lo[b], hi[b]], color="k", lw=2.5, solid_capstyle="butt")
    if scene.cylinder_radius is not None:
        r = scene.cylinder_radius
        ax.add_patch(Rectangle((lo[0], -r), hi[0] - lo[0], 2 * r, fc="#9ecae1", ec="#3182bd"))
    else:
        c, rad = scene.centres, scene.radii
        on_path = set(scene.path.backbone) if scene.path is not None else set()
        if scene.network is not None:  # random: every placed droplet, backbone in colour
            c, rad = scene.network.centres, scene.network.radii
            on_path = set(scene.network.backbone)
        order = np.argsort(c[:, 3 - a - b]) if len(c) else []
        patches = [Circle((c[i, a], c[i, b]), rad[i]) for i in order]
        colours = ["#9ecae1" if i in on_path else "#dddddd" for i in order]
        ax.add_collection(PatchCollection(patches, fc=colours, ec="#3182bd", lw=0.6, alpha=0.85))
        for i, j in np.asarray(scene.links):
            ax.plot([scene.centres[i, a], scene.centres[j, a]],
                    [scene.centres[i, b], scene.centres[j, b]], color="0.45", lw=0.7)
        if scene.path is not None:
            p = scene.centres[list(scene.path.nodes)]
            ax.plot(p[:, a], p[:, b], color="#d62728", lw=1.6)
    ax.set_aspect("equal")
    ax.set_xlim(lo[a] - 0.5, hi[a] + 0.5)
    ax.set_ylim(*extent(scene, b))
    ax.set_xlabel("xyz"[a] + " / R")
    ax.set_ylabel("xyz"[b] + " / R")


def figure(family: str, out: Path) -> Path:
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.spec.scene import SceneSpec

    g = SceneSpec.model_validate({"geometry": geometry(family)}).geometry
    scene = build_scene(g)
    views = [(0, 1), (0, 2)] if family in THREE_D else [(0, 1)]
    length = float(scene.box_hi[0] - scene.box_lo[0]) + 1.0
    heights = [np.diff(extent(scene, b))[0] for _, b in views]
    width = 6.4
    fig, axs = plt.subplots(len(views), 1, figsize=(width, min(8.0, 1.2 + 0.8 * width * sum(heights)
                                                               / length)),
                            squeeze=False, gridspec_kw={"height_ratios": heights})
    for ax, v in zip(axs[:, 0], views):
        draw(ax, scene, v)
    params = {k: v for k, v in g.model_dump(exclude={"family", "radius", "margin", "a_min",
                                                      "g_min", "centres", "radii"}).items()
              if v is not None and not isinstance(v, (dict, list))}
    text = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in params.items() if k in (
                         "r", "length", "k", "n", "theta", "k1", "k2", "theta1", "theta2",
                         "periods", "m", "p", "Lx", "Ly", "Lz", "phi", "seed"))
    path = scene.path
    stats = f"family γ = {_fmt(scene.family_gamma)}"
    if path is not None:
        stats += f", γ_path = {_fmt(path.gamma_path)}, τ = {path.tortuosity:.3g}, " \
                 f"{path.n_necks} necks"
    axs[0, 0].set_title(f"{family}: {text}\n{stats}", fontsize=9)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{family}.png"
    fig.savefig(target, dpi=100)
    plt.close(fig)
    return target


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("families", nargs="*", metavar="FAMILY",
                    help=f"families to draw (default all: {', '.join(FAMILIES)})")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "geometry")
    args = ap.parse_args(argv)
    unknown = set(args.families) - set(FAMILIES)
    if unknown:
        ap.error(f"unknown families: {', '.join(sorted(unknown))}")
    for fam in args.families or FAMILIES:
        print(figure(fam, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
