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


def zigzag_voxel_scene(comm=MPI.COMM_WORLD, cells_per_r=2, bend=0.5):
    """A gmsh-free scene with liquid metal: a structured box [0, 6] × [−1.5, 1.5]² (in R) whose
    LM is a bent bar of whole cubes, |z| < 0.5 and |y − y_c(x)| < 0.5 with y_c = −bend, 0, −bend
    on x < 2, 2 ≤ x < 4, x ≥ 4 (one face-connected cluster from x = 0 to x = 6); ``bend = 0``
    is a straight bar of unit cross-section (exact Ω = 6/σR). The LM region is the same for
    every even ``cells_per_r`` (a fixed polyhedral geometry).

    Made by DOLFINx alone, it is the same mesh on every release, so it checks release invariance
    (C9) of mechanics and electrostatics together on a non-homogeneous deformation.
    """
    from dolfinx import mesh as dmesh

    from lmee_hpc.mesh import MeshedScene
    from lmee_hpc.mesh import tags as T

    lo, hi = np.array([0.0, -1.5, -1.5]), np.array([6.0, 1.5, 1.5])
    n = [int(round(cells_per_r * s)) for s in hi - lo]
    m = dmesh.create_box(comm, [lo, hi], n, dmesh.CellType.tetrahedron)
    tdim = m.topology.dim

    def in_lm(x):
        yc = np.where((x[0] >= 2.0) & (x[0] < 4.0), 0.0, -bend)
        return (np.abs(x[2]) < 0.5) & (np.abs(x[1] - yc) < 0.5)

    ncell = m.topology.index_map(tdim).size_local + m.topology.index_map(tdim).num_ghosts
    cells = np.arange(ncell, dtype=np.int32)
    mid = dmesh.compute_midpoints(m, tdim, cells).T
    ct = dmesh.meshtags(m, tdim, cells,
                        np.where(in_lm(mid), T.LM_BASE, T.ELASTOMER).astype(np.int32))
    m.topology.create_connectivity(tdim - 1, tdim)
    tags = []
    for x0, lm_tag, el_tag in ((lo[0], T.LEFT_LM, T.LEFT_EL), (hi[0], T.RIGHT_LM, T.RIGHT_EL)):
        f = dmesh.locate_entities_boundary(m, tdim - 1, lambda x, x0=x0: np.isclose(x[0], x0))
        fm = dmesh.compute_midpoints(m, tdim - 1, f).T
        # the end faces' LM part: the band at x = 0 and x = 6 is that of y_c = −0.5
        tags.append((f, np.where(in_lm(fm), lm_tag, el_tag)))
    idx = np.concatenate([t[0] for t in tags]).astype(np.int32)
    val = np.concatenate([t[1] for t in tags]).astype(np.int32)
    order = np.argsort(idx)
    ft = dmesh.meshtags(m, tdim - 1, idx[order], val[order])
    return MeshedScene(mesh=m, cell_tags=ct, facet_tags=ft, mirror=(), lm_clusters=(T.LM_BASE,),
                       box_lo=lo, box_hi=hi, volumes={"box": float(np.prod(hi - lo))})
