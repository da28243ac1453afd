"""Every difference between the DOLFINx releases we support (0.5.2 on Debian 12, 0.9.0 on Debian 13).

Nothing outside this module tests versions. The differences it covers: element classes (UFL's
on 0.5, basix.ufl's on 0.9), function-space constructors, expressions and their evaluation, the
gmsh reader, submesh maps and dofmap layouts, PETSc vectors of functions, version strings. All
functions are thin: they pick the call that exists and do nothing else, except where a release's
call does not scale (the 0.5 submesh).
"""

from __future__ import annotations

import numpy as np

import dolfinx
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

DOLFINX_VERSION: tuple[int, ...] = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])
_NEW = DOLFINX_VERSION >= (0, 7)

#: PETSc scalar type (real builds only are supported).
ScalarType = PETSc.ScalarType


def element(mesh, family: str, degree: int, shape: tuple[int, ...] = ()):
    """An element on the mesh's cell: Lagrange-type (scalar if ``shape == ()``, else a vector
    or tensor of them) or a vector-valued family such as ``"RT"`` (Raviart–Thomas, degree 1 =
    lowest order in both releases), whose value shape is its own."""
    if _NEW:
        import basix.ufl
        return basix.ufl.element(family, mesh.topology.cell_name(), degree,
                                 shape=shape if shape else None)
    import ufl
    if shape:
        return ufl.VectorElement(family, mesh.ufl_cell(), degree, dim=shape[0])
    return ufl.FiniteElement(family, mesh.ufl_cell(), degree)


def mixed_element(elements):
    if _NEW:
        import basix.ufl
        return basix.ufl.mixed_element(list(elements))
    import ufl
    return ufl.MixedElement(list(elements))


def function_space(mesh, elem):
    """Function space on ``mesh`` for an element from :func:`element` / :func:`mixed_element`."""
    if _NEW:
        return fem.functionspace(mesh, elem)
    return fem.FunctionSpace(mesh, elem)


def petsc_vec(u: fem.Function) -> PETSc.Vec:
    """The PETSc vector wrapping a Function's dof array (shares memory)."""
    return u.x.petsc_vec if _NEW else u.vector


def interpolation_points(V):
    pts = V.element.interpolation_points
    return pts() if callable(pts) else pts


def expression(expr, points):
    return fem.Expression(expr, points)


def eval_expression(expr, mesh, cells: np.ndarray) -> np.ndarray:
    """Evaluate a :class:`dolfinx.fem.Expression` on the given local cells → (ncells, npoints·size)."""
    if _NEW:
        return expr.eval(mesh, cells)
    return expr.eval(cells)


def quadrature_points(degree: int) -> np.ndarray:
    """Reference-tetrahedron quadrature points of the given degree."""
    import basix
    pts, _ = basix.make_quadrature(basix.CellType.tetrahedron, degree)
    return pts


def model_to_mesh(model, comm, rank: int = 0, gdim: int = 3):
    """gmsh model → (mesh, cell tags, facet tags), collective over ``comm``.

    Cells sharing a facet across ranks are ghosted on both (0.5's default; from 0.7 on the
    default is no ghosts), so integrals over interior facets (the liquid-metal interface)
    see both cells of every facet on any partition.
    """
    from dolfinx.io import gmshio
    kwargs = {}
    if _NEW:
        from dolfinx.mesh import GhostMode, create_cell_partitioner
        kwargs["partitioner"] = create_cell_partitioner(GhostMode.shared_facet)
    out = gmshio.model_to_mesh(model, comm, rank, gdim=gdim, **kwargs)
    if hasattr(out, "cell_tags"):  # named tuple in later releases
        return out.mesh, out.cell_tags, out.facet_tags
    return out[0], out[1], out[2]


def versions() -> dict[str, str]:
    """Software versions recorded in every result."""
    import mpi4py
    import petsc4py
    out = {"dolfinx": dolfinx.__version__, "petsc4py": petsc4py.__version__,
           "petsc": ".".join(str(v) for v in PETSc.Sys.getVersion()),
           "mpi4py": mpi4py.__version__, "numpy": np.__version__}
    try:
        import basix
        out["basix"] = basix.__version__
    except ImportError:  # pragma: no cover
        pass
    try:
        import ufl
        out["ufl"] = getattr(ufl, "__version__", "?")
    except ImportError:  # pragma: no cover
        pass
    return out


def create_submesh(mesh, dim: int, entities: np.ndarray):
    """Submesh of the given local cells → (submesh, parent index of each submesh cell).

    Each submesh cell keeps its parent's vertex order, so cell-local dofs of equal elements
    correspond one to one. From 0.6 on this is ``dolfinx.mesh.create_submesh``. In 0.5 that
    function is quadratic in the submesh size (fixed upstream in FEniCS/dolfinx#2411: 12.8 s
    for 282 k cells here, > 20 min for the liquid metal of the 225-droplet random cluster), so
    there the submesh is built with ``create_mesh`` from the owned cells instead (linear: 1.0 s
    for 282 k cells, 4.6–7.2 s for 1.17 M): :func:`_submesh_from_cells`.
    """
    entities = np.asarray(entities, dtype=np.int32)
    if DOLFINX_VERSION < (0, 6) and dim == mesh.topology.dim:
        return _submesh_from_cells(mesh, entities)
    from dolfinx.mesh import create_submesh as _create
    out = _create(mesh, dim, entities)
    return out[0], np.asarray(out[1], dtype=np.int32)


