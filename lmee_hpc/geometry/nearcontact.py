"""The near-tangent rule: no meshable scene has a hair-thin neck or gap between droplets.

Two droplets i, j at centre distance d are *near-tangent* when

    d_a < d < rᵢ + rⱼ + g_min,

where d_a = √(rᵢ² − a_min²) + √(rⱼ² − a_min²) is the distance at which their neck radius equals
a_min (d_a = rᵢ + rⱼ when a_min = 0): they either overlap with a neck thinner than a_min, or are
apart by a gap thinner than g_min (a_min, g_min in R, spec fields). Such a pair is only a problem
when its thin feature is on the liquid-metal surface, so a pair is a *violation* only if

* (overlapping) some point of its neck circle lies outside every other droplet, or
* (apart) the midpoint of the gap lies outside every other droplet.

A neck buried inside a third droplet, or a gap filled by one, has no thin feature to mesh.

Pairs the family links on purpose (the intended links of :mod:`.families`) are exempt: a thin
neck there is the user's choice (k = 1.99 gives a = 0.0999R and stays as it is). Custom and
random scenes have no intended links, so every pair is subject to the rule.

Resolution: each violating pair is moved by the smaller of the two moves that cure it, apart to
gap = g_min (d → rᵢ + rⱼ + g_min) or together to neck = a_min (d → d_a); a move is only offered
when its limit is positive (g_min > 0, a_min > 0). In a family that defines its path by intended
links (every deterministic family but custom) an unlinked pair is always moved *apart* when
g_min > 0 (``prefer_apart``): joining it would add a short circuit the family does not have,
change its path and γ, and leave a neck of radius a_min between droplets that the load pulls
apart or shears (the horseshoe k₁ = k₂ = 1.7, θ₁ = 90°, θ₂ = 80° has such a pair at 1.995 R;
joined to a 0.1 R neck, Newton inverted the neck cells in the first load step; moved apart to
2.1 R it runs). Both droplets move by half the change, in
opposite directions along their centre line; a droplet whose centre lies on an end face keeps its
x coordinate (its partner takes the whole x change), so paths still start and end on the faces
(if that cannot settle, the scene builder runs the rule again with all droplets free and
re-places the path's end droplets on the faces, see :func:`lmee_hpc.geometry.build`).
All violations of one sweep are moved at once (Jacobi; a droplet in several violations takes the
mean of its moves), which keeps mirror-symmetric scenes symmetric and never pushes a pair past
its limit, and sweeps repeat until none is left (at most ``max_sweeps``, else GeometryInvalid
naming a_min). The intended links may give a little (their length can change by the moves) but
never so far that their neck drops below a_min, or below the user's own neck when k already
makes it thinner (k = 1.99): a move that would stretch one further is undone by the same
projection, so the rule never breaks a family link nor thins a neck the user chose. Every moved
pair is reported with its first and final distance.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GeometryInvalid
from .graph import candidate_pairs
from .scene import AdjustedPair

__all__ = ["find_near_contacts", "neck_distance", "resolve_near_contacts"]

#: Distances within this of a limit count as meeting it (floating-point slack, in R).
TOL = 1e-9
#: Allowed stretch of an intended link while the rule moves droplets, in R.
LINK_TOL = 1e-9
_CIRCLE_SAMPLES = 48


def neck_distance(ri, rj, a_min: float):
    """Centre distance at which two spheres' neck radius equals a_min (outer branch), in R."""
    ri, rj = np.asarray(ri, dtype=float), np.asarray(rj, dtype=float)
    a = np.minimum(a_min, np.minimum(ri, rj))
    return np.sqrt(ri * ri - a * a) + np.sqrt(rj * rj - a * a)


def _covered(points: np.ndarray, owner: np.ndarray, centres, radii, tree, rmax) -> np.ndarray:
    """Whether each point lies strictly inside some droplet other than the pair owning it."""
    out = np.zeros(len(points), dtype=bool)
    hits = tree.query_ball_point(points, rmax)
    for p, (pt, cand) in enumerate(zip(points, hits)):
        cand = np.asarray(cand, dtype=np.int64)
        cand = cand[(cand != owner[p, 0]) & (cand != owner[p, 1])]
        if len(cand):
            dd = np.linalg.norm(centres[cand] - pt, axis=1)
            out[p] = bool(np.any(dd < radii[cand] - TOL))
    return out


