"""The droplet network of a sample: Boolean placement, links, electrode contacts, path.

Lengths in units of the reference radius R; plain arrays in and out. Everything here scales to
10⁶ droplets on one core: neighbour search is a KD-tree (:class:`scipy.spatial.cKDTree`, never
all pairs), components and shortest paths are :mod:`scipy.sparse.csgraph` (no Python loop over
droplets or links).

**Boolean placement** (``placement: boolean`` of a random geometry, network model only): the
Boolean model of penetrable spheres, with no near-tangent rule and no degeneracy limit, because
nothing is meshed. N centres uniform in the composite region
D = [0, Lx] × [−Ly/2, Ly/2] × [−Lz/2, Lz/2] (droplets may cross the lateral faces, as in a cut
sample), radii drawn from the radius law, with

    N = round(η·|D| / E[4πr³/3]),    η = −ln(1 − φ),

so that φ is the volume fraction of the infinite Boolean model at that density (the bulk of D;
the region near the end faces, where no centre lies beyond the face, is slightly less dense).
The generator is ``numpy.random.Generator(PCG64(seed))``, consumed as one block of radii then one
block of centres: the same spec gives the same droplets everywhere. The sequential process of
:mod:`lmee_hpc.geometry.random` is untouched (finite-element runs keep it bit for bit). The
achieved φ of D is estimated by Monte Carlo (:func:`coverage`, with its standard error).

**Network**: links are the overlapping pairs |cᵢ − cⱼ| < rᵢ + rⱼ (a droplet nested inside
another is linked to it with a neck as wide as the smaller droplet, see :mod:`.law`); droplets cut
by x = 0 or x = L are *electrode contacts*; only the connected components that touch both
electrodes are kept (the others carry no current).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from ..geometry.graph import link_resistance, neck_radius

__all__ = ["Network", "boolean_placement", "build_network", "coverage", "mean_sphere_volume",
           "path_of_least_resistance"]


@dataclass(frozen=True)
class Network:
    """Droplets of the components joining the electrodes, their links and contacts (in R).

    Attributes:
        centres: (n, 3) reference centres.
        radii: (n,) radii.
        links: (m, 2) index pairs into ``centres`` (i < j).
        length: sample length L along the stretch axis x.
        lo, hi: indices of the droplets cut by x = 0 and by x = L.
        n_placed: droplets before the component selection.
        n_links_placed: links before the component selection.
        percolates: whether any component touches both electrodes.
    """

    centres: np.ndarray
    radii: np.ndarray
    links: np.ndarray
    length: float
    lo: np.ndarray
    hi: np.ndarray
    n_placed: int
    n_links_placed: int
    percolates: bool
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(len(self.radii))


def mean_sphere_volume(law, samples: np.ndarray | None = None) -> float:
    """E[4πr³/3] of a radius law (R³): exact for monodisperse and list laws, from the drawn
    radii ``samples`` otherwise (the truncated lognormal)."""
    if law.law == "monodisperse":
        return 4.0 / 3.0 * math.pi
    if law.law == "list":
        v = np.asarray(law.values, dtype=float)
        return float(4.0 / 3.0 * math.pi * np.mean(v ** 3))
    if samples is None:
        raise ValueError("lognormal radii need samples for their mean volume")
    return float(4.0 / 3.0 * math.pi * np.mean(samples ** 3))


def _draw_radii(law, n: int, rng: np.random.Generator) -> np.ndarray:
    if law.law == "monodisperse":
        return np.ones(n)
    if law.law == "list":
        return np.resize(np.asarray(law.values, dtype=float), n)
    from scipy.special import ndtr, ndtri
    s2 = math.log1p(law.cv ** 2)
    sigma, mu = math.sqrt(s2), math.log(law.mean) - 0.5 * s2
    fa = float(ndtr((math.log(law.min_radius) - mu) / sigma))
    fb = float(ndtr((math.log(law.max_radius) - mu) / sigma))
    return np.exp(mu + sigma * ndtri(fa + rng.random(n) * (fb - fa)))


def boolean_placement(g) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N, 3) and radii (N,) of the Boolean model for a random geometry spec ``g``
    (module docstring). Raises GeometryInvalid when N exceeds ``g.max_droplets``."""
    from ..errors import GeometryInvalid
    rng = np.random.Generator(np.random.PCG64(g.seed))
    volume = g.Lx * g.Ly * g.Lz
    eta = -math.log1p(-g.phi)
    if g.radii.law == "lognormal":
        probe = _draw_radii(g.radii, 100_000, np.random.Generator(np.random.PCG64(g.seed + 1)))
        vbar = mean_sphere_volume(g.radii, probe)
    else:
        vbar = mean_sphere_volume(g.radii)
    n = int(round(eta * volume / vbar))
    if n > g.max_droplets:
        raise GeometryInvalid(f"max_droplets = {g.max_droplets}: the Boolean model at φ = {g.phi} "
                              f"needs {n} droplets in this region", parameter="max_droplets")
    radii = _draw_radii(g.radii, n, rng)
    u = rng.random((n, 3))
    centres = np.column_stack([g.Lx * u[:, 0], g.Ly * (u[:, 1] - 0.5), g.Lz * (u[:, 2] - 0.5)])
    return centres, radii


