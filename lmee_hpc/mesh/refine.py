"""Nested refinement of a gmsh mesh with its new boundary nodes on the CAD model.

A convergence study whose levels are meshed independently (a new gmsh mesh per h) carries the
mesh generator's noise: the levels are not refinements of one another, so the difference between
two levels mixes the discretisation error with a random change of the mesh, and quantities that
move by less than that noise (ΔΩ/Ω0, the gauge factor) show no order at all. Uniform refinement
of one coarse mesh removes the noise: every tetrahedron is split into eight (the edge midpoints
become nodes), so level i + 1 contains level i and the mesh size halves exactly.

gmsh's refinement (``gmsh.model.mesh.refine``) makes the new nodes at the straight edge
midpoints; :func:`snap` then moves each node that lies on a curve or surface of the CAD model
to the closest point of that curve or surface (``gmsh.model.getClosestPoint``): the refined
liquid-metal surface lies on the droplets, the neck rims (rings of revolution) and the box
faces, whatever their shape, and the geometry converges with the mesh (the volume lost to
faceting falls by 4× per level). Interior nodes stay at the straight midpoints. A move that
would fold a cell (a flat cell at a coarse, strongly curved surface) is shortened, and tried
again at the next level. A rim of radius ρ needs cells of about ρ for that not to happen
(``mesh.rim_size``, which refined meshes and nested studies set). Checked on gmsh 4.8
(Debian 12) and 4.13 (Debian 13) by tests/mesh/test_refine.py: every new node of the LM surface
of a chain with its default rims, and of two spheres with an OCC-filleted neck, lies on its CAD
surface.

With ``order = 2`` the cells are made second-order after the refinement (``setOrder(2)``): the
edge nodes of the refined mesh are then placed on the CAD surfaces too (curved cells).
"""

from __future__ import annotations

#: Largest number of refinements accepted (each multiplies the number of cells by 8).
MAX_REFINE = 4


#: A node is moved only as far as keeps every cell around it at least this fraction of its
#: volume before the move (halving the move until it does, at most SNAP_HALVINGS times).
KEEP_VOLUME = 0.01
SNAP_HALVINGS = 8


def refine(gmsh, levels: int, order: int = 1) -> dict:
    """Refine the current gmsh mesh ``levels`` times, then set its element order.

    Each refinement splits every cell at its edge midpoints (``gmsh.model.mesh.refine`` with
    straight midpoints), then moves every node that lies on a CAD curve or surface towards the
    closest point of that entity (:func:`snap`). Runs on the rank that holds the gmsh model.

    Args:
        gmsh: the initialised gmsh module holding a meshed model (OpenCASCADE geometry).
        levels: number of uniform refinements (0: leave the mesh as it is).
        order: geometric order of the final cells (1 straight, 2 curved on the CAD surfaces).

    Returns:
        ``{"levels", "snapped", "partly_snapped", "max_gap"}``: nodes moved onto their surface,
        nodes moved only part of the way (a full move would have folded a cell; they are tried
        again at the next level), and the largest distance (R) left between such a node and its
        surface after the last level.

    Raises:
        ValueError: ``levels`` outside ``0 … MAX_REFINE``.
    """
    if not 0 <= levels <= MAX_REFINE:
        raise ValueError(f"refine levels must be 0 … {MAX_REFINE}, got {levels}")
    stats = {"levels": levels, "snapped": 0, "partly_snapped": 0, "max_gap": 0.0}
    if levels == 0:
        return stats
    gmsh.model.mesh.setOrder(1)
    for _ in range(levels):
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 1)
        gmsh.model.mesh.refine()
        stats.update(snap(gmsh))
    if order > 1:
        # straight edge nodes, then on their surfaces by the closest point (gmsh's own curved
        # nodes average parameters, which across a seam puts them on the far side)
        gmsh.model.mesh.setOrder(order)
        snap(gmsh)
    gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
    return stats


def _signed_volumes(x):
    import numpy as np
    return np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]),
                     x[:, 3] - x[:, 0]) / 6.0


def snap(gmsh) -> dict:
    """Move every node on a CAD curve or surface towards the closest point of that entity
    (``gmsh.model.getClosestPoint``), as far as keeps the cells around it unfolded.

    The closest point of a straight midpoint is its place on the surface whatever the surface's
    parametrisation. (gmsh's own curved midpoints average the end points' parameters; across the
    seam of a sphere that lands a node away from its edge — measured on a sawtooth chain: the
    refined mesh folded, with 1.6e-6 more volume than its box.) Where the full move would leave
    a cell around the node with less than :data:`KEEP_VOLUME` of its volume (a flat cell at a
    coarse, strongly curved surface), the move is halved until it does not; such a node keeps
    a gap to its surface and is moved again at the next refinement, whose smaller cells allow
    more of the move.

    Returns:
        ``{"snapped", "partly_snapped", "max_gap"}`` of this call.
    """
    import numpy as np

    tags, xs, _ = gmsh.model.mesh.getNodes()
    tags = tags.astype(np.int64)
    pos = np.zeros((int(tags.max()) + 1, 3))
    pos[tags] = xs.reshape(-1, 3)
    moving, target, param = [], [], []
    for dim in (1, 2):
        for _, tag in gmsh.model.getEntities(dim):
            nodes, x, _ = gmsh.model.mesh.getNodes(dim, tag, includeBoundary=False)
            if len(nodes) == 0:
                continue
            pts, par = gmsh.model.getClosestPoint(dim, tag, x)
            moving.append(nodes.astype(np.int64))
            target.append(np.reshape(pts, (-1, 3)))
            param += list(np.reshape(par, (len(nodes), dim)))
    if not moving:
        return {"snapped": 0, "partly_snapped": 0, "max_gap": 0.0}
    moving, target = np.concatenate(moving), np.vstack(target)
    start = pos[moving].copy()
    which = np.full(len(pos), -1, dtype=np.int64)
    which[moving] = np.arange(len(moving))
    cells = []  # corner nodes of every tetrahedron
    for _, vol in gmsh.model.getEntities(3):
        types, _, nodes = gmsh.model.mesh.getElements(3, vol)
        for etype, n in zip(types, nodes):
            per = gmsh.model.mesh.getElementProperties(etype)[3]
            cells.append(np.asarray(n, dtype=np.int64).reshape(-1, per)[:, :4])
    cells = np.vstack(cells)
    touched = cells[(which[cells] >= 0).any(axis=1)]
    before = _signed_volumes(pos[touched])
    sign = np.sign(before)
    t = np.ones(len(moving))
    for halving in range(SNAP_HALVINGS + 1):
        pos[moving] = start + t[:, None] * (target - start)
        bad = sign * _signed_volumes(pos[touched]) < KEEP_VOLUME * np.abs(before)
        if not bad.any():
            break
        culprits = np.unique(which[touched[bad]])
        culprits = culprits[culprits >= 0]
        t[culprits] = 0.0 if halving == SNAP_HALVINGS - 1 else 0.5 * t[culprits]
    else:
        pos[moving] = start + t[:, None] * (target - start)
    for k in np.flatnonzero(np.linalg.norm(pos[moving] - start, axis=1) > 0.0):
        gmsh.model.mesh.setNode(int(moving[k]), pos[moving[k]].tolist(), list(param[k]))
    part = t < 1.0
    gap = float(np.max(np.linalg.norm(target[part] - pos[moving[part]], axis=1))) \
        if part.any() else 0.0
    return {"snapped": int((~part).sum()), "partly_snapped": int(part.sum()), "max_gap": gap}
