"""The compat layer's liquid-metal submesh: same cells, parent vertex order, parent map."""

from __future__ import annotations

import numpy as np
import pytest
from dolfinx import mesh as dmesh
from mpi4py import MPI

from lmee_hpc import compat


def _ball_cells(mesh):
    """Local cells whose midpoints lie in a ball: a curved, partly interior selection."""
    tdim = mesh.topology.dim
    n = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    mid = dmesh.compute_midpoints(mesh, tdim, np.arange(n, dtype=np.int32))
    return np.flatnonzero(np.linalg.norm(mid - 0.5, axis=1) < 0.4).astype(np.int32)


@pytest.mark.mpi
def test_submesh_keeps_cells_vertex_order_and_parents():
    comm = MPI.COMM_WORLD
    mesh = dmesh.create_unit_cube(comm, 10, 10, 10, ghost_mode=dmesh.GhostMode.shared_facet)
    cells = _ball_cells(mesh)
    owned = cells[cells < mesh.topology.index_map(3).size_local]
    sub, parent = compat.create_submesh(mesh, 3, cells)
    n_sub = sub.topology.index_map(3).size_local
    # Every selected cell appears once over all ranks (owned copies only; ghosts are extra).
    assert comm.allreduce(n_sub) == comm.allreduce(len(owned))
    # Parent map and vertex order: the k-th vertex of each submesh cell is the k-th vertex
    # of its parent, exactly (coordinates are copied, not recomputed).
    nodes_sub = compat.geometry_nodes(sub)
    nodes_par = compat.geometry_nodes(mesh)
    assert np.array_equal(sub.geometry.x[nodes_sub[:n_sub]],
                          mesh.geometry.x[nodes_par[parent[:n_sub]]])
    assert set(parent[:n_sub]) <= set(cells)
    if compat.DOLFINX_VERSION >= (0, 6):
        return
    # 0.5: the create_mesh route gives the same global cell set as dolfinx's own create_submesh.
    native = dmesh.create_submesh(mesh, 3, cells)
    ref = native[0]
    n_ref = ref.topology.index_map(3).size_local

    def volumes(m, n):
        x = m.geometry.x[compat.geometry_nodes(m)[:n]]
        return np.abs(np.linalg.det(x[:, 1:] - x[:, :1])) / 6.0

    assert comm.allreduce(volumes(sub, n_sub).sum()) == pytest.approx(
        comm.allreduce(volumes(ref, n_ref).sum()), rel=1e-13)
    assert comm.allreduce(n_ref) == comm.allreduce(n_sub)
    # Vertices shared between ranks are one vertex, not one per rank (a disconnected potential
    # otherwise): the global vertex count matches.
    assert sub.topology.index_map(0).size_global == ref.topology.index_map(0).size_global


@pytest.mark.mpi
def test_submesh_with_a_rank_that_selects_no_cell():
    """A rank whose part of the mesh holds no liquid metal contributes no cells (seen with a
    thin cylinder on 2 ranks: 0.5's path reshaped an empty cell array and raised on that rank
    only, leaving the other one waiting in a collective)."""
    comm = MPI.COMM_WORLD
    mesh = dmesh.create_unit_cube(comm, 4, 4, 4, ghost_mode=dmesh.GhostMode.shared_facet)
    n = mesh.topology.index_map(3).size_local
    cells = np.arange(n, dtype=np.int32) if comm.rank == 0 else np.zeros(0, dtype=np.int32)
    sub, parent = compat.create_submesh(mesh, 3, cells)
    im = sub.topology.index_map(3)
    assert im.size_global == comm.bcast(n, root=0)
    assert im.size_local == (n if comm.rank == 0 else 0)
    assert len(parent) >= im.size_local
