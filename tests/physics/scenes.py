"""Small scenes for the physics tests (test-sized meshes)."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

from lmee_hpc.spec import SceneSpec


def spec(geometry: dict, lambda_max=1.2, steps=2, h=0.6, **sections) -> SceneSpec:
    d = {"geometry": geometry, "loading": {"lambda_max": lambda_max, "steps": steps},
         "mesh": {"h": h, **sections.pop("mesh", {})}}
    d.update(sections)
    return SceneSpec.model_validate(d)


def block_scene(comm=MPI.COMM_WORLD, n=(4, 3, 3), size=(4.0, 2.0, 2.0)):
    """A homogeneous elastomer block meshed without gmsh (structured tets), tagged like a scene.

    Being independent of the mesher, it gives identical meshes on every release (check C9).
    """
    from dolfinx import mesh as dmesh

    from lmee_hpc.mesh import MeshedScene
    from lmee_hpc.mesh import tags as T

    lo = np.array([0.0, -size[1] / 2, -size[2] / 2])
    hi = lo + np.array(size)
    m = dmesh.create_box(comm, [lo, hi], list(n), dmesh.CellType.tetrahedron)
    tdim = m.topology.dim
    ncell = m.topology.index_map(tdim).size_local + m.topology.index_map(tdim).num_ghosts
    cells = np.arange(ncell, dtype=np.int32)
    ct = dmesh.meshtags(m, tdim, cells, np.full(ncell, T.ELASTOMER, dtype=np.int32))
    m.topology.create_connectivity(tdim - 1, tdim)
    left = dmesh.locate_entities_boundary(m, tdim - 1, lambda x: np.isclose(x[0], lo[0]))
    right = dmesh.locate_entities_boundary(m, tdim - 1, lambda x: np.isclose(x[0], hi[0]))
    idx = np.concatenate([left, right]).astype(np.int32)
    val = np.concatenate([np.full(len(left), T.LEFT_EL), np.full(len(right), T.RIGHT_EL)])
    order = np.argsort(idx)
    ft = dmesh.meshtags(m, tdim - 1, idx[order], val[order].astype(np.int32))
    return MeshedScene(mesh=m, cell_tags=ct, facet_tags=ft, mirror=(), lm_clusters=(),
                       box_lo=lo, box_hi=hi, volumes={"box": float(np.prod(size))})