def _submesh_from_cells(mesh, cells: np.ndarray):
    """Submesh of the owned ``cells`` through ``create_mesh`` (0.5 only).

    Every rank passes its owned cells (as global geometry-node numbers, in the parent's node
    order: straight or curved cells alike) and its owned nodes' coordinates. The partitioner keeps each cell on the rank that passed
    it, so the parent of every submesh cell is local, and names as ghost destinations the ranks
    owning a selected facet neighbour: 0.5's ``create_mesh`` finds the vertices shared between
    ranks through those ghosts (without them every rank would get its own copy of its boundary
    vertices). The ghosts are then dropped (``GhostMode.none``: the submesh only carries cell
    integrals). ``original_cell_index`` maps each submesh cell back to its input position.
    A parent without ghost cells cannot name those neighbours; it falls back to
    ``dolfinx.mesh.create_submesh``.
    """
    from dolfinx.mesh import GhostMode, create_mesh, create_submesh
    import ufl

    comm, tdim = mesh.comm, mesh.topology.dim
    cell_map = mesh.topology.index_map(tdim)
    n_owned, n_ghost = cell_map.size_local, cell_map.num_ghosts
    if comm.size > 1 and comm.allreduce(n_ghost, op=MPI.SUM) == 0:
        out = create_submesh(mesh, tdim, cells)
        return out[0], np.asarray(out[1], dtype=np.int32)
    selected = np.zeros(n_owned + n_ghost, dtype=bool)
    selected[cells] = True
    selected[n_owned:] = _ghost_values(mesh, selected[:n_owned])
    owned = np.flatnonzero(selected[:n_owned]).astype(np.int32)
    targets = _ghost_targets(mesh, selected, owned)

    # Cells as global geometry-node numbers (the parent's node order, so a P2 geometry keeps
    # its edge nodes); each rank passes the coordinates of the nodes it owns.
    nodes = geometry_nodes(mesh)
    node_map = mesh.geometry.index_map()
    # (a rank may own no selected cell: the shape must not be inferred from an empty array)
    global_cells = node_map.local_to_global(nodes[owned].ravel()).reshape(len(owned),
                                                                          nodes.shape[1])
    x = mesh.geometry.x[:node_map.size_local]

    def keep_local(_comm, _nparts, _tdim, _cells, _ghost_mode):
        return targets

    domain = ufl.Mesh(mesh.ufl_domain().ufl_coordinate_element())
    sub = create_mesh(comm, global_cells.astype(np.int64), x, domain,
                      ghost_mode=GhostMode.none, partitioner=keep_local)
    first = comm.exscan(len(owned)) or 0
    inputs = np.asarray(sub.topology.original_cell_index, dtype=np.int64) - first
    return sub, owned[inputs].astype(np.int32)


def _ghost_values(mesh, owned_flags: np.ndarray) -> np.ndarray:
    """The owners' values of a per-cell flag on this rank's ghost cells."""
    Q = function_space(mesh, element(mesh, "DG", 0))
    flag = fem.Function(Q)
    dof = dofmap_array(Q.dofmap)[:, 0]
    n_owned = len(owned_flags)
    flag.x.array[dof[:n_owned]] = owned_flags
    flag.x.scatter_forward()
    return flag.x.array[dof[n_owned:]] > 0.5


def _ghost_targets(mesh, selected: np.ndarray, owned: np.ndarray):
    """Destinations of each owned selected cell: this rank, then the owners of its selected
    ghost facet neighbours (an AdjacencyList, as 0.5's cell partitioners return)."""
    from dolfinx import cpp

    tdim, rank = mesh.topology.dim, mesh.comm.rank
    cell_map = mesh.topology.index_map(tdim)
    n_owned = cell_map.size_local
    owner = np.concatenate([np.full(n_owned, rank), np.asarray(cell_map.owners)]).astype(np.int32)
    mesh.topology.create_connectivity(tdim - 1, tdim)
    f2c = mesh.topology.connectivity(tdim - 1, tdim)
    starts = f2c.offsets[:-1][np.diff(f2c.offsets) == 2]
    a, b = f2c.array[starts], f2c.array[starts + 1]
    cross = selected[a] & selected[b] & ((a < n_owned) != (b < n_owned))
    a, b = a[cross], b[cross]
    a_owned = a < n_owned
    mine, other = np.where(a_owned, a, b), np.where(a_owned, b, a)
    pairs = np.unique(np.stack([mine, owner[other]], axis=1), axis=0).reshape(-1, 2)
    position = np.full(n_owned, -1, dtype=np.int64)
    position[owned] = np.arange(len(owned))
    # one entry per (cell, rank): the cell's own rank first, then its ghost destinations
    cell = np.concatenate([np.arange(len(owned)), position[pairs[:, 0]]])
    ranks = np.concatenate([np.full(len(owned), rank), pairs[:, 1]]).astype(np.int32)
    is_ghost = np.concatenate([np.zeros(len(owned)), np.ones(len(pairs))])
    dest = ranks[np.lexsort((is_ghost, cell))]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(cell, minlength=len(owned)))])
    return cpp.graph.AdjacencyList_int32(dest, offsets.astype(np.int32))


def geometry_nodes(mesh) -> np.ndarray:
    """Cell → geometry nodes as a 2-D array (an AdjacencyList on 0.5, an array later)."""
    nodes = mesh.geometry.dofmap
    if isinstance(nodes, np.ndarray):
        return nodes
    n = len(nodes.offsets) - 1
    return nodes.array.reshape(n, -1) if n else nodes.array.reshape(0, 0)


def dofmap_array(dofmap) -> np.ndarray:
    """Cell → dofs as a 2-D array (an AdjacencyList on 0.5, already an array later)."""
    lst = dofmap.list
    if isinstance(lst, np.ndarray):
        return lst
    arr = lst.array
    n = len(lst.offsets) - 1
    return arr.reshape(n, -1) if n else arr.reshape(0, 0)
