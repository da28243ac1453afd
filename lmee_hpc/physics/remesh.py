"""Electrostatics on a fresh mesh of the deformed liquid metal.

The usual path (:mod:`.electrostatics`) solves on the reference LM mesh, pulled back through
the displacement of its cells: the LM-only dofs carry a mesh-motion extension of the LM
boundary's motion (:meth:`.mechanics.Mechanics.extend`). At the hardest states of large stretch
(deep neck creases, min det F of the map ~ 10⁻³) that map can no longer follow its boundary
without folding, although the mechanics has converged: the elastomer is sound and the liquid
has a well-defined shape. This module meshes that shape afresh instead:

1. the interface of the reference LM submesh (its facets shared with the elastomer) is taken
   with its P2 displacement, which the mechanics determines: the three vertices and three edge
   midpoints of each facet are moved to x + u(x), and each facet becomes four flat triangles
   (so the surface keeps the P2 map's curvature to O(h²/4));
2. where the liquid metal meets a face of the box (the electrode faces, mirror planes), the
   mechanics fixes only the rim of the patch and the coordinate normal to the face; gmsh
   triangulates each planar patch afresh inside its rim (:func:`remesh_patches`);
3. gmsh tetrahedralises each closed surface (one volume per LM cluster), the triangles on the
   reference end faces x = x_lo and x = x_hi keeping their electrode tags;
4. Δφ = 0 is solved there in the current configuration with φ = 0, 1 on the two electrodes
   (degree p Lagrange, the same solvers), and Ω̂ = 1/∫|∇φ|² as before.

The remeshed electrostatics is a second discretisation of the same problem. Its Ω0 differs from
the pulled-back one by the two discretisation errors (+0.09 % on the reference chain at
h = 0.3 R: the fresh mesh is finer, and a Galerkin Ω_h grows towards Ω), so the pipeline
reports Ω/Ω0 of one discretisation throughout and records the difference of the two ΔΩ/Ω0 at
the last state both could solve. Its own error in ΔΩ/Ω0 is larger than the pulled-back one's,
whose mesh is the same at every λ and whose errors largely cancel in the ratio: on the chain
k = 1.7, n = 2 switched at λ = 1.1, 9·10⁻⁴ at λ = 1.4 for h = 0.3 R, 3.4·10⁻³ for h = 0.6 R
(O(h²)), against a few 10⁻⁵ for the pulled-back curve.
Gathering the surface to rank 0 and meshing it there is serial, like the first meshing; the
solve is distributed. gmsh meshes in a child process of rank 0 (:func:`fill_in_child`): gmsh 4.8
ends the whole process (SIGABRT) when a surface mesher throws inside its OpenMP loop, as it did
on a squeezed random cluster, and a worker must survive that and classify the run.
"""

from __future__ import annotations

import os
import pickle
import signal
import tempfile
import time
import warnings
from dataclasses import dataclass

import numpy as np
import ufl
import dolfinx.fem.petsc  # noqa: F401
from dolfinx import fem
from dolfinx.mesh import exterior_facet_indices
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat
from ..errors import ElementInverted, LinearSolverFailed
from .dofs import assemble
from .electrostatics import potential_solver

#: facet tags of the remeshed liquid metal
WALL, LEFT, RIGHT = 1, 2, 3
#: gmsh volume tag (all clusters share one physical group)
VOLUME = 1


