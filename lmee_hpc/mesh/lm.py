"""The liquid-metal solid in OpenCASCADE: oriented spheres, fused per cluster in checked batches.

Lengths in R. Used by :mod:`~lmee_hpc.mesh.build`; works on the ``occ`` handle it is given
(gmsh itself is imported only to set the boolean tolerance of the fuzzy retries).

**Why the orientation matters.** An OCC sphere is a surface of revolution with two parametric
singularities, its poles (degenerate edges), and a seam meridian. Boolean operations on many
overlapping spheres are fragile where an intersection circle comes close to a pole or runs
nearly tangent to the seam. Measured with gmsh 4.8 / OCCT 7.6 on a 225-droplet penetrable
cluster (L = 14 R, φ = 0.35, seed 0): with gmsh's default orientation (poles on ±z, seam towards
+x) a fuse of five of its spheres did not return within 30 min; with random orientations the
fused cluster came back 0.6 % short of its volume; with the rule below the whole cluster fused in
23 s to 1e-9 of the analytic union volume.

**Orientation rule** (:func:`sphere_frames`, deterministic). Sphere i sees each overlapping
neighbour j, and each box face that cuts it, as a circle on its surface: the cap axis a and
angular radius θ (cos θ = (rᵢ² + d² − rⱼ²)/(2rᵢd) for a neighbour at distance d; (h − c·e)/rᵢ
for a face with outward normal e at height h). The *clearance* of an orientation (pole axis e,
seam direction s ⟂ e) is the smallest of

* |∠(±e, a) − θ| over both poles and all circles (how far a pole is from a circle), and
* for the seam's great circle (plane normal n = e × s, δ = asin|a·n| the angular distance of a
  from that plane): the gap δ − θ where it misses a circle, the crossing angle
  arccos(sin δ / sin θ) where it crosses one (how far it is from touching a circle).

Box faces through a sphere's centre (mirror planes, end faces of families centred on them) cut
along a great circle by design and are left out.

A sphere keeps gmsh's default orientation (e = z, s = x) while its poles are at least
:data:`CLEARANCE_OK` = 0.25 rad from every circle and its seam at least ``seam_ok`` from
touching one; otherwise it is rotated to the candidate of largest clearance among 96 × 12
(Fibonacci pole axes × seam angles). Random clusters use ``seam_ok`` = 0.25 rad too: with
0.1 rad, 2 of 5 clusters of 174–356 droplets failed (a fuse lost a piece beyond every retry, one
OCC call crashed), with 0.25 rad none of 8. The deterministic families use :data:`SEAM_OK` =
0.1 rad: their lattices put seams on symmetry planes and neck circles at fixed angles by design,
which OCC handles, and most of their spheres then keep the default orientation (their meshes do
not move); in the 225-droplet cluster 205 of 225 spheres turn.

**Batches with checks** (:func:`fuse_cluster`). The spheres of a cluster are sorted along a
Morton (Z-order) curve of 2·r_max cells, so each batch of :data:`BATCH` consecutive parts is a
compact piece of the cluster; batches are fused, then batches of batches, until one part is left.
Every fuse keeps its inputs until its result has passed a volume check against the analytic
union of its droplets (:func:`~lmee_hpc.geometry.volume.union_volume`, relative
:data:`FUSE_RTOL`). A failed or inexact fuse is redone one part at a time; a part that still does
not go in is taken apart and its droplets are added one by one, each re-created in its next-best
orientations if it fails; droplets that still fail are tried again once the others are in, then
with OCC's fuzzy tolerance (:data:`FUZZY`); only then is MeshFailed raised, naming the droplets.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import MeshFailed
from ..geometry.build import fibonacci_sphere
from ..geometry.volume import union_volume

__all__ = ["BATCH", "BURIED_VOLUME", "CLEARANCE_OK", "FUSE_RTOL", "RIMS_AT_ONCE", "RIM_GROUP",
           "SEAM_OK", "SphereFrames", "add_rims", "add_ring", "fuse_cluster", "sphere_frames"]

_log = logging.getLogger("lmee_hpc.mesh")

#: parts fused per OCC call
BATCH = 24
#: rims fused in one OCC call when a cluster has no more exposed rims than this; above it they
#: go in groups of RIM_GROUP neighbours (add_rims)
RIMS_AT_ONCE = 16
RIM_GROUP = 4
#: a rim that adds less than this (R³) to the union is buried in other droplets and not built
BURIED_VOLUME = 1e-12
#: a sphere keeps gmsh's default orientation while its poles are at least this far (rad) from
#: every circle and its seam's great circle at least SEAM_OK from touching one
CLEARANCE_OK = 0.25
SEAM_OK = 0.1
#: relative volume tolerance of one checked fuse (OCC mass properties are good to ~1e-9 here)
FUSE_RTOL = 1e-6
_AXES = fibonacci_sphere(96)
_SEAM_ANGLES = np.linspace(0.0, math.pi, 12, endpoint=False)
_ALTERNATIVES = 4  # orientations kept per sphere for retries
#: fuzzy tolerances (R) of OCC's boolean tried last for a droplet that will not fuse; the volume
#: check still decides
FUZZY = (1e-6, 1e-5)
#: a box face this close to a sphere's centre (in units of its radius) is a mirror or end plane
#: through the centre by design: it cuts along a great circle, which OCC handles, so it is not a
#: circle of the rule (otherwise every sphere of a mirrored or end-centred family would turn)
_CENTRE_PLANE = 1e-9


@dataclass
class SphereFrames:
    """Per sphere: candidate orientations, best first, as (pole axis, seam direction) pairs,
    and the clearance (rad) of the first."""

    frames: list[list[tuple[np.ndarray, np.ndarray]]]
    clearance: np.ndarray
    rotated: int = 0


def _circles(c: np.ndarray, r: float, nc: np.ndarray, nr: np.ndarray, lo, hi,
             centre_planes: bool = False):
    """Cap axes (m, 3) and angular radii (m,) of the circles on one sphere (faces through its
    centre as great circles only if ``centre_planes``)."""
    axes, theta = [], []
    if len(nr):
        dv = nc - c
        d = np.linalg.norm(dv, axis=1)
        axes.append(dv / d[:, None])
        theta.append(np.arccos(np.clip((r * r + d * d - nr * nr) / (2 * r * d), -1.0, 1.0)))
    for k in range(3):
        for h, sign in ((lo[k], -1.0), (hi[k], 1.0)):
            t = sign * (h - c[k]) / r
            if -1.0 < t < 1.0 and (centre_planes or abs(t) > _CENTRE_PLANE):
                e = np.zeros(3)
                e[k] = sign
                axes.append(e[None, :])
                theta.append(np.array([math.acos(t)]))
    if not axes:
        return np.zeros((0, 3)), np.zeros(0)
    return np.vstack(axes), np.concatenate(theta)


def _pole_clearance(e: np.ndarray, a: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Clearance of the poles ±e (rows of e) from the circles (a, θ)."""
    cos = np.clip(e @ a.T, -1.0, 1.0)
    return np.minimum(np.abs(np.arccos(cos) - th), np.abs(np.arccos(-cos) - th)).min(axis=1)


