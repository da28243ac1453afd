"""Rounded neck rims: one ring of revolution per neck, fused with the spheres.

Lengths in R, volumes in R³. Pure NumPy: the mesher (:mod:`lmee_hpc.mesh.lm`) builds the rings
this module plans, and checks OpenCASCADE's fused solid against :func:`rims_volume`.

**Why.** A union of spheres has a sharp re-entrant circular edge at every neck. A liquid has no
sharp edge, and the model's answer depends on that edge: a thin sharp neck does not converge under
mesh refinement (two droplets at k = 1.9: ΔΩ/Ω0(1.1) = 0.2293, 0.2326, 0.2370 as the neck cells
shrink from 0.16 to 0.05 R) and paths lose stability on it (the k = 1.7 reference chain turns
unstable at λ = 1.625 with its softest mode on one rim). A rim rounded with radius ρ ≥ 0.1 R
converges (4e-4) and the same chain reaches λ = 2 on a stable path. Every neck is therefore
rounded by default, ρ = ``mesh.neck_fillet`` = 0.15 R.

**The ring of one neck.** In the meridional half-plane of the link i → j (axial coordinate s from
cᵢ along e = (cⱼ − cᵢ)/d, radial coordinate r ≥ 0) the spheres are circles of radii rᵢ at s = 0
and rⱼ at s = d, meeting at the neck point (xᵢ, a), xᵢ = (d² + rᵢ² − rⱼ²)/(2d). The rim is an arc
of a circle of radius ρ rolled into the groove. A circle tangent to both spheres gives the
classical fillet, but a solid that touches a sphere tangentially along a whole circle is exactly
what OpenCASCADE's booleans handle worst. So the rim circle is placed to cross each sphere at a
small angle β = :data:`RIM_CROSSING` instead: its centre F = (s_f, r_f) is at distance Dᵢ from cᵢ
and Dⱼ from cⱼ with

    Dᵢ² = rᵢ² + ρ² + 2rᵢρ cos β,    Dⱼ² = rⱼ² + ρ² + 2rⱼρ cos β

(β = 0 is the tangent fillet). The LM surface then turns by β where the rim meets a sphere: the
elastomer sees a convex corner of 180° − β there and the liquid metal a corner of 180° + β,
whose field singularity r^(π/(π+β) − 1) is negligible (exponent −0.05 at β = 10°). The *ring
solid* handed to the mesher is the revolution about the link axis of the curvilinear triangle
bounded by the rim arc between Yᵢ and Yⱼ (the points of the rim circle deepest inside each
sphere, on the lines F → cᵢ and F → cⱼ) and the segments Yⱼ → M → Yᵢ, M = (xᵢ, a/2): both
segments lie inside a sphere (convexity), so the ring only adds the groove between the spheres
and the arc, and its boundary crosses every sphere transversally. Its *added region* — what it
adds to the union of spheres — is {sᵢ* ≤ s ≤ sⱼ*, r_union(s) ≤ r ≤ r_arc(s)}, with
r_arc(s) = r_f − √(ρ² − (s − s_f)²), r_union(s) the outer of the two sphere profiles and sᵢ*, sⱼ*
where the arc crosses them. The narrowest section of a rounded neck is r_f − ρ, wider than the
sharp neck a (k = 1.7, ρ = 0.15 R: 0.62 R against 0.53 R).

**Shallow creases get no rim.** Where two droplets overlap deeply the surface turns at the
neck by a small angle δ (cos δ = (rᵢ² + rⱼ² − d²)/(2rᵢrⱼ)). Below δ = 3β = 30° a rim's arc
would turn by less than β between its two corners of β, a sliver no mesh resolves, while the
crease is mild (the LM corner 180° + δ: exponent ≥ −0.14); such necks stay as they are (ρ = 0,
with the reason).

**When a ring of ρ cannot exist** (:func:`plan_rims`). Only the exposed part of a rim counts
(the part not buried in another droplet). A rim must not bridge a gap: it stays at least g_min
from every droplet that overlaps neither of its own (else it would join droplets the scene keeps
apart). Two rims that do not meet must stay g_min apart (the elastomer between them would be a
sliver the mesher cannot resolve), or, on the same droplet, leave a band of its surface at least
:data:`RIM_BAND`·g_min wide; rims of unrelated necks must not meet. Such a neck gets ρ × 0.8, repeatedly, down to :data:`RHO_FLOOR`; a neck
that still fails stays sharp (ρ = 0). Rings of mirror-image necks get the same ρ (the smaller
one), so a mirror-symmetric scene stays symmetric. Every neck's ρ is recorded.

**Volume** (:func:`rims_volume`). The volume a ring adds is ∫∫ 2π r μ(s, r)/(2π) dr ds over its
added region, where μ(s, r) is the angle of the circle of radius r at axial position s (about the
link axis) that lies inside the box and outside every other droplet. μ is exact: each droplet and
each box face excludes one arc of the circle, a constraint A cos φ + B sin φ > C. Rings that meet
other rings (junctions of three mutually overlapping droplets, the branches of a pentahedral
scene) must not count the shared part twice: ring m counts only what lies outside rings 0…m − 1,
on every quadrature circle the share that earlier rings already hold is taken off, measured on
N_φ sample angles spread over the (exact) arcs of the circle inside the axial slab that holds
each earlier ring. The (s, r) integral is a Gauss–Legendre rule on each half of the added region
(split at the neck plane). :func:`rims_volume` evaluates the rule twice (n and 2n points, N_φ and
2N_φ angles) and returns the finer value with their difference as its error; for an isolated ring
the rule agrees with the closed form :func:`ring_closed_form` to ~1e-13.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from .volume import _exposed_arcs, _frames

__all__ = ["MEETING_MASS_ALLOWANCE", "RHO_FLOOR", "RIM_CROSSING", "Ring", "SHALLOW_CREASE",
           "crease_angle", "make_ring", "plan_rims", "ring_closed_form", "ring_gain", "ring_profile",
           "rims_volume"]

#: angle (rad) at which a rim arc crosses its spheres; 0 would be the tangent fillet
RIM_CROSSING = math.radians(10.0)
#: a neck whose crease turns by less than this (rad) gets no rim: the rim's arc would turn by
#: less than RIM_CROSSING between its two 10° corners, a sliver of arc length below ρβ (0.026 R
#: at ρ = 0.15 R) that no mesh resolves, while the crease itself is mild (the LM corner of
#: 180° + δ has the field singularity r^(π/(π+δ) − 1), exponent ≥ −0.14); only deeply
#: overlapping droplets have such creases (equal radii: d < 2 sin 15° = 0.52 R), as in dense
#: penetrable clusters, where such a sliver rim made the interface fold at λ = 1.2
SHALLOW_CREASE = 3.0 * RIM_CROSSING
#: smallest rim radius (R) a neck is reduced to before it is left sharp
RHO_FLOOR = 0.02
#: factor applied to the rim radius of a neck whose ring cannot exist
RHO_STEP = 0.8
#: two rims on the same droplet must meet or leave a band of its surface at least this
#: fraction of g_min wide between them (a narrower band would need cells far below h)
RIM_BAND = 0.25
#: OpenCASCADE's mass properties of solids whose rims meet are inexact: measured on a junction of
#: three droplets (pentahedral, θ = 40°, ρ = 0.096 R), getMass was off by 1e-4 to 1.9e-3 R³ (up
#: to 7 % of the three rims' volume) over eight seam orientations, while the same solid meshed
#: with curved (second-order) cells agrees with :func:`rims_volume` to 7e-6 R³; the volume
#: checks allow this fraction of the volume of every rim that meets another
MEETING_MASS_ALLOWANCE = 0.25
_ARC_SAMPLES = 17
_PHI_SAMPLES = 48


@dataclass(frozen=True)
class Ring:
    """The rim of the neck of droplets i and j (module docstring), lengths in R.

    Attributes:
        i, j: the droplets (the meridional coordinate s runs from cᵢ towards cⱼ).
        rho: rim radius ρ (0: the neck stays sharp; then no ring is built).
        origin, axis, u: cᵢ, the unit link axis e, and a unit vector ⟂ e spanning the meridional
            half-plane of the profile points (3-vectors).
        d, ri, rj: centre distance and radii.
        centre: (s_f, r_f) of the rim circle.
        y_i, y_j, m: profile corners (s, r): deepest rim points in spheres i and j, inner corner.
        x_i, a: neck plane position and sharp neck radius.
        s_i, s_j: axial span of the added region (where the arc leaves sphere i, enters sphere j).
        reason: why ρ is smaller than asked ("" if it is not).
        meets: whether this rim meets another one (at a junction of overlapping droplets).
    """

    i: int
    j: int
    rho: float
    origin: tuple[float, float, float]
    axis: tuple[float, float, float]
    u: tuple[float, float, float]
    d: float
    ri: float
    rj: float
    centre: tuple[float, float] = (0.0, 0.0)
    y_i: tuple[float, float] = (0.0, 0.0)
    y_j: tuple[float, float] = (0.0, 0.0)
    m: tuple[float, float] = (0.0, 0.0)
    x_i: float = 0.0
    a: float = 0.0
    s_i: float = 0.0
    s_j: float = 0.0
    reason: str = ""
    meets: bool = False

    def point(self, s, r, phi=0.0) -> np.ndarray:
        """3-D point(s) at meridional coordinates (s, r) and azimuth φ about the link axis."""
        e, u = np.asarray(self.axis), np.asarray(self.u)
        v = np.cross(e, u)
        s, r, phi = np.broadcast_arrays(np.asarray(s, float), np.asarray(r, float),
                                        np.asarray(phi, float))
        return (np.asarray(self.origin) + s[..., None] * e
                + r[..., None] * (np.cos(phi)[..., None] * u + np.sin(phi)[..., None] * v))

    def meridional(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, r) of 3-D points in this ring's link coordinates."""
        q = np.asarray(points, float) - np.asarray(self.origin)
        s = q @ np.asarray(self.axis)
        r = np.linalg.norm(q - s[..., None] * np.asarray(self.axis), axis=-1)
        return s, r

    def r_arc(self, s):
        """Radius of the rim arc at axial position s."""
        sf, rf = self.centre
        return rf - np.sqrt(np.clip(self.rho ** 2 - (np.asarray(s) - sf) ** 2, 0.0, None))

    def r_union(self, s):
        """Radius of the union of the two spheres' surfaces at axial position s (outer one)."""
        s = np.asarray(s, float)
        ri2 = self.ri ** 2 - s ** 2
        rj2 = self.rj ** 2 - (s - self.d) ** 2
        return np.sqrt(np.clip(np.maximum(ri2, rj2), 0.0, None))

    def added(self, points: np.ndarray) -> np.ndarray:
        """Mask of the points inside this ring's added region (outside spheres i and j)."""
        if self.rho <= 0.0:
            return np.zeros(np.shape(points)[:-1], dtype=bool)
        q = np.asarray(points, float) - np.asarray(self.origin)
        s = q @ np.asarray(self.axis)
        r2 = np.einsum("...k,...k->...", q, q) - s * s
        out = (s >= self.s_i) & (s <= self.s_j)
        out &= r2 >= np.maximum(self.ri ** 2 - s * s, self.rj ** 2 - (s - self.d) ** 2)
        if out.any():
            sf, rf = self.centre
            sel = np.flatnonzero(out.ravel())
            ss = s.ravel()[sel]
            top = rf - np.sqrt(np.clip(self.rho ** 2 - (ss - sf) ** 2, 0.0, None))
            keep = r2.ravel()[sel] <= top * top
            flat = out.ravel()
            flat[sel[~keep]] = False
            out = flat.reshape(out.shape)
        return out

    def arc_points(self, n_arc: int = _ARC_SAMPLES, n_phi: int = _PHI_SAMPLES) -> np.ndarray:
        """(n_arc·n_phi, 3) points on the rim surface (the revolved arc between s_i and s_j)."""
        s = np.linspace(self.s_i, self.s_j, n_arc)
        phi = np.linspace(0.0, 2.0 * math.pi, n_phi, endpoint=False)
        S, P = np.meshgrid(s, phi, indexing="ij")
        return self.point(S, self.r_arc(S), P).reshape(-1, 3)

    def arc_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance of 3-D points from the rim surface (the revolved arc), exact."""
        s, r = self.meridional(points)
        sf, rf = self.centre
        ang = np.arctan2(r - rf, s - sf)  # angle of the point seen from the rim centre
        a0 = math.atan2(self.y_i[1] - rf, self.y_i[0] - sf)
        a1 = math.atan2(self.y_j[1] - rf, self.y_j[0] - sf)
        # the arc runs counter-clockwise from a0 (≈ −π) to a1 (> −π/2) through −π/2
        on_arc = (ang >= a0) & (ang <= a1)
        radial = np.abs(np.hypot(s - sf, r - rf) - self.rho)
        ends = np.minimum(np.hypot(s - self.y_i[0], r - self.y_i[1]),
                          np.hypot(s - self.y_j[0], r - self.y_j[1]))
        return np.where(on_arc, radial, ends)

    def lowered(self, reason: str) -> "Ring":
        """The same neck with ρ × :data:`RHO_STEP` (0 below :data:`RHO_FLOOR`)."""
        new = self.rho * RHO_STEP
        ring = make_ring(self.i, self.j, self.origin,
                         np.asarray(self.origin) + self.d * np.asarray(self.axis), self.ri,
                         self.rj, new if new >= RHO_FLOOR else 0.0, reason)
        return replace(ring, meets=self.meets and ring.rho > 0.0)

    @property
    def extent(self) -> tuple[np.ndarray, float]:
        """A ball (centre, radius) that contains the ring solid."""
        corners = np.array([self.y_i, self.y_j, self.m,
                            (self.centre[0], self.centre[1] - self.rho)])
        mid = 0.5 * (self.y_i[0] + self.y_j[0])
        c = np.asarray(self.origin) + mid * np.asarray(self.axis)
        rad = float(np.max(np.hypot(corners[:, 0] - mid, corners[:, 1])))
        return c, rad


def ring_profile(d: float, ri: float, rj: float, rho: float, beta: float = RIM_CROSSING) -> dict:
    """Meridional profile of the rim of two spheres (module docstring).

    Args:
        d: centre distance, ri, rj: radii (|ri − rj| < d < ri + rj), rho: rim radius, beta:
            crossing angle (rad).

    Returns:
        dict with ``centre``, ``y_i``, ``y_j``, ``m``, ``x_i``, ``a``, ``s_i``, ``s_j``.
    """
    Di2 = ri * ri + rho * rho + 2.0 * ri * rho * math.cos(beta)
    Dj2 = rj * rj + rho * rho + 2.0 * rj * rho * math.cos(beta)
    sf = (d * d + Di2 - Dj2) / (2.0 * d)
    rf = math.sqrt(max(Di2 - sf * sf, 0.0))
    F = np.array([sf, rf])
    y_i = F - rho * F / math.sqrt(Di2)
    y_j = F + rho * (np.array([d, 0.0]) - F) / math.sqrt(Dj2)
    x_i = (d * d + ri * ri - rj * rj) / (2.0 * d)
    a = math.sqrt(max(ri * ri - x_i * x_i, 0.0))

    def crossing(c: float, rc: float, D: float, sign: float) -> float:
        # intersections of the rim circle with the sphere circle (centre (c, 0), radius rc):
        # on the line F → centre at distance t from F, offset ± h; the one towards the neck
        ex = (np.array([c, 0.0]) - F) / D
        t = (D * D + rho * rho - rc * rc) / (2.0 * D)
        h = math.sqrt(max(rho * rho - t * t, 0.0))
        n = np.array([-ex[1], ex[0]])
        p1, p2 = F + t * ex + h * n, F + t * ex - h * n
        return float(max(p1[0], p2[0]) if sign > 0 else min(p1[0], p2[0]))

    s_i = crossing(0.0, ri, math.sqrt(Di2), +1.0)
    s_j = crossing(d, rj, math.sqrt(Dj2), -1.0)
    return {"centre": (float(sf), float(rf)), "y_i": tuple(map(float, y_i)),
            "y_j": tuple(map(float, y_j)), "m": (float(x_i), 0.5 * a), "x_i": float(x_i),
            "a": float(a), "s_i": s_i, "s_j": s_j}


def make_ring(i: int, j: int, ci, cj, ri: float, rj: float, rho: float, reason: str = "") -> Ring:
    """The :class:`Ring` of droplets i and j with rim radius ``rho`` (0: sharp)."""
    ci, cj = np.asarray(ci, float), np.asarray(cj, float)
    d = float(np.linalg.norm(cj - ci))
    e = (cj - ci) / d
    u, _ = _frames(e)
    base = dict(i=int(i), j=int(j), rho=float(rho), origin=tuple(map(float, ci)),
                axis=tuple(map(float, e)), u=tuple(map(float, u)), d=d, ri=float(ri),
                rj=float(rj), reason=reason)
    if rho <= 0.0:
        x_i = (d * d + ri * ri - rj * rj) / (2.0 * d)
        return Ring(**base, x_i=x_i, a=math.sqrt(max(ri * ri - x_i * x_i, 0.0)))
    return Ring(**base, **ring_profile(d, ri, rj, rho))


def ring_closed_form(ring: Ring) -> float:
    """Volume the ring adds to the union of its two spheres alone (no other droplet, no box),
    in closed form: π∫(r_arc² − r_union²) ds over its added region, with
    ∫ r_arc² dt = (r_f² + ρ²)t − t³/3 − r_f(t√(ρ² − t²) + ρ² asin(t/ρ)), t = s − s_f."""
    if ring.rho <= 0.0:
        return 0.0
    sf, rf, rho, d = ring.centre[0], ring.centre[1], ring.rho, ring.d

    def top(s):
        t = s - sf
        root = math.sqrt(max(rho * rho - t * t, 0.0))
        return ((rf * rf + rho * rho) * t - t ** 3 / 3.0
                - rf * (t * root + rho * rho * math.asin(max(-1.0, min(1.0, t / rho)))))

    def sph_i(s):
        return ring.ri ** 2 * s - s ** 3 / 3.0

    def sph_j(s):
        return ring.rj ** 2 * (s - d) - (s - d) ** 3 / 3.0

    xi, s0, s1 = ring.x_i, ring.s_i, ring.s_j
    return math.pi * ((top(xi) - top(s0)) - (sph_i(xi) - sph_i(s0))
                      + (top(s1) - top(xi)) - (sph_j(s1) - sph_j(xi)))


# ---------------------------------------------------------------------------------------------
# Planning: the rim radius of every neck


def _mirror_partner(links: np.ndarray, centres: np.ndarray, mirror: tuple[str, ...]) -> list:
    """For each link, the indices of its mirror images (under each plane of ``mirror``)."""
    from scipy.spatial import cKDTree

    n_links = len(links)
    out = [[] for _ in range(n_links)]
    if not mirror or not n_links:
        return out
    mids = 0.5 * (centres[links[:, 0]] + centres[links[:, 1]])
    tree = cKDTree(mids)
    for name in mirror:
        axis = {"y": 1, "z": 2}[name]
        img = mids.copy()
        img[:, axis] *= -1.0
        dist, idx = tree.query(img)
        for k in range(n_links):
            if dist[k] < 1e-7 and idx[k] != k:
                out[k].append(int(idx[k]))
    return out


class _Checker:
    """The rules of :func:`plan_rims` (module docstring), with each ring's samples and its
    verdict against the droplets cached, so that after lowering a few rims only they are
    looked at again. Only the parts of a rim outside every other droplet (its exposed samples)
    count."""

    def __init__(self, centres, radii, nbrs, g_min: float):
        from scipy.spatial import cKDTree

        self.centres, self.radii, self.nbrs, self.g_min = centres, radii, nbrs, g_min
        self.tree = cKDTree(centres)
        self.rmax = float(radii.max())
        self._own: dict[int, tuple] = {}  # id(ring) → (ring, exposed samples, verdict)

    def _ring(self, ring: Ring):
        hit = self._own.get(id(ring))
        if hit is not None and hit[0] is ring:
            return hit[1], hit[2]
        centres, radii, g_min = self.centres, self.radii, self.g_min
        pts = ring.arc_points()
        c, rad = ring.extent
        cand = [q for q in self.tree.query_ball_point(c, rad + self.rmax + g_min)
                if q not in (ring.i, ring.j)]
        dist = (np.linalg.norm(pts[:, None, :] - centres[cand][None, :, :], axis=2)
                - radii[cand][None, :]) if cand else np.zeros((len(pts), 0))
        inside = dist <= 0.0
        exposed = ~inside.any(axis=1)
        # a rim must not reach a droplet that touches neither of its own: the parts of the rim
        # not buried in another droplet stay at least g_min from it
        own = np.array([q in self.nbrs[ring.i] or q in self.nbrs[ring.j] for q in cand],
                       dtype=bool)
        others_in = inside.sum(axis=1)
        verdict = None
        for col in np.flatnonzero(~own):
            alone = exposed | (inside[:, col] & (others_in == 1))
            gap = float(dist[alone, col].min()) if alone.any() else math.inf
            if gap < g_min:
                verdict = (f"its rim would come within {max(gap, 0.0):.3g} R of droplet "
                           f"{cand[col]}, which it does not touch (g_min = {g_min:g} R)")
                break
        from scipy.spatial import cKDTree

        keep = pts[exposed]
        out = (keep, cKDTree(keep) if len(keep) else None)
        self._own[id(ring)] = (ring, out, verdict)
        return out, verdict

    def __call__(self, rings: list[Ring], only: set[int] | None = None
                 ) -> tuple[dict[int, str], set[int]]:
        """(rings that cannot exist, with the reason; rings that meet another rim), looking
        only at pairs that involve a ring of ``only`` (all when None)."""
        from scipy.spatial import cKDTree

        g_min, nbrs = self.g_min, self.nbrs
        bad: dict[int, str] = {}
        meeting: set[int] = set()
        live = [k for k, r in enumerate(rings) if r.rho > 0.0]
        exposed = {}
        for k in live:
            exposed[k], verdict = self._ring(rings[k])
            if verdict is not None:
                bad[k] = verdict
        if len(live) < 2:
            return bad, meeting
        balls = [rings[k].extent for k in live]
        cs = np.array([b[0] for b in balls])
        rs = np.array([b[1] for b in balls])
        for a_idx, b_idx in cKDTree(cs).query_pairs(2.0 * float(rs.max()) + g_min):
            ka, kb = live[a_idx], live[b_idx]
            if only is not None and ka not in only and kb not in only:
                continue
            if np.linalg.norm(cs[a_idx] - cs[b_idx]) > rs[a_idx] + rs[b_idx] + g_min:
                continue
            ra, rb = rings[ka], rings[kb]
            (pa, ta), (pb, _) = exposed[ka], exposed[kb]
            if not len(pa) or not len(pb):
                continue
            meet = bool(rb.added(pa).any() or ra.added(pb).any())
            if meet:
                meeting.update((ka, kb))
            shared = bool({ra.i, ra.j} & {rb.i, rb.j})
            related = shared or bool({rb.i, rb.j} & (nbrs[ra.i] | nbrs[ra.j]))
            limit = RIM_BAND * g_min if shared else g_min
            gap = math.inf if meet else float(ta.query(pb, distance_upper_bound=limit)[0].min())
            if meet and not related:
                why = "its rim would meet the rim of droplets {} and {}, which it does not touch"
            elif not meet and gap < limit:
                why = (f"its rim would pass {gap:.3g} R from the rim of droplets {{}} and {{}} "
                       f"without meeting it (at least {limit:.3g} R)")
            else:
                continue
            bad.setdefault(ka, why.format(rb.i, rb.j))
            bad.setdefault(kb, why.format(ra.i, ra.j))
        return bad, meeting


def crease_angle(d: float, ri: float, rj: float) -> float:
    """Angle (rad) by which the surface of a union of two spheres turns at their neck: the
    angle between the spheres' outward normals there, cos δ = (rᵢ² + rⱼ² − d²)/(2rᵢrⱼ)."""
    return math.acos(max(-1.0, min(1.0, (ri * ri + rj * rj - d * d) / (2.0 * ri * rj))))