def deformed_surface(es) -> "Surface | None":
    """The LM boundary of ``es`` (an :class:`.electrostatics.Electrostatics` with mechanics),
    gathered on rank 0 as a :class:`Surface` (collective; None on other ranks). Shared points
    are merged by their reference coordinates, so the surface is watertight."""
    sub = es.submesh
    tdim = sub.topology.dim
    sub.topology.create_connectivity(tdim - 1, tdim)
    sub.topology.create_connectivity(tdim, tdim - 1)
    facets = np.asarray(exterior_facet_indices(sub.topology), dtype=np.int32)
    f2c = sub.topology.connectivity(tdim - 1, tdim)
    c2f = sub.topology.connectivity(tdim, tdim - 1)
    n_cells = sub.topology.index_map(tdim).size_local
    cells = np.asarray(f2c.array, dtype=np.int32)[np.asarray(f2c.offsets)[facets]]
    keep = cells < n_cells
    facets, cells = facets[keep], cells[keep]
    cell_facets = np.asarray(c2f.array).reshape(-1, 4)  # a tetrahedron's facet i: opposite vertex i
    local = np.argmax(cell_facets[cells] == facets[:, None], axis=1)
    nodes = compat.geometry_nodes(sub)[:, :4]
    corners = sub.geometry.x[nodes[cells]]          # (m, 4, 3): the cell's vertices
    rows = np.arange(len(cells))
    apex = corners[rows, local]                     # the vertex opposite each facet
    others = (local[:, None] + np.arange(1, 4)[None, :]) % 4
    tri = corners[rows[:, None], others]            # (m, 3, 3): the facet's vertices
    # outward orientation: the normal points away from the opposite vertex
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri[:, 0] - apex) < 0.0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    mids = 0.5 * (tri + tri[:, [1, 2, 0]])          # edges 01, 12, 20
    ref = np.concatenate([tri, mids], axis=1)       # (m, 6, 3)
    if len(cells):
        disp = es.u_sub.eval(ref.reshape(-1, 3), np.repeat(cells, 6)).reshape(-1, 6, 3)
    else:
        disp = np.zeros_like(ref)
    lo, hi = float(es.ms.box_lo[0]), float(es.ms.box_hi[0])
    tol = 1e-9 * max(1.0, hi - lo)
    # facets on a box face (electrode faces, mirror planes): their nodes away from the
    # interface are LM-only dofs, placed by the extension alone (see _settle_faces)
    plane = np.full(len(cells), -1, dtype=np.int32)
    for axis in range(3):
        for side, value in enumerate((float(es.ms.box_lo[axis]), float(es.ms.box_hi[axis]))):
            plane[np.all(np.abs(tri[:, :, axis] - value) < tol, axis=1)] = 2 * axis + side
    tag = np.select([plane == 0, plane == 1], [LEFT, RIGHT], WALL).astype(np.int32)
    ct = es.ms.cell_tags
    parent_tag = np.zeros(es.ms.mesh.topology.index_map(tdim).size_local
                          + es.ms.mesh.topology.index_map(tdim).num_ghosts, dtype=np.int32)
    parent_tag[ct.indices] = ct.values
    cluster = parent_tag[np.asarray(es.parent_cells)[cells]]
    parts = es.comm.gather((ref, ref + disp, tag, cluster, plane), root=0)
    if es.comm.rank != 0:
        return None
    ref = np.concatenate([p[0] for p in parts]).reshape(-1, 3)
    cur = np.concatenate([p[1] for p in parts]).reshape(-1, 3)
    tag = np.concatenate([p[2] for p in parts])
    cluster = np.concatenate([p[3] for p in parts])
    plane = np.concatenate([p[4] for p in parts])
    scale = max(1.0, float(np.abs(ref).max(initial=1.0)))
    key = np.round(ref / (1e-10 * scale)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    points = cur[first]
    six = inverse.reshape(-1, 6)
    v0, v1, v2, m01, m12, m20 = six.T
    triangles = np.concatenate([np.stack(t, axis=1) for t in
                                ((v0, m01, m20), (m01, v1, m12), (m20, m12, v2), (m01, m12, m20))])
    plane = np.tile(plane, 4)
    points = _settle_faces(points, ref[first], triangles, plane >= 0, es.ms.box_lo,
                           es.ms.box_hi, tol)
    return Surface(points, ref[first], triangles, np.tile(tag, 4), np.tile(cluster, 4), plane)


@dataclass
class Surface:
    """The closed LM surface of the current state, on rank 0 (lengths in R)."""
    points: np.ndarray      # (N, 3) current positions
    ref: np.ndarray         # (N, 3) reference positions (NaN for nodes added on rank 0)
    triangles: np.ndarray   # (M, 3) indices into points
    tags: np.ndarray        # WALL / LEFT / RIGHT per triangle
    clusters: np.ndarray    # LM cluster tag per triangle
    plane: np.ndarray       # box face (2·axis + side) of a face-patch triangle; −1 on the interface


def _settle_faces(points, ref, triangles, box, lo, hi, tol):
    """Place the nodes of the box-face patches that the mechanics does not determine (rank 0).

    Where the liquid metal meets a face of the box (an electrode face, a mirror plane), the
    mechanics fixes the rim of the patch (interface nodes) and each node's coordinate normal to
    its face (the grip or symmetry condition); the in-plane position of the other nodes is an
    LM-only dof, which only the mesh extension placed, and a failed extension leaves tangled.
    Those coordinates take the discrete harmonic extension of the rim's displacement over the
    reference triangulation of the patches (each node's displacement the mean of its
    neighbours'; zero at λ = 1). :func:`remesh_patches` then replaces the patch interiors; what
    this placement decides is where the nodes on a line where two faces meet (an electrode face
    and a mirror plane) lie along it."""
    from scipy.sparse import coo_matrix, diags
    from scipy.sparse.linalg import spsolve

    fixed = np.zeros(len(points), dtype=bool)
    fixed[np.unique(triangles[~box])] = True      # on the interface: set by the mechanics
    on_face = np.zeros(len(points), dtype=bool)
    on_face[np.unique(triangles[box])] = True
    free_nodes = np.flatnonzero(on_face & ~fixed)
    if not len(free_nodes):
        return points
    t = triangles[box]
    edges = np.unique(_edges(t), axis=0)
    n = len(points)
    i, j = np.concatenate([edges[:, 0], edges[:, 1]]), np.concatenate([edges[:, 1], edges[:, 0]])
    A = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    degree = np.asarray(A.sum(axis=1)).ravel()
    out = points.copy()
    for axis in range(3):
        normal = (np.abs(ref[:, axis] - lo[axis]) < tol) | (np.abs(ref[:, axis] - hi[axis]) < tol)
        unknown = free_nodes[~normal[free_nodes]]   # its coordinate along the face's normal is set
        if not len(unknown):
            continue
        known = np.ones(n, dtype=bool)
        known[unknown] = False
        Auu = A[unknown][:, unknown]
        disp = points[:, axis] - ref[:, axis]
        rhs = A[unknown][:, known] @ disp[known]
        out[unknown, axis] = ref[unknown, axis] + spsolve((diags(degree[unknown]) - Auu).tocsc(),
                                                          rhs)
    return out


def _edges(triangles: np.ndarray) -> np.ndarray:
    """(3m, 2) node pairs of the triangles' edges, each pair sorted; row k·m + t is edge k of
    triangle t."""
    return np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                   triangles[:, [2, 0]]]), axis=1)


