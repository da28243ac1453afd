"""Rounded necks: the fillet that rolls a ball of radius ρ around the edge of two overlapping
droplets (``mesh.neck_fillet``). Lengths in R, volumes in R³.

Why: the union of spheres has a sharp re-entrant circular edge at every neck. There the
elastomer is a wedge whose tip carries a stress singularity, and under stretch the softest mode
of the constrained tangent stiffness sits on that edge and turns negative at a stretch that
depends on the cells there (measured on the reference chain, k = 1.7, n = 4, h = 0.3 R: unstable
from λ = 1.625, 91 % of the mode within 0.1 R of one neck circle). A fillet of radius ρ replaces
the edge by a smooth concave surface of revolution; real liquid-metal necks are rounded by
surface tension.

Geometry, in the meridional half-plane of the link (axial coordinate s from cᵢ along
e = (cⱼ − cᵢ)/d, radial coordinate r ≥ 0): the spheres are circles of radii rᵢ at s = 0 and rⱼ at
s = d, the neck point is (xᵢ, a) with xᵢ = (d² + rᵢ² − rⱼ²)/(2d). The fillet circle, tangent
to both from outside, has centre (s_f, r_f) with

    s_f = (d² + (rᵢ + ρ)² − (rⱼ + ρ)²)/(2d),   r_f = √((rᵢ + ρ)² − s_f²),

and touches sphere i at s_ti = rᵢ s_f/(rᵢ + ρ) and sphere j at s_tj = d + rⱼ(s_f − d)/(rⱼ + ρ).
Between them the filleted surface is the lower arc r_top(s) = r_f − √(ρ² − (s − s_f)²), and the
volume the fillet adds to the union is

    V = π ∫_{s_ti}^{xᵢ} (r_top² − (rᵢ² − s²)) ds + π ∫_{xᵢ}^{s_tj} (r_top² − (rⱼ² − (s − d)²)) ds,

in closed form with ∫ r_top² dt = (r_f² + ρ²) t − t³/3 − r_f (t√(ρ² − t²) + ρ² asin(t/ρ)),
t = s − s_f. The mesher checks OCC's filleted solid against the union plus these volumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FilletUnsupported", "NeckFillet", "check_fillets", "fillet_volume", "neck_fillet"]


class FilletUnsupported(ValueError):
    """The fillets of this scene have no closed-form volume here (the message says why)."""


@dataclass(frozen=True)
class NeckFillet:
    """The fillet of one link, in the link's meridional coordinates (see the module docstring).

    Attributes:
        s_f, r_f: centre of the fillet circle.
        s_ti, s_tj: axial positions of the tangent points on spheres i and j.
        x_i: axial position of the neck plane; a: the sharp neck radius.
        volume: volume added to the union by the full (uncut) ring, R³.
    """

    s_f: float
    r_f: float
    s_ti: float
    s_tj: float
    x_i: float
    a: float
    volume: float

    @property
    def outer_radius(self) -> float:
        """Largest distance of the fillet ring from the link axis (at its tangent points)."""
        return self.r_f


def neck_fillet(d: float, ri: float, rj: float, rho: float) -> NeckFillet | None:
    """Fillet of radius ``rho`` of two spheres (radii ``ri``, ``rj``, centres ``d`` apart), or
    None if they have no neck circle (apart, tangent, or one inside the other)."""
    if not (abs(ri - rj) < d < ri + rj) or rho <= 0.0:
        return None
    x_i = (d * d + ri * ri - rj * rj) / (2.0 * d)
    a = math.sqrt(max(ri * ri - x_i * x_i, 0.0))
    s_f = (d * d + (ri + rho) ** 2 - (rj + rho) ** 2) / (2.0 * d)
    r_f = math.sqrt((ri + rho) ** 2 - s_f * s_f)
    s_ti = ri * s_f / (ri + rho)
    s_tj = d + rj * (s_f - d) / (rj + rho)

    def top(s):  # ∫ r_top² ds
        t = s - s_f
        root = math.sqrt(max(rho * rho - t * t, 0.0))
        return ((r_f * r_f + rho * rho) * t - t ** 3 / 3.0
                - r_f * (t * root + rho * rho * math.asin(max(-1.0, min(1.0, t / rho)))))

    def sphere_i(s):  # ∫ (rᵢ² − s²) ds
        return ri * ri * s - s ** 3 / 3.0

    def sphere_j(s):  # ∫ (rⱼ² − (s − d)²) ds
        return rj * rj * (s - d) - (s - d) ** 3 / 3.0

    volume = math.pi * ((top(x_i) - top(s_ti)) - (sphere_i(x_i) - sphere_i(s_ti))
                        + (top(s_tj) - top(x_i)) - (sphere_j(s_tj) - sphere_j(x_i)))
    return NeckFillet(s_f=s_f, r_f=r_f, s_ti=s_ti, s_tj=s_tj, x_i=x_i, a=a, volume=volume)


def ring_extent(ci: np.ndarray, cj: np.ndarray, fillet: NeckFillet) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box (lo, hi) of a fillet ring: the discs of radius r_f normal to e
    swept over s ∈ [s_ti, s_tj]."""
    d = float(np.linalg.norm(cj - ci))
    e = (cj - ci) / d
    p0, p1 = ci + fillet.s_ti * e, ci + fillet.s_tj * e
    spread = fillet.r_f * np.sqrt(np.clip(1.0 - e * e, 0.0, None))
    return np.minimum(p0, p1) - spread, np.maximum(p0, p1) + spread