def plan_rims(centres: np.ndarray, radii: np.ndarray, links: np.ndarray, rho: float,
              g_min: float, mirror: tuple[str, ...] = ()) -> list[Ring]:
    """The ring of every neck, with the largest ρ ≤ ``rho`` that can exist (module docstring).

    Args:
        centres, radii: droplets, in R; links: (m, 2) overlapping pairs; rho: requested rim
            radius (0: every neck sharp); g_min: smallest gap the scene allows, in R;
            mirror: mirror planes of the scene (mirror-image necks get the same ρ).

    Returns:
        One :class:`Ring` per link, in the order of ``links``.
    """
    from scipy.spatial import cKDTree

    centres = np.asarray(centres, float).reshape(-1, 3)
    radii = np.asarray(radii, float).reshape(-1)
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    if rho <= 0.0 or not len(links):
        return [make_ring(i, j, centres[i], centres[j], radii[i], radii[j], 0.0)
                for i, j in links]
    nbrs = [set() for _ in range(len(radii))]
    for i, j in links:
        nbrs[i].add(int(j))
        nbrs[j].add(int(i))
    rhos = np.full(len(links), float(rho))
    reasons = [""] * len(links)
    for k, (i, j) in enumerate(links):
        turn = crease_angle(float(np.linalg.norm(centres[j] - centres[i])), radii[i], radii[j])
        if turn < SHALLOW_CREASE:
            rhos[k] = 0.0
            reasons[k] = (f"no rim: the crease turns by {math.degrees(turn):.1f}° only (below "
                          f"{math.degrees(SHALLOW_CREASE):g}°; its rim would be a sliver)")
    partners = _mirror_partner(links, centres, mirror)
    check = _Checker(centres, radii, nbrs, g_min)

    def build(k: int) -> Ring:
        i, j = links[k]
        return make_ring(i, j, centres[i], centres[j], radii[i], radii[j], rhos[k], reasons[k])

    rings = [build(k) for k in range(len(links))]
    changed: set[int] | None = None
    for _ in range(60):
        bad, _ = check(rings, changed)
        if not bad:
            break
        changed = set()
        for k, why in bad.items():
            for kk in (k, *partners[k]):
                if kk in changed:
                    continue
                changed.add(kk)
                new = rhos[kk] * RHO_STEP
                rhos[kk] = new if new >= RHO_FLOOR else 0.0
                reasons[kk] = f"ρ lowered from {rho:g} R: {why}"
        for kk in changed:
            rings[kk] = build(kk)
    # mirror images: the same (smallest) ρ
    for k in range(len(links)):
        for kk in partners[k]:
            if rhos[kk] != rhos[k]:
                low = min(rhos[k], rhos[kk])
                for m in (k, kk):
                    if rhos[m] != low:
                        rhos[m] = low
                        reasons[m] = reasons[m] or f"ρ matched to its mirror image ({low:g} R)"
                        rings[m] = build(m)
    _, meeting = check(rings)
    return [replace(r, meets=k in meeting) for k, r in enumerate(rings)]


