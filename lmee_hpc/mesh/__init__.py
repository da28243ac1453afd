"""gmsh scene → DOLFINx mesh with tags (:func:`build_mesh`). The only subpackage importing gmsh."""

from .build import MeshedScene, build_mesh, cell_volumes

__all__ = ["MeshedScene", "build_mesh", "cell_volumes"]