def _edge_neighbours(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (a[i], b[i]) of triangles that share an edge."""
    owner = np.tile(np.arange(len(triangles)), 3)
    _, inv = np.unique(_edges(triangles), axis=0, return_inverse=True)
    inv = np.asarray(inv).ravel()
    order = np.argsort(inv, kind="stable")
    same = inv[order][1:] == inv[order][:-1]
    return owner[order][1:][same], owner[order][:-1][same]


def _components(triangles: np.ndarray) -> list[np.ndarray]:
    """Edge-connected components of a triangle set (indices into it)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(triangles)
    a, b = _edge_neighbours(triangles)
    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m))
    n, label = connected_components(g, directed=False)
    return [np.flatnonzero(label == k) for k in range(n)]


def _boundary_loops(triangles: np.ndarray) -> list[np.ndarray] | None:
    """The closed boundary loops of a patch (node cycles); None if a boundary node has other
    than two boundary edges (a patch pinched at a point)."""
    uniq, count = np.unique(_edges(triangles), axis=0, return_counts=True)
    nbrs: dict[int, list[int]] = {}
    for a, b in uniq[count == 1]:
        nbrs.setdefault(int(a), []).append(int(b))
        nbrs.setdefault(int(b), []).append(int(a))
    if not nbrs or any(len(v) != 2 for v in nbrs.values()):
        return None
    loops, seen = [], set()
    for start in nbrs:
        if start in seen:
            continue
        loop, prev, cur = [start], -1, start
        seen.add(start)
        while True:
            a, b = nbrs[cur]
            nxt = a if a != prev else b
            if nxt == start:
                break
            loop.append(nxt)
            seen.add(nxt)
            prev, cur = cur, nxt
        loops.append(np.array(loop))
    return loops


