"""Spec → :class:`~lmee_hpc.geometry.scene.Scene`: placement in the box, checks, graph, statistics.

Steps for a droplet family (all lengths in R):

1. the family layout (:mod:`.families`);
2. shift so the first path droplet is centred on x = 0 and the last on x = L (min x = 0, max x = L;
   custom: L = x range of the centres unless ``length`` is given); centre the cluster laterally
   (the droplets' bounding box, centre ± radius, is symmetric about y = 0 and z = 0, so a mirror
   plane of the droplet set, if there is one, is y = 0 or z = 0);
3. degeneracy check (:func:`check_degenerate`), then the near-tangent rule (:mod:`.nearcontact`),
   then the checks again, and a check that every intended link still overlaps;
4. the overlap graph, the path of least resistance and its statistics (:mod:`lmee_hpc.geometry.graph`);
5. the box: x ∈ [0, L]; laterally the droplets' bounding box extended by ``margin``;
6. the mirror planes, tested numerically (centre set invariant under y → −y or z → −z, 1e-9).

*Degenerate* overlap (GeometryInvalid naming the parameter at fault): two centres closer than
0.25·min(rᵢ, rⱼ) (for unit droplets: spacing below k = 0.25), a droplet inside another one
(d + rᵢ ≤ rⱼ), or a droplet whose whole surface lies inside other droplets (tested on a
Fibonacci net of 256 points): such a droplet adds no surface of its own and the union is
degenerate to mesh. k = 0.5 (centres 0.5R apart) is a supported extreme and passes.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..errors import GeometryInvalid
from .families import K_DEGENERATE, Layout, family_layout
from .graph import candidate_pairs, face_contacts, overlap_links, path_stats
from .nearcontact import resolve_near_contacts
from .scene import Scene

__all__ = ["build_scene", "check_degenerate", "covered_droplets", "fibonacci_sphere",
           "mirror_planes", "scene_box"]

#: Tolerance of the mirror-symmetry test and of "centred on an end face", in R.
MIRROR_TOL = 1e-9
_SURFACE_SAMPLES = 256


def fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) nearly uniform unit vectors (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    rho = np.sqrt(1.0 - z * z)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def _blame(i: int, j: int, intended: dict[tuple[int, int], str], default: str) -> str:
    return intended.get((min(i, j), max(i, j)), default)


def check_degenerate(centres: np.ndarray, radii: np.ndarray,
                     intended: dict[tuple[int, int], str] | None = None,
                     default_param: str = "centres") -> None:
    """Raise GeometryInvalid if the droplet union is degenerate (module docstring).

    Args:
        centres, radii: droplets, in R.
        intended: intended link (i < j) → spec parameter setting its length; a degenerate pair
            that is an intended link is blamed on that parameter, any other on ``default_param``.
        default_param: parameter named for accidental degeneracies.
    """
    intended = intended or {}
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    pairs, d = candidate_pairs(centres, radii)
    if not len(pairs):
        return
    ri, rj = radii[pairs[:, 0]], radii[pairs[:, 1]]
    close = d < K_DEGENERATE * np.minimum(ri, rj) - MIRROR_TOL
    inside = d + np.minimum(ri, rj) <= np.maximum(ri, rj) + MIRROR_TOL
    for mask, what in ((close, f"closer than {K_DEGENERATE}·min(rᵢ, rⱼ)"),
                       (inside, "one inside the other")):
        if mask.any():
            m = int(np.flatnonzero(mask)[0])
            i, j = (int(v) for v in pairs[m])
            p = _blame(i, j, intended, default_param)
            raise GeometryInvalid(
                f"{p}: droplets {i} and {j} are degenerate ({what}: centre distance "
                f"{d[m]:.4g}R); overlap so deep the liquid-metal shape collapses", parameter=p)
    covered = covered_droplets(centres, radii)
    if covered:
        i, cand = covered[0]
        p = _blame(i, int(cand[0]), intended, default_param)
        raise GeometryInvalid(
            f"{p}: droplet {i} lies entirely inside the union of its neighbours "
            f"{cand.tolist()}; overlap so deep the shape is degenerate", parameter=p)


def covered_droplets(centres: np.ndarray, radii: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """Droplets whose whole surface lies inside other droplets (256-point Fibonacci test).

    Returns:
        ``(i, neighbours)`` for each such droplet i, with the droplets that overlap it.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if len(radii) < 2:
        return []
    tree = cKDTree(centres)
    net = fibonacci_sphere(_SURFACE_SAMPLES)
    rmax = float(radii.max())
    out = []
    for i, cand in enumerate(tree.query_ball_point(centres, radii + rmax)):
        cand = np.asarray([j for j in cand if j != i], dtype=np.int64)
        cand = cand[np.linalg.norm(centres[cand] - centres[i], axis=1) < radii[cand] + radii[i]]
        if not len(cand):
            continue
        pts = centres[i] + radii[i] * net
        dd = np.linalg.norm(pts[:, None, :] - centres[cand][None, :, :], axis=2)
        if np.all(np.any(dd < radii[cand][None, :] - MIRROR_TOL, axis=1)):
            out.append((i, cand))
    return out