def fillet_volume(scene, lo, hi, rho: float) -> float:
    """Volume the neck fillets add inside the (reduced) box, R³.

    A ring that stays clear of every box face counts whole. A face that cuts it along one of its
    symmetry planes (a plane through the link's axis, or the neck plane of two equal droplets)
    halves it; any other cut is refused: its clipped volume has no closed form here.

    Raises:
        FilletUnsupported: a fillet ring is cut by a box face off its symmetry planes, or comes
            near a third droplet.
    """
    if rho <= 0.0:
        return 0.0
    total = 0.0
    tol = 1e-9
    for i, j in np.asarray(scene.links).reshape(-1, 2):
        ci, cj = scene.centres[i], scene.centres[j]
        d = float(np.linalg.norm(cj - ci))
        fil = neck_fillet(d, float(scene.radii[i]), float(scene.radii[j]), rho)
        if fil is None:
            continue
        r_lo, r_hi = ring_extent(ci, cj, fil)
        e = (cj - ci) / d
        share = 1.0
        for axis in range(3):
            for plane in (lo[axis], hi[axis]):
                if not (r_lo[axis] < plane - tol and r_hi[axis] > plane + tol):
                    continue  # the ring does not cross this face
                along_axis = abs(ci[axis] - plane) < tol and abs(cj[axis] - plane) < tol
                neck_plane = (abs(scene.radii[i] - scene.radii[j]) < tol
                              and abs(abs(e[axis]) - 1.0) < tol
                              and abs(0.5 * (ci[axis] + cj[axis]) - plane) < tol)
                if not (along_axis or neck_plane):
                    raise FilletUnsupported(
                        f"the fillet of the neck of droplets {i} and {j} crosses the box face "
                        f"{'xyz'[axis]} = {plane:g} off its symmetry planes; only necks clear of "
                        "the box, or cut by a face through their axis or along their "
                        "(equal-radius) neck plane, can be rounded")
                share *= 0.5  # a symmetry plane of the ring cuts it in half
        # the ring (within r_f of the link axis, over the axial span of its tangent points)
        # must stay clear of every other droplet
        for k in range(len(scene.radii)):
            if k in (i, j):
                continue
            q = scene.centres[k] - ci
            s_ax = float(q @ e)
            rad = float(np.linalg.norm(q - s_ax * e))
            ds = max(fil.s_ti - s_ax, s_ax - fil.s_tj, 0.0)
            dr = max(rad - fil.r_f, 0.0)
            if math.hypot(ds, dr) < scene.radii[k]:
                raise FilletUnsupported(f"the fillet of the neck of droplets {i} and {j} would "
                                        f"reach droplet {k}; lower neck_fillet")
        total += share * fil.volume
    return total


def check_fillets(scene, symmetry: str, rho: float) -> None:
    """Raise :class:`FilletUnsupported` if the fillets of radius ``rho`` of ``scene``, meshed
    with ``symmetry``, have no closed-form volume (what the mesher would refuse)."""
    _, lo, hi = scene.reduced_box(symmetry)
    fillet_volume(scene, lo, hi, rho)