# ---------------------------------------------------------------------------------------------
# Volume


@functools.lru_cache(maxsize=None)
def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [0, 1] (cached; the arrays are read-only)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    x.flags.writeable = w.flags.writeable = False
    return x, w


def _nodes(ring: Ring, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss nodes (s, r) and weights (2π r ds dr) of the ring's added region."""
    xs, ws = _gauss(n)
    S, Rr, W = [], [], []
    for a, b in ((ring.s_i, ring.x_i), (ring.x_i, ring.s_j)):
        if b <= a:
            continue
        s = a + (b - a) * xs
        lo, hi = ring.r_union(s), ring.r_arc(s)
        width = np.clip(hi - lo, 0.0, None)
        r = lo[:, None] + width[:, None] * xs[None, :]
        w = (b - a) * ws[:, None] * width[:, None] * ws[None, :] * 2.0 * math.pi * r
        S.append(np.broadcast_to(s[:, None], r.shape).ravel())
        Rr.append(r.ravel())
        W.append(w.ravel())
    if not S:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return np.concatenate(S), np.concatenate(Rr), np.concatenate(W)


def _free_fraction(ring: Ring, s: np.ndarray, r: np.ndarray, others: np.ndarray,
                   centres: np.ndarray, radii: np.ndarray, lo, hi) -> np.ndarray:
    """Fraction of each circle (s, r) about the link axis inside the box and outside the
    droplets ``others`` (exact, from the excluded arcs)."""
    e, u = np.asarray(ring.axis), np.asarray(ring.u)
    v = np.cross(e, u)
    c0 = np.asarray(ring.origin)
    cols_A, cols_B, cols_C = [], [], []
    if len(others):
        q = centres[others] - c0
        qe, qu, qv = q @ e, q @ u, q @ v
        qq = (q * q).sum(axis=1)
        cols_A.append(np.broadcast_to(qu, (len(s), len(others))))
        cols_B.append(np.broadcast_to(qv, (len(s), len(others))))
        cols_C.append((s[:, None] ** 2 + r[:, None] ** 2 + qq[None, :]
                       - 2.0 * s[:, None] * qe[None, :] - radii[others][None, :] ** 2)
                      / (2.0 * r[:, None]))
    for axis in range(3):
        for h, sign in ((hi[axis], 1.0), (lo[axis], -1.0)):
            cols_A.append(sign * r[:, None] * u[axis])
            cols_B.append(sign * r[:, None] * v[axis])
            cols_C.append((sign * (h - c0[axis] - s * e[axis]))[:, None])
    A = np.concatenate(cols_A, axis=1)
    B = np.concatenate(cols_B, axis=1)
    C = np.concatenate(cols_C, axis=1)
    k, p0, p1 = _exposed_arcs(A, B, C)
    return np.bincount(k, weights=p1 - p0, minlength=len(s)) / (2.0 * math.pi)


def _arc_measure(indicator, nodes: np.ndarray, phi0: np.ndarray, phi1: np.ndarray, k: int,
                 bisections: int = 10) -> np.ndarray:
    """Measure of {φ ∈ [phi0, phi1] : indicator(nodes, φ)} per node: the indicator is sampled at
    k + 1 points (ends included) and every change between neighbours is located by bisection,
    so each interval boundary is found to (phi1 − phi0)/(k·2^bisections)."""
    t = np.linspace(0.0, 1.0, k + 1)
    span = phi1 - phi0
    phi = phi0[:, None] + span[:, None] * t[None, :]
    f = indicator(np.broadcast_to(nodes[:, None], phi.shape), phi)
    step = span[:, None] / k
    both = f[:, 1:] & f[:, :-1]
    total = (both * step).sum(axis=1)
    change = np.argwhere(f[:, 1:] != f[:, :-1])
    if len(change):
        row, col = change[:, 0], change[:, 1]
        a, b = phi[row, col], phi[row, col + 1]
        fa = f[row, col]
        for _ in range(bisections):
            m = 0.5 * (a + b)
            fm = indicator(nodes[row], m)
            same = fm == fa
            a, b = np.where(same, m, a), np.where(same, b, m)
        inside = np.where(fa, 0.5 * (a + b) - phi[row, col], phi[row, col + 1] - 0.5 * (a + b))
        np.add.at(total, row, inside)
    return total


def _taken_fraction(ring: Ring, s, r, near_rings: list[Ring], others, centres, radii, lo, hi,
                    n_phi: int) -> np.ndarray:
    """Fraction of each circle (s, r) about the link axis that lies in the box, outside the
    droplets ``others`` and inside one of the ``near_rings`` (already counted by them).

    Ring e's added region lies in the slab s_e ∈ [s_i, s_j] of its own axis, and on a circle about
    this ring's axis s_e = α + A cos φ + B sin φ, so the part of the circle in that slab is two
    exact arcs. On them the set of angles inside e (and inside no ring before e in the list, so
    the union is counted once) is measured by :func:`_arc_measure` with ``n_phi``/2 samples per
    arc and bisection at its ends.
    """
    e_ax, u = np.asarray(ring.axis), np.asarray(ring.u)
    v = np.cross(e_ax, u)
    c0 = np.asarray(ring.origin)
    out = np.zeros(len(s))
    lo, hi = np.asarray(lo), np.asarray(hi)
    for m, ring_e in enumerate(near_rings):
        ee = np.asarray(ring_e.axis)
        alpha = (c0 - np.asarray(ring_e.origin)) @ ee + s * (e_ax @ ee)
        A, B = r * (u @ ee), r * (v @ ee)
        amp = np.maximum(np.hypot(A, B), 1e-300)
        # amp·cos ψ ∈ [s_i − α, s_j − α]  ⇔  ψ ∈ ±[arccos(c_j), arccos(c_i)], ψ = φ − atan2(B, A)
        w0 = np.arccos(np.clip((ring_e.s_j - alpha) / amp, -1.0, 1.0))
        w1 = np.arccos(np.clip((ring_e.s_i - alpha) / amp, -1.0, 1.0))
        cb, rb = ring_e.extent
        sb, tb = ring.meridional(cb[None, :])
        near = np.hypot(s - sb[0], r - tb[0]) < rb  # the circle passes through e's ball
        idx = np.flatnonzero((w1 > w0) & near)
        if not len(idx):
            continue
        mid = np.arctan2(B, A)
        # Only what reaches e's ball can hold a point of e: the droplets and earlier rings
        # that do not are left out of the indicator (exact, and the cost of many-ring scenes).
        before = [p for p in near_rings[:m]
                  if np.linalg.norm(p.extent[0] - cb) < p.extent[1] + rb]
        near_e = [q for q in others if np.linalg.norm(centres[q] - cb) < rb + radii[q]]

        def indicator(nodes, phi, ring_e=ring_e, before=before, near_e=near_e):
            P = ring.point(s[nodes], r[nodes], phi)
            ok = ring_e.added(P)
            sel = np.flatnonzero(ok.ravel())  # the other tests only where e holds the point
            Q = P.reshape(-1, 3)[sel]
            keep = np.all((Q >= lo) & (Q <= hi), axis=-1)
            for q in near_e:
                keep &= np.einsum("ik,ik->i", Q - centres[q], Q - centres[q]) >= radii[q] ** 2
            for prev in before:
                keep &= ~prev.added(Q)
            flat = ok.ravel()
            flat[sel[~keep]] = False
            return flat.reshape(ok.shape)

        for sign in (1.0, -1.0):
            a0 = mid[idx] + sign * w0[idx]
            a1 = mid[idx] + sign * w1[idx]
            out[idx] += _arc_measure(indicator, idx, np.minimum(a0, a1), np.maximum(a0, a1),
                                     max(n_phi // 2, 2)) / (2.0 * math.pi)
    return out


def _ring_volume(ring: Ring, earlier: list[Ring], centres, radii, lo, hi, n: int, n_phi: int,
                 tree=None) -> float:
    """Volume ``ring`` adds inside the box, outside every droplet and outside ``earlier``."""
    from scipy.spatial import cKDTree

    if ring.rho <= 0.0:
        return 0.0
    tree = cKDTree(centres) if tree is None else tree
    rmax = float(np.max(radii))
    c, rad = ring.extent
    others = np.array([q for q in tree.query_ball_point(c, rad + rmax)
                       if q not in (ring.i, ring.j)], dtype=np.int64)
    others = others[np.linalg.norm(centres[others] - c, axis=1) < rad + radii[others]]
    s, r, w = _nodes(ring, n)
    if not len(s):
        return 0.0
    free = _free_fraction(ring, s, r, others, centres, radii, lo, hi)
    near_rings = [e for e in earlier if e.rho > 0.0
                  and np.linalg.norm(e.extent[0] - c) < e.extent[1] + rad]
    if near_rings:
        free -= _taken_fraction(ring, s, r, near_rings, others, centres, radii, lo, hi, n_phi)
    return float(np.sum(w * free))


def ring_gain(ring: Ring, earlier: list[Ring], centres, radii, lo, hi, n: int = 8,
              n_phi: int = 32) -> tuple[float, float]:
    """Volume ``ring`` adds to the clipped union of spheres and the ``earlier`` rings, R³, and
    its error estimate (module docstring)."""
    centres = np.asarray(centres, float).reshape(-1, 3)
    radii = np.asarray(radii, float).reshape(-1)
    coarse = _ring_volume(ring, earlier, centres, radii, lo, hi, n, n_phi)
    fine = _ring_volume(ring, earlier, centres, radii, lo, hi, 2 * n, 2 * n_phi)
    return fine, abs(fine - coarse)


def rims_volume(rings: list[Ring], centres: np.ndarray, radii: np.ndarray, lo, hi,
                n: int = 8, n_phi: int = 32) -> tuple[np.ndarray, float]:
    """Volume each ring adds to the union of spheres clipped to the box [lo, hi], R³.

    Ring m counts what lies inside the box, outside every droplet and outside rings 0…m − 1
    (module docstring), so the cumulative sums are the volumes after fusing the rings in order.

    Returns:
        (per-ring volumes, error estimate of their sum): the rule with 2n points and 2·n_phi
        angles, and its difference from the rule with n points and n_phi angles.
    """
    from scipy.spatial import cKDTree

    centres = np.asarray(centres, float).reshape(-1, 3)
    radii = np.asarray(radii, float).reshape(-1)
    gains = np.zeros(len(rings))
    if not any(r.rho > 0.0 for r in rings):
        return gains, 0.0
    tree = cKDTree(centres)
    coarse = 0.0
    for m, ring in enumerate(rings):
        gains[m] = _ring_volume(ring, rings[:m], centres, radii, lo, hi, 2 * n, 2 * n_phi, tree)
        coarse += _ring_volume(ring, rings[:m], centres, radii, lo, hi, n, n_phi, tree)
    return gains, float(abs(gains.sum() - coarse))