def mirror_planes(centres: np.ndarray, radii: np.ndarray, tol: float = MIRROR_TOL
                  ) -> tuple[str, ...]:
    """Planes y = 0 / z = 0 under which the droplet set (centres with radii) is invariant."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if not len(centres):
        return ("y", "z")
    tree = cKDTree(centres)
    out = []
    for axis, name in ((1, "y"), (2, "z")):
        img = centres.copy()
        img[:, axis] *= -1.0
        dist, idx = tree.query(img)
        if np.all(dist <= tol) and np.all(np.abs(radii[idx] - radii) <= tol):
            out.append(name)
    return tuple(out)


def scene_box(centres: np.ndarray, radii: np.ndarray, length: float, margin: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Box x ∈ [0, L]; y, z: bounding box of the droplets (c ± r) extended by ``margin``."""
    lo = (centres - radii[:, None]).min(axis=0) - margin
    hi = (centres + radii[:, None]).max(axis=0) + margin
    return (np.array([0.0, lo[1], lo[2]]), np.array([float(length), hi[1], hi[2]]))


def _centre_laterally(c: np.ndarray, r: np.ndarray) -> np.ndarray:
    mid = 0.5 * ((c - r[:, None]).min(axis=0) + (c + r[:, None]).max(axis=0))
    out = c.copy()
    out[:, 1:] -= mid[1:]
    out[np.abs(out) < 1e-13] = 0.0  # exact zeros keep planar scenes exactly planar
    return out


def _cylinder_scene(g) -> Scene:
    half = g.r + g.margin
    return Scene(family="cylinder", centres=np.zeros((0, 3)), radii=np.zeros(0),
                 box_lo=np.array([0.0, -half, -half]), box_hi=np.array([g.length, half, half]),
                 cylinder_radius=float(g.r), links=np.zeros((0, 2), dtype=np.int64),
                 family_gamma=math.inf, path=None, adjusted=(), mirror=("y", "z"))


def _place(layout: Layout, family: str) -> tuple[np.ndarray, float]:
    c = np.array(layout.centres, dtype=float)
    c[:, 0] -= c[:, 0].min()
    length = float(c[:, 0].max()) if layout.length is None else float(layout.length)
    if layout.ends is not None:
        first, last = layout.ends
        if abs(c[first, 0]) > MIRROR_TOL or abs(c[last, 0] - length) > MIRROR_TOL:
            raise GeometryInvalid(
                f"{layout.shape_param}: the droplet path runs behind an end face (its first and "
                f"last droplets are not the extreme ones in x)", parameter=layout.shape_param)
    if not length > 0:
        raise GeometryInvalid("centres: the droplets span no length along x (L = 0); give "
                              "centres with different x or a length", parameter="centres")
    beyond = (c[:, 0] - layout.radii >= length) | (c[:, 0] + layout.radii <= 0)
    if beyond.any():
        raise GeometryInvalid(
            f"length: droplets {np.flatnonzero(beyond).tolist()} lie entirely outside the box "
            f"0 ≤ x ≤ {length:g}", parameter="length")
    return _centre_laterally(c, layout.radii), length


def _check_links_touch(c: np.ndarray, r: np.ndarray, layout: Layout) -> None:
    if not len(layout.links):
        return
    d = np.linalg.norm(c[layout.links[:, 1]] - c[layout.links[:, 0]], axis=1)
    apart = d >= r[layout.links[:, 0]] + r[layout.links[:, 1]]
    if apart.any():
        m = int(np.flatnonzero(apart)[0])
        p = layout.link_params[m]
        i, j = layout.links[m]
        raise GeometryInvalid(
            f"{p}: linked droplets {i} and {j} do not touch (distance {d[m]:.4g}R ≥ "
            f"{r[i] + r[j]:g}R)", parameter=p)


def _near_tangent(c, r, length, layout: Layout, geometry, intended):
    """The near-tangent rule with the family's links held rigid.

    Droplets centred on an end face first keep their x (the box length stays the family's);
    if that cannot settle (e.g. a row of accidental near-tangent pairs between two pinned end
    droplets), the rule runs again with every droplet free and the path is re-placed with its
    first droplet on x = 0 and its last on x = L. Custom droplets are always free and the box
    is re-fitted to them.
    """
    # Families with intended links keep their path: unlinked pairs are moved apart.
    kw = dict(exempt=set(intended), rigid=layout.links, parameter="a_min",
              prefer_apart=bool(intended))
    a_min, g_min = geometry.a_min, geometry.g_min
    if layout.ends is not None:
        pinned = (np.abs(c[:, 0]) <= MIRROR_TOL) | (np.abs(c[:, 0] - length) <= MIRROR_TOL)
        try:
            new, adjusted = resolve_near_contacts(c, r, a_min, g_min, pinned_x=pinned,
                                                  max_sweeps=100, **kw)
        except GeometryInvalid:
            new, adjusted = resolve_near_contacts(c, r, a_min, g_min, **kw)
            first, last = layout.ends
            new[:, 0] -= new[first, 0]
            length = float(new[last, 0])
            new[[first, last], 0] = 0.0, length
    else:
        new, adjusted = resolve_near_contacts(c, r, a_min, g_min, **kw)
        if adjusted:
            new, length = _place(Layout(new, r, layout.links, (), layout.family_gamma,
                                        layout.shape_param, layout.length), geometry.family)
    if adjusted:
        new = _centre_laterally(new, r)
    return new, length, adjusted


