"""Overlap graph of the droplets, necks, the path of least resistance and the backbone.

Everything here is in units of the droplet radius R and takes plain arrays, so the same code serves
the deterministic families, custom centres and random clusters (up to ~10⁴ droplets: neighbour
search uses :class:`scipy.spatial.cKDTree`, graph algorithms use NetworkX).

Definitions (the same for every family, random clusters included):

* Two droplets *overlap* (are *linked*) when |cᵢ − cⱼ| < rᵢ + rⱼ.
* The *neck* of a linked pair is their circle of intersection; its radius is
  a = √(rᵢ² − xᵢ²) with xᵢ = (d² + rᵢ² − rⱼ²)/(2d) the distance from cᵢ to the neck plane
  (a = √(1 − k²/4) for equal unit spheres at spacing k).
* A droplet *touches* an end face when the face cuts it: |xᵢ − x_face| < rᵢ.
* The *path of least resistance* is the shortest path, in the overlap graph augmented with a
  virtual source (joined to every droplet touching x = 0) and sink (joined to every droplet
  touching x = L), for the resistance proxy of :func:`link_resistance` (units 1/(σR)):

      wᵢⱼ = ℓᵢⱼ/(π r̄²) + (1 − a/r̄)/(2a),     r̄ = (rᵢ + rⱼ)/2,

  the bulk resistance of a cylinder of the mean radius along the link plus the Holm constriction
  resistance 1/(2σa) of a circular orifice of radius a, damped linearly to zero as the neck opens
  to the droplet radius (a heavily overlapping pair is a cylinder, not a constriction). A face
  contact of radius a_f = √(r² − h²) (h: centre-to-face distance) costs
  h/(π r²) + (1 − a_f/r)/(4a_f)
  (one-sided constriction into the electrode), so a droplet centred on the face costs nothing.
  The proxy only ranks paths; the resistance itself is the finite-element result.
* The *backbone* is the set of droplets lying on at least one simple path between the electrodes
  (dead ends and side clusters removed): with the virtual source s, sink t and an extra edge s–t,
  it is the biconnected component containing the edge s–t, minus s and t.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from .scene import PathStats

__all__ = ["backbone", "backbone_fraction", "candidate_pairs", "coordination_number",
           "face_contacts", "least_resistance_path", "link_resistance", "nearest_neck",
           "neck_distance", "neck_radius",
           "overlap_links", "path_stats", "spanning_cluster"]


def candidate_pairs(centres: np.ndarray, radii: np.ndarray, extra: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Pairs whose surfaces are closer than ``extra``: |cᵢ − cⱼ| < rᵢ + rⱼ + extra.

    Args:
        centres: (n, 3) centres, in R.
        radii: (n,) radii, in R.
        extra: additional separation allowed, in R (0 gives the overlapping pairs).

    Returns:
        ``(pairs, d)``: (m, 2) int64 index pairs with i < j in lexicographic order, and their
        (m,) centre distances.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if len(radii) < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    tree = cKDTree(centres)
    pairs = tree.query_pairs(2.0 * float(radii.max()) + extra, output_type="ndarray")
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    d = np.linalg.norm(centres[pairs[:, 1]] - centres[pairs[:, 0]], axis=1)
    keep = d < radii[pairs[:, 0]] + radii[pairs[:, 1]] + extra
    pairs, d = pairs[keep], d[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], d[order]


def overlap_links(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Index pairs (i < j, sorted) of overlapping droplets, |cᵢ − cⱼ| < rᵢ + rⱼ."""
    return candidate_pairs(centres, radii, 0.0)[0]