def _cross2(uv: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle of (m, 3, 2) in-plane coordinates."""
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _signed_area(uv: np.ndarray) -> float:
    x, y = uv[:, 0], uv[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def remesh_patches(gmsh, surface: Surface) -> Surface:
    """Triangulate every face patch of the surface afresh inside its boundary loops (rank 0;
    gmsh initialised by the caller).

    The rim of a patch is set by the mechanics, its other nodes are not (see
    :func:`_settle_faces`), and near a neck crease no placement of the old patch triangles
    need be fold-free. gmsh meshes the plane region each patch covers instead, keeping the
    loop nodes as they are (each loop edge one mesh edge), so the patch stays conforming with
    the interface. Raises ValueError for a patch whose boundary is pinched at a point."""
    pts, tri, plane = surface.points, surface.triangles, surface.plane
    new_points = [pts]
    n_points = len(pts)
    keep = plane < 0
    out_tri, out_tag = [tri[keep]], [surface.tags[keep]]
    out_cl, out_plane = [surface.clusters[keep]], [plane[keep]]
    for pid in np.unique(plane[plane >= 0]):
        axis = int(pid) // 2
        uv_axes = [a for a in range(3) if a != axis]
        sel = np.flatnonzero(plane == pid)
        for comp in _components(tri[sel]):
            old = tri[sel[comp]]
            loops = _boundary_loops(old)
            if not loops:
                raise ValueError(f"a liquid-metal patch on a box face (axis {'xyz'[axis]}) is "
                                 "pinched at a point")
            areas = [abs(_signed_area(pts[lp][:, uv_axes])) for lp in loops]
            loops = [loops[i] for i in np.argsort(areas)[::-1]]  # the outer loop first
            gmsh.model.add("patch")
            geo = gmsh.model.geo
            lengths: dict[int, list[float]] = {}
            for lp in loops:
                seg = np.linalg.norm(pts[np.roll(lp, -1)] - pts[lp], axis=1)
                for k, v in enumerate(lp):
                    lengths.setdefault(int(v), []).extend([seg[k], seg[k - 1]])
            point_of = {v: geo.addPoint(*(float(c) for c in pts[v]), meshSize=float(np.mean(ls)))
                        for v, ls in lengths.items()}
            curve_loops = []
            for lp in loops:
                lines = [geo.addLine(point_of[int(a)], point_of[int(b)])
                         for a, b in zip(lp, np.roll(lp, -1))]
                for ln in lines:
                    geo.mesh.setTransfiniteCurve(ln, 2)
                curve_loops.append(geo.addCurveLoop(lines))
            surf = geo.addPlaneSurface(curve_loops)
            geo.synchronize()
            gmsh.model.mesh.generate(2)
            node_of = {int(gmsh.model.mesh.getNodes(0, p)[0][0]): v for v, p in point_of.items()}
            inner, coords, _ = gmsh.model.mesh.getNodes(2, surf)
            for k, t in enumerate(inner):
                node_of[int(t)] = n_points + k
            if len(inner):
                xyz = np.asarray(coords, dtype=float).reshape(-1, 3)
                xyz[:, axis] = pts[loops[0][0], axis]  # exactly on the face
                new_points.append(xyz)
                n_points += len(inner)
            _, enodes = gmsh.model.mesh.getElementsByType(2, surf)
            new = np.array([node_of[int(t)] for t in enodes], dtype=np.int64).reshape(-1, 3)
            gmsh.model.remove()
            # orient like the old patch (outward, as built in the reference state)
            want = np.sign(np.sum(_cross2(surface.ref[old][:, :, uv_axes])))
            flip = np.sign(_cross2(np.concatenate(new_points)[new][:, :, uv_axes])) != want
            new[flip] = new[flip][:, [0, 2, 1]]
            out_tri.append(new)
            out_tag.append(np.full(len(new), surface.tags[sel[comp[0]]]))
            out_cl.append(np.full(len(new), surface.clusters[sel[comp[0]]]))
            out_plane.append(np.full(len(new), pid))
    points = np.concatenate(new_points)
    ref = np.concatenate([surface.ref, np.full((len(points) - len(pts), 3), np.nan)])
    return Surface(points, ref, np.concatenate(out_tri), np.concatenate(out_tag),
                   np.concatenate(out_cl), np.concatenate(out_plane))


def surface_crossing(surface: Surface, lo, hi) -> tuple[str, float, np.ndarray] | None:
    """The deepest point of the interface beyond a face of the box that the liquid metal meets
    (an electrode face, a mirror plane), as (face, depth in R, reference position in R), or
    None. Near a neck squeezed shut, the elastomer from the neck's two sides meets at the
    mirror plane; the model has no contact, and the interface passes through the plane into
    its own mirror image. No closed surface can be meshed then."""
    inter = np.unique(surface.triangles[surface.plane < 0])
    worst = None
    for pid in np.unique(surface.plane[surface.plane >= 0]):
        axis, side = int(pid) // 2, int(pid) % 2
        at = float(np.mean(surface.points[surface.triangles[surface.plane == pid]][:, :, axis]))
        depth = (at - surface.points[inter, axis]) * (1.0 if side == 0 else -1.0)
        k = int(np.argmax(depth))
        if depth[k] > 1e-9 * max(1.0, float(hi[axis] - lo[axis])) and \
                (worst is None or depth[k] > worst[1]):
            value = float(lo[axis] if side == 0 else hi[axis])
            worst = (f"{'xyz'[axis]} = {value:g}", float(depth[k]), surface.ref[inter[k]])
    return worst


def surface_fold(surface: Surface) -> np.ndarray | None:
    """Reference position (R) of a place where the surface folds onto itself — two triangles
    sharing an edge with opposite normals (dihedral angle < 8°), a sheet of zero thickness —
    or None. gmsh cannot mesh such a surface ("overlapping facets")."""
    pts, tri = surface.points, surface.triangles
    p = pts[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    a, b = _edge_neighbours(tri)
    folded = np.einsum("ij,ij->i", n[a], n[b]) < -0.99
    if not folded.any():
        return None
    for t in (a[folded][0], b[folded][0]):
        ref = surface.ref[tri[t]]
        if np.all(np.isfinite(ref)):
            return ref.mean(axis=0)
    return p[a[folded][0]].mean(axis=0)


def mesh_surface(gmsh, points: np.ndarray, triangles: np.ndarray, tags: np.ndarray,
                 clusters: np.ndarray) -> None:
    """Build the gmsh model of the closed surfaces and tetrahedralise it (rank 0; gmsh
    initialised by the caller). One volume per cluster that touches both electrodes (the
    others carry no current); physical groups VOLUME (3-D) and WALL / LEFT / RIGHT (2-D)."""
    model = gmsh.model
    model.add("deformed_lm")
    by_tag: dict[int, list[int]] = {WALL: [], LEFT: [], RIGHT: []}
    node_owner = np.full(len(points), -1, dtype=np.int64)
    cluster_surfaces = []
    entities = []
    for c in np.unique(clusters):
        mine = clusters == c
        if not ((mine & (tags == LEFT)).any() and (mine & (tags == RIGHT)).any()):
            continue  # a cluster that does not join the electrodes carries no current
        surfaces = []
        for t in (WALL, LEFT, RIGHT):
            sel = np.flatnonzero((clusters == c) & (tags == t))
            if not len(sel):
                continue
            s = model.addDiscreteEntity(2)
            surfaces.append(s)
            by_tag[t].append(s)
            entities.append((s, sel))
        cluster_surfaces.append(surfaces)
    for s, sel in entities:
        used = np.unique(triangles[sel])
        new = used[node_owner[used] < 0]
        node_owner[new] = s
        model.mesh.addNodes(2, s, (new + 1).tolist(), points[new].ravel().tolist())
    for s, sel in entities:
        model.mesh.addElementsByType(s, 2, [], (triangles[sel] + 1).ravel().tolist())
    # a volume of the built-in kernel bounded by the discrete surfaces (gmsh 4.8 does not mesh
    # a discrete volume: "No elements in volume")
    volumes = [model.geo.addVolume([model.geo.addSurfaceLoop(s)]) for s in cluster_surfaces]
    model.geo.synchronize()
    model.addPhysicalGroup(3, volumes, VOLUME)
    for t, surfs in by_tag.items():
        if surfs:
            model.addPhysicalGroup(2, surfs, t)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.option.setNumber("Mesh.Optimize", 1)
    model.mesh.generate(3)


def _where(x) -> str:
    return "(" + ", ".join(f"{c + 0.0:.3f}" for c in x) + ") R of the reference state"


def fill_surface(gmsh, surface: Surface, ms) -> tuple[str | None, np.ndarray | None]:
    """Remesh the face patches and tetrahedralise (rank 0). Returns (None, None), or why the
    deformed liquid metal cannot be meshed, in physical terms, and where (reference, R)."""
    lo, hi = ms.box_lo, ms.box_hi
    crossing = surface_crossing(surface, lo, hi)
    if crossing is not None:
        face, depth, at = crossing
        axis = "xyz".index(face[0])
        kind = ("the electrode face" if axis == 0 else
                "the mirror plane" if face[0] in ms.mirror else "the box face")
        return (f"its surface passes {depth:.2g} R through {kind} {face} near {_where(at)}: a "
                "neck squeezed shut, the elastomer from its two sides meeting there (the model "
                "has no contact, so it lets them overlap)", at)
    try:
        surface = remesh_patches(gmsh, surface)
        fold = surface_fold(surface)
        if fold is not None:
            return (f"its surface folds onto itself near {_where(fold)}: a sheet of zero "
                    "thickness, the liquid squeezed flat at a neck or an elastomer ligament "
                    "between droplets squeezed to nothing", fold)
        mesh_surface(gmsh, surface.points, surface.triangles, surface.tags, surface.clusters)
    except Exception as exc:  # gmsh cannot fill a surface that touches itself
        return (f"gmsh: {str(exc).strip()}: its surface touches itself somewhere (a neck "
                "squeezed shut)", None)
    if not len(gmsh.model.mesh.getElementsByType(4)[0]):
        return "gmsh made no tetrahedra", None
    return None, None


def fill_in_child(surface: "Surface", ms, path: str, init_kwargs: dict
                  ) -> tuple[str | None, np.ndarray | None]:
    """:func:`fill_surface` in a forked child process, which writes the mesh to ``path`` (gmsh
    MSH, with its physical groups) when it succeeds. Returns what :func:`fill_surface` returns;
    a child that dies (gmsh 4.8 aborts the process when a mesher throws inside its OpenMP
    region) gives a reason that names the signal. Rank 0 only; gmsh not initialised here."""
    read, write = os.pipe()
    with warnings.catch_warnings():
        # Python ≥ 3.12 warns about fork() in a process with threads (a worker has its lease
        # keeper's): a lock another thread holds stays held in the child. The child takes none
        # of Python's (no logging, no MPI): it runs gmsh and NumPy, writes a pipe and leaves
        # with os._exit.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: no MPI, no logging, never returns
        code = 1
        try:
            import faulthandler

            faulthandler.disable()  # an abort is reported by the parent, not as a dump
            os.close(read)
            import gmsh

            gmsh.initialize(**init_kwargs)
            gmsh.option.setNumber("General.Terminal", 0)
            try:
                why, site = fill_surface(gmsh, surface, ms)
                if why is None:
                    gmsh.write(path)
            except Exception as exc:  # said in the parent, as the run's failure
                why, site = f"meshing it failed: {str(exc).strip()}", None
            with os.fdopen(write, "wb") as out:
                pickle.dump((why, site), out)
            code = 0
        finally:
            os._exit(code)
    os.close(write)
    with os.fdopen(read, "rb") as got:
        data = got.read()
    _, status = os.waitpid(pid, 0)
    if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0 and data:
        return pickle.loads(data)
    how = (f"ended by {signal.Signals(os.WTERMSIG(status)).name}" if os.WIFSIGNALED(status)
           else f"exit status {os.WEXITSTATUS(status)}")
    return (f"gmsh failed while meshing it ({how}): its surface touches itself somewhere (a "
            "neck squeezed shut) or is too distorted for gmsh's surface mesher", None)


class RemeshedElectrostatics:
    """Ω̂ of the deformed LM from a fresh mesh of it (collective; see the module docstring).

    Args:
        es: the run's :class:`.electrostatics.Electrostatics` with end-face electrodes (its
            submesh, displacement and solver choice are used).
        degree: Lagrange degree of φ.
        timings: dict to which ``lm_remesh`` (surface, meshing) and ``electrostatics`` seconds
            are added.
    """

    def __init__(self, es, degree: int = 2, timings: dict | None = None):
        self.es = es
        self.degree = degree
        self.timings = timings if timings is not None else {}
        self.comm = es.comm
        self.remeshes = 0
        self.dofs = 0
        self.cells = 0

    def _mesh(self):
        import gmsh

        from ..mesh.build import _gmsh_accepts_interruptible

        t0 = time.perf_counter()
        self.es._update_displacement()
        surface = deformed_surface(self.es)
        kwargs = {"interruptible": False} if _gmsh_accepts_interruptible(gmsh) else {}
        why, site = None, None
        with tempfile.TemporaryDirectory(prefix="lmee-remesh-") as tmp:
            path = os.path.join(tmp, "lm.msh")
            if self.comm.rank == 0:
                why, site = fill_in_child(surface, self.es.ms, path, kwargs)
            why, site = self.comm.bcast((why, site), root=0)
            gmsh.initialize(**kwargs)
            gmsh.option.setNumber("General.Terminal", 0)
            if self.comm.rank == 0 and why is None:
                gmsh.open(path)
            return self._distribute(gmsh, why, site, t0)

    def _distribute(self, gmsh, why, site, t0):
        """The mesh gmsh holds on rank 0, distributed (gmsh initialised; finalised here), or
        ElementInverted with ``why``."""
        try:
            if why is not None:
                context = {} if site is None else {"fold_site": {
                    "at": [float(c) for c in site], "det_f": None,
                    "phase": "liquid-metal surface"}}
                raise ElementInverted(
                    "the mechanics converged and the liquid-metal mesh cannot follow its "
                    f"boundary; the deformed liquid metal cannot be meshed afresh either: {why}; "
                    "lower lambda_max or refine the necks (mesh.neck_refinement)", **context)
            mesh, _, facet_tags = compat.model_to_mesh(gmsh.model, self.comm, 0, gdim=3)
        finally:
            gmsh.finalize()
        self.timings["lm_remesh"] = self.timings.get("lm_remesh", 0.0) + time.perf_counter() - t0
        return mesh, facet_tags

    def resistance(self) -> float:
        """Mesh the current deformed LM, solve, return Ω̂ (reduced model, V = 1, σ = 1)."""
        mesh, ft = self._mesh()
        t0 = time.perf_counter()
        self.remeshes += 1
        V = compat.function_space(mesh, compat.element(mesh, "Lagrange", self.degree))
        phi, psi = ufl.TrialFunction(V), ufl.TestFunction(V)
        dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": 2 * self.degree})
        a = fem.form(ufl.inner(ufl.grad(phi), ufl.grad(psi)) * dx)
        zero = fem.Constant(mesh, compat.ScalarType(0.0))
        L = fem.form(zero * psi * dx)
        fdim = mesh.topology.dim - 1
        mesh.topology.create_connectivity(fdim, mesh.topology.dim)
        bcs = []
        for value, t in ((0.0, LEFT), (1.0, RIGHT)):
            dofs = fem.locate_dofs_topological(V, fdim, ft.find(t))
            if self.comm.allreduce(len(dofs), op=MPI.SUM) == 0:
                raise LinearSolverFailed("the remeshed liquid metal does not touch both end "
                                         "faces: no electrode")
            bcs.append(fem.dirichletbc(compat.ScalarType(value), dofs, V))
        A = fem.petsc.assemble_matrix(a, bcs)
        A.assemble()
        b = fem.petsc.assemble_vector(L)
        fem.petsc.apply_lifting(b, [a], [bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem.petsc.set_bc(b, bcs)
        uh = fem.Function(V)
        x = compat.petsc_vec(uh)
        self.dofs = V.dofmap.index_map.size_global
        self.cells = mesh.topology.index_map(3).size_global
        ksp = potential_solver(self.comm, A, self.es.solver, self.es.rtol, f"lmee_rm{id(self)}_")
        try:
            ksp.solve(b, x)
            reason = ksp.getConvergedReason()
        finally:
            ksp.destroy()
            A.destroy()
            b.destroy()
        if reason <= 0:
            raise LinearSolverFailed(f"electrostatic solve on the remeshed liquid metal failed "
                                     f"(PETSc reason {reason})")
        uh.x.scatter_forward()
        power = assemble(self.comm, fem.form(ufl.inner(ufl.grad(uh), ufl.grad(uh)) * dx))
        self.timings["electrostatics"] = (self.timings.get("electrostatics", 0.0)
                                          + time.perf_counter() - t0)
        if not power > 0.0 or not np.isfinite(power):
            raise LinearSolverFailed(f"electrostatic power on the remeshed liquid metal is "
                                     f"{power}: no conducting path")
        return 1.0 / power