def build_scene(geometry) -> Scene:
    """Build the scene of a geometry spec (any family of :mod:`lmee_hpc.spec.scene`).

    Args:
        geometry: a geometry spec model (``family`` selects the builder).

    Returns:
        The :class:`Scene`, lengths in R.

    Raises:
        GeometryInvalid: linked droplets that do not touch, no path between the end faces,
            degenerate overlap, or a near-tangent rule that does not settle;
            ``context['parameter']`` names the spec field.
    """
    family = geometry.family
    if family == "cylinder":
        return _cylinder_scene(geometry)
    if family == "random":
        from .random import build_random_scene
        return build_random_scene(geometry)
    if family in ("pair", "contact"):
        from .pair import build_terminal_scene
        return build_terminal_scene(geometry)
    layout = family_layout(geometry)
    c, length = _place(layout, family)
    r = np.asarray(layout.radii, dtype=float)
    intended = {(int(i), int(j)): p for (i, j), p in zip(layout.links, layout.link_params)}
    _check_links_touch(c, r, layout)
    check_degenerate(c, r, intended, layout.shape_param)
    c, length, adjusted = _near_tangent(c, r, length, layout, geometry, intended)
    if adjusted:
        _check_links_touch(c, r, layout)
        check_degenerate(c, r, intended, layout.shape_param)
    links = overlap_links(c, r)
    stats = path_stats(c, r, links, length)
    if stats is None:
        lo, hi = face_contacts(c, r, length)
        where = "x = 0" if not lo.any() else "x = L" if not hi.any() else "both faces"
        raise GeometryInvalid(
            f"centres: no chain of overlapping droplets joins x = 0 to x = L (nothing touches "
            f"{where})" if where != "both faces" else
            "centres: no chain of overlapping droplets joins the droplets cut by x = 0 to those "
            "cut by x = L", parameter="centres")
    mirror, terminals = mirror_planes(c, r), ()
    if getattr(geometry, "electrodes", "faces") == "end_droplets":
        c, length, terminals = _end_droplet_terminals(c, r, layout, geometry.margin)
        stats = path_stats(c, r, links, length, ends=layout.ends)
        mirror = tuple(m for m in mirror if all(_mirrors_onto_itself(t, m) for t in terminals))
    box_lo, box_hi = scene_box(c, r, length, geometry.margin)
    return Scene(family=family, centres=c, radii=r, box_lo=box_lo, box_hi=box_hi,
                 cylinder_radius=None, links=links, family_gamma=layout.family_gamma,
                 path=stats, adjusted=adjusted, mirror=mirror, g_min=geometry.g_min,
                 terminals=terminals)


def _end_droplet_terminals(c: np.ndarray, r: np.ndarray, layout: Layout, margin: float):
    """Terminals in the first and last path droplet, for ``electrodes: end_droplets``.

    Each terminal is the half of its droplet behind the plane through the centre normal to
    n = −(mean unit vector to the droplet's linked neighbours), i.e. the half that faces away
    from the path, so no neck lies in it (a neck plane is k/2 ≥ 1/8 R from the centre). The
    droplets are shifted along x so that ``margin`` R of elastomer lies between them and each
    grip: no droplet reaches an end face.

    Returns:
        (shifted centres, box length L, (terminal φ = 0, terminal φ = 1)).
    """
    first, last = layout.ends
    c = c.copy()
    c[:, 0] += margin - float((c[:, 0] - r).min())
    length = float((c[:, 0] + r).max()) + margin
    terminals = []
    for i, fallback in ((first, -1.0), (last, 1.0)):
        j = [int(b if a == i else a) for a, b in layout.links if i in (a, b)]
        u = c[j] - c[i]
        n = -(u / np.linalg.norm(u, axis=1)[:, None]).sum(axis=0)
        norm = float(np.linalg.norm(n))
        n = n / norm if norm > 1e-9 else np.array([fallback, 0.0, 0.0])
        n[np.abs(n) < 1e-13] = 0.0
        terminals.append((tuple(float(v) for v in c[i]), float(r[i]),
                          tuple(float(v) for v in n)))
    return c, length, tuple(terminals)


def _mirrors_onto_itself(terminal, plane: str) -> bool:
    """Whether the mirror plane y = 0 or z = 0 maps a (centre, radius, normal) terminal onto
    itself (else the potential is not symmetric and the plane cannot be used)."""
    axis = 1 if plane == "y" else 2
    centre, _, normal = terminal
    return abs(centre[axis]) <= MIRROR_TOL and abs(normal[axis]) <= MIRROR_TOL