def coverage(centres: np.ndarray, radii: np.ndarray, lo, hi, samples: int = 200_000,
             seed: int = 0) -> tuple[float, float]:
    """Monte Carlo volume fraction of the box [lo, hi] covered by the droplets: (φ, its standard
    error √(φ(1 − φ)/samples)). Deterministic for a given ``seed``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    rng = np.random.Generator(np.random.PCG64(seed))
    pts = lo + (hi - lo) * rng.random((samples, 3))
    # a KD-tree of the sample points, queried with each droplet's own radius: exact for any
    # radius law, and the returns number about η·samples in all
    ptree = cKDTree(pts)
    inside = np.zeros(samples, dtype=bool)
    hits = ptree.query_ball_point(centres, radii, return_sorted=False)
    flat = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64)
    inside[flat] = True
    phi = float(inside.mean())
    return phi, math.sqrt(max(phi * (1.0 - phi), 1e-300) / samples)


def _pairs(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Overlapping pairs (i < j) by KD-tree."""
    if len(radii) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    tree = cKDTree(centres)
    pairs = tree.query_pairs(2.0 * float(radii.max()), output_type="ndarray").astype(np.int64)
    d = np.linalg.norm(centres[pairs[:, 1]] - centres[pairs[:, 0]], axis=1)
    pairs = pairs[d < radii[pairs[:, 0]] + radii[pairs[:, 1]]]
    pairs.sort(axis=1)
    return pairs


def build_network(centres: np.ndarray, radii: np.ndarray, length: float,
                  links: np.ndarray | None = None) -> Network:
    """The network of the droplets (module docstring); ``links`` default to the overlaps.

    Components that do not touch both electrodes are dropped; indices are renumbered.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    n = len(radii)
    links = _pairs(centres, radii) if links is None else np.asarray(links, np.int64).reshape(-1, 2)
    x = centres[:, 0]
    lo = np.abs(x) < radii
    hi = np.abs(x - length) < radii
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    ncomp, label = connected_components(graph, directed=False)
    touch_lo = np.zeros(ncomp, dtype=bool)
    touch_hi = np.zeros(ncomp, dtype=bool)
    touch_lo[label[lo]] = True
    touch_hi[label[hi]] = True
    good = touch_lo & touch_hi
    keep = good[label]
    new = np.full(n, -1, dtype=np.int64)
    new[keep] = np.arange(int(keep.sum()))
    kl = keep[links[:, 0]] & keep[links[:, 1]] if len(links) else np.zeros(0, bool)
    return Network(centres=centres[keep], radii=radii[keep], links=new[links[kl]],
                   length=float(length), lo=new[np.flatnonzero(lo & keep)],
                   hi=new[np.flatnonzero(hi & keep)], n_placed=n, n_links_placed=len(links),
                   percolates=bool(good.any()))


def path_of_least_resistance(net: Network) -> list[int] | None:
    """Droplets of the electrode-to-electrode path of least resistance for the proxy weights of
    :func:`lmee_hpc.geometry.graph.link_resistance` (the definition finite-element records use),
    by Dijkstra on the sparse graph with a virtual source and sink."""
    if not net.percolates:
        return None
    n = net.n
    c, r, ln = net.centres, net.radii, net.links
    d = np.linalg.norm(c[ln[:, 1]] - c[ln[:, 0]], axis=1)
    w = link_resistance(d, r[ln[:, 0]], r[ln[:, 1]])
    from ..geometry.graph import _face_resistance
    wl = _face_resistance(c[net.lo, 0], r[net.lo])
    wh = _face_resistance(c[net.hi, 0] - net.length, r[net.hi])
    src, snk = n, n + 1
    tiny = 1e-300  # csgraph drops explicit zeros: a droplet centred on a face costs ~0
    rows = np.concatenate([ln[:, 0], np.full(len(net.lo), src), net.hi])
    cols = np.concatenate([ln[:, 1], net.lo, np.full(len(net.hi), snk)])
    vals = np.maximum(np.concatenate([w, wl, wh]), tiny)
    g = coo_matrix((vals, (rows, cols)), shape=(n + 2, n + 2)).tocsr()
    dist, pred = dijkstra(g, directed=False, indices=src, return_predecessors=True)
    if not math.isfinite(dist[snk]):
        return None
    out = []
    v = pred[snk]
    while v != src and v >= 0:
        out.append(int(v))
        v = pred[v]
    return out[::-1]


def path_statistics(net: Network, nodes: list[int]) -> dict:
    """γ_path, τ and neck radii of a path, with the definitions of
    :func:`lmee_hpc.geometry.graph.path_stats`."""
    p = net.centres[nodes]
    step = np.diff(p, axis=0)
    sx = float(np.abs(step[:, 0]).sum())
    sperp = float(np.hypot(step[:, 1], step[:, 2]).sum())
    poly = float(np.linalg.norm(step, axis=1).sum()) + abs(p[0, 0]) + abs(net.length - p[-1, 0])
    necks = neck_radius(np.linalg.norm(step, axis=1), net.radii[nodes[:-1]], net.radii[nodes[1:]])
    return {"gamma_path": sx / sperp if sperp > 0 else math.inf, "tortuosity": poly / net.length,
            "n_necks": len(nodes) - 1, "neck_radii": [float(a) for a in np.atleast_1d(necks)]}
