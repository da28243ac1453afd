"""Nested refinement of a gmsh mesh with its new boundary nodes on the CAD model.

A convergence study whose levels are meshed independently (a new gmsh mesh per h) carries the
mesh generator's noise: the levels are not refinements of one another, so the difference between
two levels mixes the discretisation error with a random change of the mesh, and quantities that
move by less than that noise (ΔΩ/Ω0, the gauge factor) show no order at all. Uniform refinement
of one coarse mesh removes the noise: every tetrahedron is split into eight (the edge midpoints
become nodes), so level i + 1 contains level i and the mesh size halves exactly.

gmsh's own refinement (``gmsh.model.mesh.refine``) places each new node of an edge that lies on
a curve or surface of the CAD model on that curve or surface (through its parametrisation), not
at the straight midpoint: the refined liquid-metal surface lies on the droplets, the neck rims
(fillets) and the box faces, whatever their shape, and the geometry converges with the mesh
(the volume lost to faceting falls by 4× per level). Interior nodes are straight midpoints.
Checked on gmsh 4.8 (Debian 12) and 4.13 (Debian 13): after two refinements every new node of
the LM–elastomer interface of two fused spheres lies on a sphere to 1e-15 R.

With ``order = 2`` the cells are made second-order after the refinement (``setOrder(2)``): the
edge nodes of the refined mesh are then placed on the CAD surfaces too (curved cells).
"""

from __future__ import annotations

#: Largest number of refinements accepted (each multiplies the number of cells by 8).
MAX_REFINE = 4


def refine(gmsh, levels: int, order: int = 1) -> None:
    """Refine the current gmsh mesh ``levels`` times, then set its element order.

    Args:
        gmsh: the initialised gmsh module holding a meshed model (OpenCASCADE geometry).
        levels: number of uniform refinements (0: leave the mesh as it is).
        order: geometric order of the final cells (1 straight, 2 curved on the CAD surfaces).

    Raises:
        ValueError: ``levels`` outside ``0 … MAX_REFINE``.
    """
    if not 0 <= levels <= MAX_REFINE:
        raise ValueError(f"refine levels must be 0 … {MAX_REFINE}, got {levels}")
    if levels == 0:
        return
    # Refine straight cells: the midpoints gmsh adds are then the only new nodes, and the
    # second-order nodes (if asked) are made on the final mesh.
    gmsh.model.mesh.setOrder(1)
    gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)  # new nodes on the CAD entities
    for _ in range(levels):
        gmsh.model.mesh.refine()
    if order > 1:
        gmsh.model.mesh.setOrder(order)