def find_near_contacts(centres: np.ndarray, radii: np.ndarray, a_min: float, g_min: float,
                       exempt: set[tuple[int, int]] | None = None, prefer_apart: bool = False
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Violating near-tangent pairs (module docstring).

    Args:
        centres: (n, 3) centres, in R.
        radii: (n,) radii, in R.
        a_min, g_min: smallest neck radius and gap between unlinked droplets, in R.
        exempt: intended links (i < j) the rule does not apply to.
        prefer_apart: cure every violation by moving apart (to gap g_min) when g_min > 0,
            whichever move is smaller (families with intended links, module docstring).

    Returns:
        ``(pairs, d, target)``: (m, 2) violating pairs, their distances and the distance each
        should be moved to.
    """
    from scipy.spatial import cKDTree

    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    empty = (np.zeros((0, 2), dtype=np.int64), np.zeros(0), np.zeros(0))
    if len(radii) < 2 or (a_min <= 0 and g_min <= 0):
        return empty
    pairs, d = candidate_pairs(centres, radii, max(g_min, 0.0) + 2 * TOL)
    if exempt and len(pairs):
        keep = np.array([(int(i), int(j)) not in exempt for i, j in pairs], dtype=bool)
        pairs, d = pairs[keep], d[keep]
    ri, rj = radii[pairs[:, 0]], radii[pairs[:, 1]]
    touch = ri + rj
    d_a = neck_distance(ri, rj, a_min) if a_min > 0 else touch
    upper = touch + g_min
    # Closed at the tangent point when g_min = 0: tangency is a zero-radius neck.
    bad = (d > d_a + TOL) & ((d < upper - TOL) | ((g_min <= 0) & (d <= touch + TOL)))
    bad &= d > np.abs(ri - rj)  # engulfed pairs are a degeneracy, not a near-tangency
    pairs, d, ri, rj, d_a, upper = pairs[bad], d[bad], ri[bad], rj[bad], d_a[bad], upper[bad]
    if not len(pairs):
        return empty
    # Is the thin feature on the LM surface?
    ci, cj = centres[pairs[:, 0]], centres[pairs[:, 1]]
    u = (cj - ci) / d[:, None]
    overlapping = d < ri + rj
    tree = cKDTree(centres)
    rmax = float(radii.max())
    exposed = np.zeros(len(pairs), dtype=bool)
    # Gap: midpoint of the gap segment.
    gi = np.flatnonzero(~overlapping)
    if len(gi):
        mid = ci[gi] + u[gi] * (ri[gi] + 0.5 * (d[gi] - ri[gi] - rj[gi]))[:, None]
        exposed[gi] = ~_covered(mid, pairs[gi], centres, radii, tree, rmax)
    # Neck: samples of the circle of intersection.
    ni = np.flatnonzero(overlapping)
    if len(ni):
        xi = (d[ni] ** 2 + ri[ni] ** 2 - rj[ni] ** 2) / (2 * d[ni])
        a = np.sqrt(np.clip(ri[ni] ** 2 - xi ** 2, 0.0, None))
        e1 = np.cross(u[ni], np.where(np.abs(u[ni, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
        e1 /= np.linalg.norm(e1, axis=1)[:, None]
        e2 = np.cross(u[ni], e1)
        phi = np.linspace(0, 2 * math.pi, _CIRCLE_SAMPLES, endpoint=False)
        ring = (np.cos(phi)[None, :, None] * e1[:, None, :]
                + np.sin(phi)[None, :, None] * e2[:, None, :])
        pts = (ci[ni] + u[ni] * xi[:, None])[:, None, :] + a[:, None, None] * ring
        owner = np.repeat(pairs[ni], _CIRCLE_SAMPLES, axis=0)
        cov = _covered(pts.reshape(-1, 3), owner, centres, radii, tree, rmax)
        exposed[ni] = ~cov.reshape(len(ni), _CIRCLE_SAMPLES).all(axis=1)
    # Target: the nearer cure that is on offer.
    move_apart = np.where(g_min > 0, upper - d, np.inf)
    move_together = np.where(a_min > 0 and not (prefer_apart and g_min > 0), d - d_a, np.inf)
    # Aim a hair past the limit so the settled distance satisfies it despite round-off.
    target = np.where(move_apart <= move_together, upper + 2 * TOL, d_a - 2 * TOL)
    return pairs[exposed], d[exposed], target[exposed]


def resolve_near_contacts(centres: np.ndarray, radii: np.ndarray, a_min: float, g_min: float,
                          exempt: set[tuple[int, int]] | None = None,
                          pinned_x: np.ndarray | None = None, rigid: np.ndarray | None = None,
                          max_sweeps: int = 500, parameter: str = "a_min",
                          prefer_apart: bool = False
                          ) -> tuple[np.ndarray, tuple[AdjustedPair, ...]]:
    """Apply the near-tangent rule until no violation is left.

    Args:
        centres: (n, 3) centres, in R (not modified).
        radii: (n,) radii, in R.
        a_min, g_min: limits, in R.
        exempt: intended links (i < j) exempt from the rule.
        pinned_x: (n,) mask of droplets whose x must not change (centred on an end face).
        rigid: (m, 2) links whose neck may not thin below a_min, or below its starting radius
            if that is thinner already (the intended links: a move that would stretch one
            further is undone by pulling its droplets back together in the same Jacobi sweeps,
            so the rule never breaks a family link nor thins a neck the user chose).
        max_sweeps: bound on the number of Jacobi sweeps.
        parameter: spec field named when the rule does not converge.
        prefer_apart: see :func:`find_near_contacts`.

    Returns:
        ``(new_centres, adjusted)``: the moved centres and one :class:`AdjustedPair` per pair
        that was moved (distance before the first and after the last sweep).

    Raises:
        GeometryInvalid: violations remain after ``max_sweeps`` sweeps.
    """
    c = np.array(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    pin = np.zeros(len(c), dtype=bool) if pinned_x is None else np.asarray(pinned_x, dtype=bool)
    rp = np.zeros((0, 2), dtype=np.int64) if rigid is None else np.asarray(
        rigid, dtype=np.int64).reshape(-1, 2)
    # An intended link may stretch until its neck reaches a_min (or its own starting neck, if
    # that is thinner already), never further.
    r0 = np.linalg.norm(c[rp[:, 1]] - c[rp[:, 0]], axis=1)
    if a_min > 0 and len(rp):
        r0 = np.maximum(r0, neck_distance(radii[rp[:, 0]], radii[rp[:, 1]], a_min))
    first: dict[tuple[int, int], tuple[float, str]] = {}
    for _ in range(max_sweeps):
        pairs, d, target = find_near_contacts(c, radii, a_min, g_min, exempt, prefer_apart)
        dl = np.linalg.norm(c[rp[:, 1]] - c[rp[:, 0]], axis=1)
        off = dl - r0 > LINK_TOL
        if not len(pairs) and not off.any():
            break
        for (i, j), dd in zip(pairs.tolist(), d.tolist()):
            if (i, j) not in first:
                why = ("neck below a_min" if dd < radii[i] + radii[j] else "gap below g_min")
                first[(i, j)] = (dd, why)
        pairs = np.concatenate([pairs, rp[off]])
        d = np.concatenate([d, dl[off]])
        target = np.concatenate([target, r0[off]])
        u = (c[pairs[:, 1]] - c[pairs[:, 0]]) / d[:, None]
        half = 0.5 * (target - d)[:, None] * u
        disp_i, disp_j = -half, half.copy()
        # A pinned droplet keeps x; its partner is then moved the whole x change instead.
        pi, pj = pin[pairs[:, 0]], pin[pairs[:, 1]]
        disp_j[pi & ~pj, 0] -= disp_i[pi & ~pj, 0]
        disp_i[pj & ~pi, 0] -= disp_j[pj & ~pi, 0]
        disp_i[pi, 0] = 0.0
        disp_j[pj, 0] = 0.0
        delta = np.zeros_like(c)
        np.add.at(delta, pairs[:, 0], disp_i)
        np.add.at(delta, pairs[:, 1], disp_j)
        # A droplet in several moves takes their mean, so no pair is pushed past its limit
        # and a symmetric set of pushes stays symmetric.
        count = np.bincount(pairs.ravel(), minlength=len(c))
        c += delta / np.maximum(count, 1)[:, None]
    else:
        pairs, _, _ = find_near_contacts(c, radii, a_min, g_min, exempt, prefer_apart)
        dl = np.linalg.norm(c[rp[:, 1]] - c[rp[:, 0]], axis=1)
        if len(pairs) or np.any(dl - r0 > LINK_TOL):
            i, j = pairs[0] if len(pairs) else rp[np.argmax(dl - r0)]
            raise GeometryInvalid(
                f"near-tangent rule (a_min = {a_min}, g_min = {g_min}) did not settle after "
                f"{max_sweeps} sweeps ({len(pairs)} pairs left, e.g. droplets {i} and {j}); "
                f"change {parameter} or g_min", parameter=parameter)
    adjusted = tuple(
        AdjustedPair(i=i, j=j, distance_before=before,
                     distance_after=float(np.linalg.norm(c[j] - c[i])), reason=why)
        for (i, j), (before, why) in sorted(first.items()))
    return c, adjusted