def _seam_clearance(e: np.ndarray, s: np.ndarray, a: np.ndarray, th: np.ndarray) -> float:
    """Clearance of the seam's great circle (normal e × s) from touching the circles (a, θ):
    the angular gap δ − θ where it misses a circle (δ = angular distance of a from the great
    circle's plane), the crossing angle arccos(sin δ / sin θ) where it crosses one (π/2 through
    the circle's centre, 0 at tangency)."""
    n = np.cross(e, s)
    delta = np.arcsin(np.clip(np.abs(a @ n), 0.0, 1.0))
    cross = np.arccos(np.clip(np.sin(delta) / np.maximum(np.sin(th), 1e-300), -1.0, 1.0))
    return float(np.where(delta >= th, delta - th, cross).min())


def sphere_frames(centres: np.ndarray, radii: np.ndarray, links: np.ndarray, lo, hi,
                  seam_ok: float = SEAM_OK, centre_planes: bool = False) -> SphereFrames:
    """Orientation of every sphere by the rule of the module docstring.

    Args:
        centres, radii: droplets, in R.
        links: (m, 2) overlapping pairs.
        lo, hi: box corners (faces that cut a sphere count as circles).
        seam_ok: seam clearance (rad) that keeps the default orientation (:data:`SEAM_OK`;
            random clusters use :data:`CLEARANCE_OK`).
        centre_planes: count faces through a sphere's centre (mirror planes) as great circles
            too, in the choice of a rotated sphere's frame (the mesher's retry; see
            :func:`lmee_hpc.mesh.build.build_mesh`). The default orientation is judged
            without them either way.
    """
    n = len(radii)
    nbrs: list[list[int]] = [[] for _ in range(n)]
    for i, j in np.asarray(links, dtype=np.int64).reshape(-1, 2):
        nbrs[i].append(int(j))
        nbrs[j].append(int(i))
    ez, ex = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    frames, clearance, rotated = [], np.full(n, math.pi), 0
    for i in range(n):
        nb = np.asarray(nbrs[i], dtype=np.int64)
        a, th = _circles(centres[i], radii[i], centres[nb], radii[nb], lo, hi)
        if not len(th):
            frames.append([(ez, ex)])
            continue
        pole_d = float(_pole_clearance(ez[None, :], a, th)[0])
        seam_d = _seam_clearance(ez, ex, a, th)
        default = min(pole_d, seam_d)
        if centre_planes:
            a, th = _circles(centres[i], radii[i], centres[nb], radii[nb], lo, hi, True)
        pole = _pole_clearance(_AXES, a, th)
        cands = []
        for k in np.argsort(-pole, kind="stable")[:8]:
            e = _AXES[k]
            u = np.cross(e, ex if abs(e[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
            u /= np.linalg.norm(u)
            w = np.cross(e, u)
            for psi in _SEAM_ANGLES:
                s = math.cos(psi) * u + math.sin(psi) * w
                cands.append((min(float(pole[k]), _seam_clearance(e, s, a, th)), e, s))
        cands.sort(key=lambda x: -x[0])
        best = [(e, s) for _, e, s in cands[:_ALTERNATIVES]]
        if (pole_d >= CLEARANCE_OK and seam_d >= seam_ok) or default >= cands[0][0]:
            frames.append([(ez, ex), *best])
            clearance[i] = default
        else:
            frames.append(best + [(ez, ex)])
            clearance[i] = cands[0][0]
            rotated += 1
    return SphereFrames(frames, clearance, rotated)


def _add_sphere(occ, c, r: float, frame: tuple[np.ndarray, np.ndarray]) -> int:
    """An OCC sphere whose pole axis is frame[0] and seam direction frame[1]."""
    from scipy.spatial.transform import Rotation

    tag = occ.addSphere(float(c[0]), float(c[1]), float(c[2]), float(r))
    e, s = frame
    if e[2] == 1.0 and s[0] == 1.0:
        return tag
    rv = Rotation.from_matrix(np.column_stack([s, np.cross(e, s), e])).as_rotvec()
    ang = float(np.linalg.norm(rv))
    if ang > 1e-12:
        occ.rotate([(3, tag)], float(c[0]), float(c[1]), float(c[2]), *(rv / ang), ang)
    return tag


@dataclass
class _Part:
    dimtags: list[tuple[int, int]]
    members: list[int] = field(default_factory=list)


def _morton(centres: np.ndarray, cell: float) -> np.ndarray:
    q = np.floor((centres - centres.min(axis=0)) / cell).astype(np.int64)
    key = np.zeros(len(q), dtype=np.int64)
    for bit in range(20):
        for ax in range(3):
            key |= ((q[:, ax] >> bit) & 1) << (3 * bit + ax)
    return key


class _Fuser:
    def __init__(self, occ, centres, radii, frames: SphereFrames):
        self.occ, self.c, self.r, self.frames = occ, centres, radii, frames
        self.retries = 0

    def expected(self, members: list[int]) -> float:
        c, r = self.c[members], self.r[members]
        lo = (c - r[:, None]).min(axis=0) - 1.0
        hi = (c + r[:, None]).max(axis=0) + 1.0
        return float(union_volume(c, r, lo, hi))

    def _dedup(self, out: list[tuple[int, int]], inputs: set[tuple[int, int]]
               ) -> list[tuple[int, int]]:
        """Drop repeated solids from a fuse result.

        gmsh 4.8 returns a solid that the fuse left unchanged twice: under its input tag and
        under a new tag bound to the same shape. The new tag is unbound (not its faces, which
        the input keeps).
        """
        occ = self.occ
        seen: dict[tuple, tuple[int, int]] = {}
        keep = []
        for dt in sorted(out, key=lambda dt: (dt not in inputs, dt[1])):
            key = (round(occ.getMass(*dt), 9),
                   *(round(v, 7) for v in occ.getBoundingBox(*dt)))
            if key in seen:
                occ.remove([dt], recursive=False)
                continue
            seen[key] = dt
            keep.append(dt)
        return keep

    def _try(self, parts: list[_Part]) -> _Part | None:
        """One OCC fuse of ``parts``, inputs kept until the result passes the volume check."""
        occ = self.occ
        members = [m for p in parts for m in p.members]
        inputs = {dt for p in parts for dt in p.dimtags}
        try:
            out, _ = occ.fuse(parts[0].dimtags, [dt for p in parts[1:] for dt in p.dimtags],
                              removeObject=False, removeTool=False)
        except Exception as exc:  # OCC failures surface as bare Exceptions
            _log.info("fuse of droplets %s failed (%s); retrying", members[:8], exc)
            return None
        out = self._dedup([dt for dt in out if dt[0] == 3], inputs)
        got = sum(occ.getMass(*dt) for dt in out)
        want = self.expected(members)
        if abs(got - want) > FUSE_RTOL * want:
            _log.info("fuse of %d droplets gave volume %.9g, expected %.9g; retrying",
                      len(members), got, want)
            occ.remove([dt for dt in out if dt not in inputs], recursive=True)
            return None
        occ.remove([dt for dt in inputs if dt not in set(out)], recursive=True)
        return _Part(out, members)

    def fuse(self, parts: list[_Part]) -> _Part:
        """Fuse ``parts`` in one call; if that fails, one part at a time; a part that still
        will not go in is taken apart and its droplets added one by one."""
        if len(parts) == 1:
            return parts[0]
        done = self._try(parts)
        if done is not None:
            return done
        self.retries += 1
        acc = parts[0]
        for p in parts[1:]:
            nxt = self._try([acc, p])
            acc = nxt if nxt is not None else self._one_by_one(acc, p)
        return acc

    def _add_one(self, acc: _Part, i: int) -> _Part | None:
        """Droplet i fused into ``acc`` in the first of its orientations that works."""
        occ = self.occ
        for frame in self.frames.frames[i]:
            sphere = _Part([(3, _add_sphere(occ, self.c[i], self.r[i], frame))], [i])
            nxt = self._try([acc, sphere])
            if nxt is not None:
                return nxt
            occ.remove(sphere.dimtags, recursive=True)
        return None

    def _one_by_one(self, acc: _Part, part: _Part) -> _Part:
        """Add the droplets of ``part`` to ``acc`` singly, each in up to :data:`_ALTERNATIVES`
        + 1 orientations (best first); droplets that fail wait until the others are in (their
        surroundings then differ), and are finally tried with OCC's fuzzy tolerance
        :data:`FUZZY`."""
        occ = self.occ
        occ.remove(part.dimtags, recursive=True)
        pending = []
        for i in part.members:
            nxt = self._add_one(acc, i)
            if nxt is None:
                pending.append(i)
            else:
                acc = nxt
        for fuzzy in (0.0, *FUZZY):
            if not pending:
                break
            self._set_fuzzy(fuzzy)
            try:
                left = []
                for i in pending:
                    nxt = self._add_one(acc, i)
                    if nxt is None:
                        left.append(i)
                    else:
                        acc = nxt
                pending = left
            finally:
                self._set_fuzzy(0.0)
        if pending:
            raise MeshFailed(f"OpenCASCADE could not fuse droplets {pending[:8]} to the "
                             f"{len(acc.members)} droplets around {acc.members[:4]} in any of "
                             f"their orientations, also with fuzzy tolerances {FUZZY} R, within "
                             f"a relative volume error of {FUSE_RTOL:g}", check="fuse")
        return acc

    def _set_fuzzy(self, value: float) -> None:
        import gmsh

        gmsh.option.setNumber("Geometry.ToleranceBoolean", value)


def fuse_cluster(occ, centres: np.ndarray, radii: np.ndarray, members: list[int],
                 frames: SphereFrames) -> tuple[list[tuple[int, int]], int]:
    """Fuse the droplets ``members`` (one connected cluster) into OCC solids (module docstring).

    Returns:
        The resulting dim-tags and the number of fuses that needed a retry.

    Raises:
        MeshFailed: a fuse failed in every retry (check "fuse").
    """
    members = [int(m) for m in members]
    cell = 2.0 * float(np.max(radii[members]))
    order = [members[k] for k in np.argsort(_morton(centres[members], cell), kind="stable")]
    parts = [_Part([(3, _add_sphere(occ, centres[i], radii[i], frames.frames[i][0]))], [i])
             for i in order]
    fuser = _Fuser(occ, centres, radii, frames)
    while len(parts) > 1:
        parts = [fuser.fuse(parts[k:k + BATCH]) for k in range(0, len(parts), BATCH)]
    return parts[0].dimtags, fuser.retries


def add_rims(occ, dimtags: list[tuple[int, int]], rings: list, gain
             ) -> tuple[list[tuple[int, int]], list]:
    """Fuse the rings of revolution of rounded necks (:mod:`lmee_hpc.geometry.rims`) into a
    fused cluster.

    Args:
        occ: gmsh's OCC module; dimtags: the cluster's fused spheres.
        rings: the cluster's :class:`~lmee_hpc.geometry.rims.Ring` objects with ρ > 0.
        gain: ``gain(ring, earlier)`` → (volume the ring adds after the ``earlier`` rings, its
            error), R³.

    A ring that adds nothing (its whole added region lies inside other droplets: a rim buried
    in a third droplet, common in dense random clusters) is not built; its ρ is kept, since the
    solid is the same either way. The others go in checked fuses: the volume a fuse adds to the
    measured volume before it must match the sum of its rings' gains, allowing for
    OpenCASCADE's inexact mass properties where rims meet (``MEETING_MASS_ALLOWANCE`` of the
    rims module). Checking each increment keeps the allowances of earlier fuses from adding up;
    the mesher checks the total against the independent value. The rings go in one fuse when
    there are at most :data:`RIMS_AT_ONCE`, otherwise in groups of :data:`RIM_GROUP`
    neighbouring rings (a Morton order of their neck centres). OpenCASCADE's cost grows faster
    than the number of rings in one call: on a 22-droplet random cluster (φ = 0.4) one fuse of
    its 74 exposed rings had not returned after 7 min, groups of 4, 8 and 16 took 97, 123 and
    213 s in all. A group
    that fails or misses its volume is fused one ring at a time, each checked against its own
    gain; a ring OCC will not fuse is tried again with ρ × 0.8 down to the floor of the rims
    module, then left out (a sharp neck), and its ``reason`` says so.

    Returns:
        The new dim-tags and the rings as built (same order; ρ possibly lowered).
    """
    from ..geometry.rims import MEETING_MASS_ALLOWANCE

    if not rings:
        return dimtags, []
    known: dict = {}
    plain_gain = gain

    def gain(ring, earlier):  # the fallback asks again for what the group already knew
        key = (id(ring), tuple(map(id, earlier)))
        if key not in known:
            known[key] = (plain_gain(ring, earlier), ring, list(earlier))  # keeps the ids alive
        return known[key][0]

    def slack(ring, g):
        return MEETING_MASS_ALLOWANCE * g if ring.meets else 0.0

    rings = list(rings)
    live = [k for k, ring in enumerate(rings) if gain(ring, [])[0] > BURIED_VOLUME]
    if len(live) > RIMS_AT_ONCE:
        centre = np.array([np.asarray(rings[k].origin) + rings[k].x_i * np.asarray(rings[k].axis)
                           for k in live])
        live = [live[m] for m in np.argsort(_morton(centre, 2.0), kind="stable")]
    size = max(1, len(live)) if len(live) <= RIMS_AT_ONCE else RIM_GROUP
    acc, vol, built = dimtags, _mass(occ, dimtags), []
    for start in range(0, len(live), size):
        group = live[start:start + size]
        total, err, allow = 0.0, 0.0, 0.0
        for m, k in enumerate(group):
            g, e = gain(rings[k], built + [rings[q] for q in group[:m]])
            total, err, allow = total + g, err + e, allow + slack(rings[k], g)
        solids = [add_ring(occ, rings[k]) for k in group]
        out = _fuse_checked(occ, acc, [dt for sol in solids for dt in sol], vol + total,
                            FUSE_RTOL * vol + 4.0 * err + allow)
        if out is not None:
            acc, vol = out
            built += [rings[k] for k in group]
            continue
        if len(group) > 1:
            _log.info("fuse of %d rims failed; fusing them one at a time", len(group))
        for k, solid in zip(group, solids):
            ring, asked = rings[k], rings[k].rho
            while True:
                g, e = gain(ring, built)
                nxt = _fuse_checked(occ, acc, solid, vol + g,
                                    FUSE_RTOL * vol + 4.0 * e + slack(ring, g))
                if nxt is not None:
                    acc, vol = nxt
                    built.append(ring)
                    break
                occ.remove(solid, recursive=True)
                ring = ring.lowered(f"ρ lowered from {asked:g} R: OpenCASCADE could not fuse "
                                    f"its rim at ρ = {ring.rho:.3g} R")
                if ring.rho <= 0.0:
                    break
                solid = add_ring(occ, ring)
            rings[k] = ring
    return acc, rings


def _mass(occ, dimtags) -> float:
    return float(sum(occ.getMass(*dt) for dt in dimtags))


def _fuse_checked(occ, obj, tool, want: float, tol: float):
    """(``obj`` ∪ ``tool``, its measured volume) if OCC's result has volume ``want`` (± ``tol``),
    else None; the inputs are kept until the check has passed."""
    try:
        out, _ = occ.fuse(obj, tool, removeObject=False, removeTool=False)
    except Exception as exc:  # OCC failures surface as bare Exceptions
        _log.info("rim fuse failed (%s)", exc)
        return None
    out = [dt for dt in out if dt[0] == 3]
    got = _mass(occ, out)
    if abs(got - want) > tol:
        _log.info("rim fuse gave volume %.9g, expected %.9g", got, want)
        occ.remove([dt for dt in out if dt not in obj and dt not in tool], recursive=True)
        return None
    keep = set(out)
    occ.remove([dt for dt in (*obj, *tool) if dt not in keep], recursive=True)
    return out, got


def add_ring(occ, ring) -> list[tuple[int, int]]:
    """The ring solid of one rounded neck: its meridional profile (rim arc Yᵢ → Yⱼ, segments
    Yⱼ → M → Yᵢ) revolved about the link axis."""
    def pt(q):
        return occ.addPoint(*map(float, ring.point(q[0], q[1])))

    pF, pYi, pYj, pM = (pt(q) for q in (ring.centre, ring.y_i, ring.y_j, ring.m))
    arc = occ.addCircleArc(pYi, pF, pYj)
    loop = occ.addCurveLoop([arc, occ.addLine(pYj, pM), occ.addLine(pM, pYi)])
    face = occ.addPlaneSurface([loop])
    out = occ.revolve([(2, face)], *map(float, ring.origin), *map(float, ring.axis), 2 * math.pi)
    return [dt for dt in out if dt[0] == 3]