def neck_radius(d, ri, rj):
    """Radius of the circle of intersection of two spheres, in R (vectorised).

    Args:
        d: centre distance(s).
        ri, rj: radii.

    Returns:
        a = √(rᵢ² − xᵢ²), xᵢ = (d² + rᵢ² − rⱼ²)/(2d); 0 where the spheres do not intersect in a
        circle (apart, tangent, or one inside the other).
    """
    d = np.asarray(d, dtype=float)
    ri = np.broadcast_to(np.asarray(ri, dtype=float), d.shape)
    rj = np.broadcast_to(np.asarray(rj, dtype=float), d.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = (d * d + ri * ri - rj * rj) / (2.0 * d)
        a2 = ri * ri - xi * xi
    proper = (d < ri + rj) & (d > np.abs(ri - rj))
    out = np.where(proper, np.sqrt(np.clip(a2, 0.0, None)), 0.0)
    return out if out.ndim else float(out)


def link_resistance(d, ri, rj):
    """Resistance proxy of a link, in 1/(σR): ℓ/(π r̄²) + (1 − a/r̄)/(2a) (module docstring)."""
    d = np.asarray(d, dtype=float)
    rbar = 0.5 * (np.asarray(ri, dtype=float) + np.asarray(rj, dtype=float))
    a = np.asarray(neck_radius(d, ri, rj), dtype=float)
    with np.errstate(divide="ignore"):
        constriction = np.where(a > 0, (1.0 - np.minimum(a / rbar, 1.0)) / (2.0 * a), np.inf)
    return d / (math.pi * rbar ** 2) + constriction


def face_contacts(centres: np.ndarray, radii: np.ndarray, length: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks of the droplets cut by x = 0 and by x = L (|x − x_face| < r)."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    x = centres[:, 0]
    return np.abs(x) < radii, np.abs(x - length) < radii


def _face_resistance(h: np.ndarray, r: np.ndarray) -> np.ndarray:
    af = np.sqrt(np.clip(r * r - h * h, 0.0, None))
    with np.errstate(divide="ignore"):
        return np.abs(h) / (math.pi * r * r) + np.where(af > 0, (1.0 - af / r) / (4.0 * af), np.inf)


def _weighted_graph(centres, radii, links, extra_nodes: int = 0):
    """Overlap graph weighted by :func:`link_resistance`, with ``extra_nodes`` unlinked nodes
    after the droplets."""
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    d = np.linalg.norm(centres[links[:, 1]] - centres[links[:, 0]], axis=1)
    w = link_resistance(d, radii[links[:, 0]], radii[links[:, 1]])
    g = nx.Graph()
    g.add_nodes_from(range(len(radii) + extra_nodes))
    g.add_weighted_edges_from(zip(links[:, 0].tolist(), links[:, 1].tolist(), w.tolist()))
    return g


def _electrode_graph(centres, radii, links, length):
    """Weighted overlap graph plus virtual source (index n) and sink (index n + 1)."""
    n = len(radii)
    lo, hi = face_contacts(centres, radii, length)
    g = _weighted_graph(centres, radii, links, extra_nodes=2)
    src, snk = n, n + 1
    idx_lo, idx_hi = np.flatnonzero(lo), np.flatnonzero(hi)
    w_lo = _face_resistance(centres[idx_lo, 0], radii[idx_lo])
    w_hi = _face_resistance(centres[idx_hi, 0] - length, radii[idx_hi])
    g.add_weighted_edges_from((src, int(i), float(wi)) for i, wi in zip(idx_lo, w_lo))
    g.add_weighted_edges_from((int(i), snk, float(wi)) for i, wi in zip(idx_hi, w_hi))
    return g, src, snk


def least_resistance_path(centres: np.ndarray, radii: np.ndarray, links: np.ndarray,
                          length: float) -> list[int] | None:
    """Droplet indices of the electrode-to-electrode path of least resistance.

    Dijkstra on the overlap graph with the weights of :func:`link_resistance` and the face
    contacts of the module docstring.

    Returns:
        The droplets from the one cut by x = 0 to the one cut by x = L, or None when no path
        joins the faces.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    g, src, snk = _electrode_graph(centres, radii, links, length)
    try:
        nodes = nx.dijkstra_path(g, src, snk, weight="weight")
    except nx.NetworkXNoPath:
        return None
    return [int(v) for v in nodes[1:-1]]


def _as_indices(sel, n: int) -> np.ndarray:
    sel = np.asarray(sel)
    if sel.dtype == bool:
        return np.flatnonzero(sel)
    return sel.astype(np.int64).reshape(-1)


def backbone(n: int, links: np.ndarray, touch_lo: np.ndarray, touch_hi: np.ndarray) -> np.ndarray:
    """Droplets on at least one simple path between the electrodes (sorted indices).

    Biconnected-component construction: a virtual source joined to the droplets touching x = 0,
    a sink joined to those touching x = L, and an edge source–sink; the backbone is the
    biconnected component containing that edge. Dead ends, dangling side clusters and clusters
    that touch only one face drop out; loops between the electrodes stay.

    Args:
        n: number of droplets.
        links: (m, 2) overlap pairs.
        touch_lo, touch_hi: (n,) boolean masks (or index arrays) of droplets cut by x = 0, x = L.
    """
    src, snk = n, n + 1
    lo, hi = _as_indices(touch_lo, n), _as_indices(touch_hi, n)
    if len(lo) == 0 or len(hi) == 0:
        return np.zeros(0, dtype=np.int64)
    g = nx.Graph()
    g.add_nodes_from(range(n + 2))
    g.add_edges_from(np.asarray(links, dtype=np.int64).reshape(-1, 2).tolist())
    g.add_edges_from((src, int(i)) for i in lo)
    g.add_edges_from((int(i), snk) for i in hi)
    g.add_edge(src, snk)
    for comp in nx.biconnected_components(g):
        if src in comp and snk in comp:
            members = sorted(v for v in comp if v < n)
            # {s, t} alone (no droplet) means the electrodes are not joined.
            return np.asarray(members, dtype=np.int64)
    return np.zeros(0, dtype=np.int64)  # pragma: no cover - s–t edge is always in one component


def spanning_cluster(n: int, links: np.ndarray, touch_lo: np.ndarray, touch_hi: np.ndarray
                     ) -> np.ndarray:
    """Droplets of the connected clusters that touch both x = 0 and x = L (sorted indices)."""
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(np.asarray(links, dtype=np.int64).reshape(-1, 2).tolist())
    lo = np.zeros(n, dtype=bool)
    hi = np.zeros(n, dtype=bool)
    lo[_as_indices(touch_lo, n)] = True
    hi[_as_indices(touch_hi, n)] = True
    out = []
    for comp in nx.connected_components(g):
        idx = np.fromiter(comp, dtype=np.int64)
        if lo[idx].any() and hi[idx].any():
            out.append(idx)
    return np.sort(np.concatenate(out)) if out else np.zeros(0, dtype=np.int64)


def coordination_number(n: int, links: np.ndarray, nodes: np.ndarray | None = None) -> float:
    """Mean number of overlapping neighbours per droplet, 2|E|/|V|.

    Args:
        n: number of droplets.
        links: (m, 2) overlap pairs.
        nodes: restrict to the subgraph induced by these droplets (e.g. the backbone); default all.

    Returns:
        The mean degree (nan for an empty node set).
    """
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    if nodes is None:
        count, m = n, len(links)
    else:
        mask = np.zeros(n, dtype=bool)
        mask[np.asarray(nodes, dtype=np.int64)] = True
        count = int(mask.sum())
        m = int(np.count_nonzero(mask[links[:, 0]] & mask[links[:, 1]]))
    return 2.0 * m / count if count else float("nan")


def backbone_fraction(backbone_nodes: np.ndarray, n: int) -> float:
    """Fraction of all droplets that are on the backbone, |backbone|/n (nan for n = 0)."""
    return len(backbone_nodes) / n if n else float("nan")


def path_stats(centres: np.ndarray, radii: np.ndarray, links: np.ndarray, length: float,
               ends: tuple[int, int] | None = None) -> PathStats | None:
    """Statistics of the path of least resistance and of the backbone.

    * γ_path = Σ|Δx| / Σ|Δ⊥| over the path's links, Δ⊥ = √(Δy² + Δz²) (∞ when Σ|Δ⊥| = 0);
    * τ = (x₀ + Σ|cₖ₊₁ − cₖ| + (L − x_last)) / L: the centre-to-centre polyline, continued
      along x from the first and last centre to their faces (zero extra length for paths whose
      end droplets are centred on the faces, as in every deterministic family);
    * neck radii of the path's links, in R.

    Args:
        ends: the two droplets that are the electrodes (terminals in the end droplets) instead
            of the faces; then the path runs between them and τ = Σ|cₖ₊₁ − cₖ| / |x_last − x₀|.

    Returns:
        None when no path joins the faces (or the two end droplets).
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if ends is None:
        nodes = least_resistance_path(centres, radii, links, length)
        lo, hi = face_contacts(centres, radii, length)
    else:
        g = _weighted_graph(centres, radii, links)
        try:
            nodes = [int(v) for v in nx.dijkstra_path(g, ends[0], ends[1], weight="weight")]
        except nx.NetworkXNoPath:
            nodes = None
        lo, hi = np.array([ends[0]]), np.array([ends[1]])
    if nodes is None:
        return None
    p = centres[nodes]
    step = np.diff(p, axis=0)
    sx = float(np.abs(step[:, 0]).sum())
    sperp = float(np.hypot(step[:, 1], step[:, 2]).sum())
    gamma = sx / sperp if sperp > 0 else math.inf
    if ends is None:
        polyline = (float(np.linalg.norm(step, axis=1).sum()) + abs(p[0, 0])
                    + abs(length - p[-1, 0]))
    else:
        polyline = float(np.linalg.norm(step, axis=1).sum()) * length / abs(p[-1, 0] - p[0, 0])
    necks = neck_radius(np.linalg.norm(step, axis=1), radii[nodes[:-1]], radii[nodes[1:]])
    bb = backbone(len(radii), links, lo, hi)
    return PathStats(nodes=tuple(nodes), gamma_path=gamma, tortuosity=polyline / length,
                     n_necks=len(nodes) - 1,
                     neck_radii=tuple(float(a) for a in np.atleast_1d(necks)),
                     backbone=tuple(int(i) for i in bb))


def _circle_distances(points: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                      links: np.ndarray):
    """For each link with a proper neck, (k, distances of ``points`` from its neck circle).
    The neck of link (i, j) is the circle of radius a (:func:`neck_radius`) in the plane normal
    to e = (cⱼ − cᵢ)/d at cᵢ + xᵢe; the distance of p from it is √(s² + (ρ − a)²), with s the
    offset of p along e from that plane and ρ its distance from the axis."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    for k, (i, j) in enumerate(np.asarray(links, dtype=np.int64).reshape(-1, 2)):
        d = float(np.linalg.norm(centres[j] - centres[i]))
        a = float(neck_radius(d, radii[i], radii[j]))
        if a <= 0.0:
            continue
        e = (centres[j] - centres[i]) / d
        xi = (d * d + radii[i] ** 2 - radii[j] ** 2) / (2.0 * d)
        q = points - (centres[i] + xi * e)
        s = q @ e
        yield k, np.hypot(s, np.linalg.norm(q - s[:, None] * e, axis=1) - a)


def neck_distance(points: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                  links: np.ndarray) -> np.ndarray:
    """Distance of each of ``points`` (n, 3) from the nearest neck circle (inf without necks)."""
    out = np.full(len(np.asarray(points).reshape(-1, 3)), np.inf)
    for _, dist in _circle_distances(points, centres, radii, links):
        np.minimum(out, dist, out=out)
    return out


def nearest_neck(point, centres: np.ndarray, radii: np.ndarray, links: np.ndarray):
    """The neck circle nearest to ``point`` (all in R): ((i, j), distance), or None if no link
    has a proper neck (geometry of :func:`_circle_distances`)."""
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    best = min(((float(dist[0]), k) for k, dist in _circle_distances(point, centres, radii, links)),
               default=None)
    if best is None:
        return None
    return (int(links[best[1], 0]), int(links[best[1], 1])), best[0]
