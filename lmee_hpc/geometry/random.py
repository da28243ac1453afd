"""Random droplet clusters: seeded placement, near-tangent rule, percolation and backbone.

Lengths in units of the reference radius R. The composite region is
D = [0, Lx] × [−Ly/2, Ly/2] × [−Lz/2, Lz/2]; the scene box is D widened by ``margin`` on each
lateral side (x ∈ [0, Lx] exactly, the end faces cut the droplets that cross them).

**Placement** (random sequential addition, reproducible): a ``numpy.random.Generator(PCG64(seed))``
is the only source of randomness and is consumed in a fixed order, so the same spec gives the same
centres on every machine and every MPI rank (nothing depends on the rank count). For droplet
i = 0, 1, …:

1. its radius: 1 (monodisperse); ``values[i mod len]`` (list); lognormal with the spec's mean and
   cv, σ² = ln(1 + cv²), μ = ln(mean) − σ²/2, truncated to [min_radius, max_radius] and drawn by
   inverse transform from one uniform u (r = exp(μ + σΦ⁻¹(Φ_a + u(Φ_b − Φ_a))));
2. candidate centres from three uniforms each, x = Lx·u₁, y = (Ly/2 − r)(2u₂ − 1),
   z = (Lz/2 − r)(2u₃ − 1) (every droplet lies inside D laterally), until one is accepted.

A candidate is rejected when, with any droplet j already placed (d = centre distance):

* cores: d < hard_core·(rᵢ + rⱼ) (cherry-pit), or d < 0.25·min(rᵢ, rⱼ) (penetrable: the
  degeneracy limit of :mod:`~lmee_hpc.geometry.build`), or one droplet would lie inside the other;
* near-tangent (the rule of :mod:`.nearcontact`, applied to every pair and resolved by
  rejection, which is the seeded rule): d_a < d < rᵢ + rⱼ + g_min, d_a the distance of a neck of
  radius a_min;
* or with an end face (h = distance of the centre to x = 0 or x = Lx): the face would cut it
  in a disc thinner than a_min, or miss it by less than g_min: √(r² − a_min²) < h < r + g_min.

Droplets are added until the exact LM volume in D (each droplet's new volume from
:func:`~.volume.union_volume` of it and its neighbours) reaches φ·|D|; the achieved φ is then
recomputed from the union of all droplets. Droplets entirely covered by others are removed
afterwards (they add no surface). Too many rejections in a row (10⁴) or more than
``max_droplets`` droplets raise GeometryInvalid naming ``phi`` / ``max_droplets``.

**Network**: overlap graph of all droplets; the spanning clusters (touching x = 0 and x = Lx);
the backbone (:func:`~.graph.backbone`); the coordination number and backbone fraction. A cluster
that does not percolate is a result: the scene comes back with ``percolates=False`` and no path.
The scene holds the backbone droplets (``mechanics_droplets="backbone"``, the default, as in the
paper; empty when nothing percolates) or all droplets (``"all"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from ..errors import GeometryInvalid
from .build import covered_droplets
from .graph import (backbone, coordination_number, face_contacts, overlap_links, path_stats,
                    spanning_cluster)
from .nearcontact import TOL, neck_distance
from .scene import NetworkStats, Scene
from .volume import sphere_cap_volume, union_volume

__all__ = ["Placement", "build_random_scene", "place_droplets"]

#: Consecutive rejected candidates after which placement gives up.
MAX_REJECTIONS = 10_000
#: Degeneracy limit on centre distance, as a fraction of the smaller radius
#: (see :mod:`~lmee_hpc.geometry.build`).
DEGENERATE_FRACTION = 0.25


@dataclass(frozen=True)
class Placement:
    """Placed droplets: centres (n, 3) and radii (n,) in R, the LM volume in the composite
    region (sum of the exact increments, R³) and the number of rejected candidates."""

    centres: np.ndarray
    radii: np.ndarray
    volume: float
    rejected: int


class _RadiusLaw:
    def __init__(self, law):
        self.law = law
        if law.law == "lognormal":
            s2 = math.log1p(law.cv ** 2)
            self.sigma, self.mu = math.sqrt(s2), math.log(law.mean) - 0.5 * s2
            self.fa = float(ndtr((math.log(law.min_radius) - self.mu) / self.sigma))
            self.fb = float(ndtr((math.log(law.max_radius) - self.mu) / self.sigma))

    @property
    def rmax(self) -> float:
        if self.law.law == "lognormal":
            return float(self.law.max_radius)
        if self.law.law == "list":
            return float(max(self.law.values))
        return 1.0

    def draw(self, i: int, rng: np.random.Generator) -> float:
        if self.law.law == "lognormal":
            u = rng.random()
            return float(math.exp(self.mu + self.sigma * ndtri(self.fa + u * (self.fb - self.fa))))
        if self.law.law == "list":
            return float(self.law.values[i % len(self.law.values)])
        return 1.0


class _Grid:
    """Uniform cell hash of placed droplets for neighbour queries."""

    def __init__(self, cell: float):
        self.cell = cell
        self.cells: dict[tuple[int, int, int], list[int]] = {}

    def key(self, p) -> tuple[int, int, int]:
        return tuple(int(math.floor(v / self.cell)) for v in p)

    def add(self, i: int, p) -> None:
        self.cells.setdefault(self.key(p), []).append(i)

    def near(self, p) -> list[int]:
        kx, ky, kz = self.key(p)
        out: list[int] = []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    out += self.cells.get((kx + dx, ky + dy, kz + dz), ())
        return out


def _face_ok(h: float, r: float, a_min: float, g_min: float) -> bool:
    lo = math.sqrt(max(r * r - a_min * a_min, 0.0)) if a_min > 0 else r
    hi = r + g_min
    return not (lo + TOL < h < hi - TOL or (g_min <= 0 and a_min > 0 and lo + TOL < h <= r))


def _pair_ok(d: np.ndarray, r: float, rj: np.ndarray, g) -> bool:
    if g.process == "cherry_pit":
        core = g.hard_core * (r + rj)
    else:
        core = DEGENERATE_FRACTION * np.minimum(r, rj)
    if np.any(d < core) or np.any(d + np.minimum(r, rj) <= np.maximum(r, rj) + TOL):
        return False
    touch = r + rj
    d_a = neck_distance(r, rj, g.a_min) if g.a_min > 0 else touch
    upper = touch + g.g_min
    near = (d > d_a + TOL) & ((d < upper - TOL) | ((g.g_min <= 0) & (d <= touch + TOL)))
    return not bool(np.any(near))


def place_droplets(g) -> Placement:
    """Place droplets for a :class:`~lmee_hpc.spec.random.RandomGeometry` (module docstring).

    Raises:
        GeometryInvalid: the region is too thin for the droplets (``Ly``/``Lz``), φ cannot be
            reached (``phi``), or more than ``max_droplets`` droplets are needed.
    """
    law = _RadiusLaw(g.radii)
    rmax = law.rmax
    for name in ("Ly", "Lz"):
        if getattr(g, name) <= 2.0 * rmax:
            raise GeometryInvalid(f"{name} = {getattr(g, name)}: the composite region must be "
                                  f"wider than the largest droplet (2·{rmax:g}R)", parameter=name)
    rng = np.random.Generator(np.random.PCG64(g.seed))
    lo = np.array([0.0, -0.5 * g.Ly, -0.5 * g.Lz])
    hi = np.array([g.Lx, 0.5 * g.Ly, 0.5 * g.Lz])
    target = g.phi * g.Lx * g.Ly * g.Lz
    grid = _Grid(2.0 * rmax + max(g.g_min, 0.0) + 1e-6)
    centres: list[np.ndarray] = []
    radii: list[float] = []
    volume, rejected = 0.0, 0
    while volume < target:
        i = len(radii)
        if i >= g.max_droplets:
            raise GeometryInvalid(f"max_droplets = {g.max_droplets} placed and φ is still "
                                  f"{volume / (target / g.phi):.3f} < {g.phi}",
                                  parameter="max_droplets")
        r = law.draw(i, rng)
        for _ in range(MAX_REJECTIONS):
            u = rng.random(3)
            p = np.array([g.Lx * u[0], (0.5 * g.Ly - r) * (2 * u[1] - 1),
                          (0.5 * g.Lz - r) * (2 * u[2] - 1)])
            near = grid.near(p)
            if near:
                cn = np.asarray([centres[j] for j in near])
                rn = np.asarray([radii[j] for j in near])
                d = np.linalg.norm(cn - p, axis=1)
                ok = _pair_ok(d, r, rn, g)
            else:
                ok = True
            if ok and _face_ok(p[0], r, g.a_min, g.g_min) and _face_ok(g.Lx - p[0], r, g.a_min,
                                                                         g.g_min):
                break
            rejected += 1
        else:
            raise GeometryInvalid(
                f"phi = {g.phi}: no admissible position for droplet {i} after {MAX_REJECTIONS} "
                f"tries (reached φ = {volume / (target / g.phi):.3f}); lower phi or "
                f"a_min/g_min", parameter="phi")
        overl = [j for j, dj in zip(near, d) if dj < r + radii[j]] if near else []
        if overl:
            cn = np.asarray([centres[j] for j in overl])
            rn = np.asarray([radii[j] for j in overl])
            volume += (union_volume(np.vstack([cn, p]), np.append(rn, r), lo, hi)
                       - union_volume(cn, rn, lo, hi))
        elif 2.0 * r < g.Lx:  # alone: the ball less what the end faces cut off
            volume += (4.0 / 3.0 * math.pi * r ** 3 - sphere_cap_volume(r, p[0])
                       - sphere_cap_volume(r, g.Lx - p[0]))
        else:
            volume += union_volume(p[None, :], [r], lo, hi)
        centres.append(p)
        radii.append(r)
        grid.add(i, p)
    return Placement(np.asarray(centres).reshape(-1, 3), np.asarray(radii), volume, rejected)


def build_random_scene(g) -> Scene:
    """Scene of a :class:`~lmee_hpc.spec.random.RandomGeometry` (module docstring)."""
    placed = place_droplets(g)
    c, r = placed.centres, placed.radii
    covered = [i for i, _ in covered_droplets(c, r)]
    if covered:
        keep = np.setdiff1d(np.arange(len(r)), covered)
        c, r = c[keep], r[keep]
    lo = np.array([0.0, -0.5 * g.Ly, -0.5 * g.Lz])
    hi = np.array([g.Lx, 0.5 * g.Ly, 0.5 * g.Lz])
    phi = union_volume(c, r, lo, hi) / float(np.prod(hi - lo))
    n = len(r)
    links = overlap_links(c, r)
    t_lo, t_hi = face_contacts(c, r, g.Lx)
    span = spanning_cluster(n, links, t_lo, t_hi)
    bb = backbone(n, links, t_lo, t_hi)
    network = NetworkStats(
        centres=c, radii=r, phi_target=float(g.phi), phi_achieved=float(phi),
        spanning=tuple(int(i) for i in span), backbone=tuple(int(i) for i in bb),
        coordination_number=coordination_number(n, links),
        coordination_backbone=coordination_number(n, links, bb) if len(bb) else math.nan,
        backbone_fraction=len(bb) / n if n else math.nan,
        rejected=placed.rejected, removed=len(covered))
    percolates = len(bb) > 0
    sel = bb if g.mechanics_droplets == "backbone" else np.arange(n)
    cs, rs = c[sel], r[sel]
    links_s = overlap_links(cs, rs)
    stats = path_stats(cs, rs, links_s, g.Lx) if percolates else None
    box_lo = lo - np.array([0.0, g.margin, g.margin])
    box_hi = hi + np.array([0.0, g.margin, g.margin])
    return Scene(family="random", centres=cs.reshape(-1, 3), radii=rs, box_lo=box_lo,
                 box_hi=box_hi, cylinder_radius=None, links=links_s, family_gamma=math.nan,
                 path=stats, adjusted=(), mirror=(), percolates=percolates, network=network,
                 g_min=g.g_min)
