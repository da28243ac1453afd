"""Every difference between the DOLFINx releases we support (0.5.2 on Debian 12, 0.9.0 on Debian 13).

Nothing outside this module tests versions. See ../shared/DOLFINX_COMPAT.md for the table this
follows. All functions are thin: they pick the call that exists and do nothing else.
"""

from __future__ import annotations

import numpy as np

import dolfinx
from dolfinx import fem
from petsc4py import PETSc

DOLFINX_VERSION: tuple[int, ...] = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])
_NEW = DOLFINX_VERSION >= (0, 7)

#: PETSc scalar type (real builds only are supported).
ScalarType = PETSc.ScalarType


def element(mesh, family: str, degree: int, shape: tuple[int, ...] = ()):
    """A Lagrange-type element on the mesh's cell (scalar if ``shape == ()``)."""
    if _NEW:
        import basix.ufl
        return basix.ufl.element(family, mesh.topology.cell_name(), degree, shape=shape)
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
    """gmsh model → (mesh, cell tags, facet tags), collective over ``comm``."""
    from dolfinx.io import gmshio
    out = gmshio.model_to_mesh(model, comm, rank, gdim=gdim)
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
    """Submesh of the given local entities → (submesh, parent index of each submesh entity)."""
    from dolfinx.mesh import create_submesh as _create
    out = _create(mesh, dim, np.asarray(entities, dtype=np.int32))
    return out[0], np.asarray(out[1], dtype=np.int32)


def dofmap_array(dofmap) -> np.ndarray:
    """Cell → dofs as a 2-D array (an AdjacencyList on 0.5, already an array later)."""
    lst = dofmap.list
    if isinstance(lst, np.ndarray):
        return lst
    arr = lst.array
    n = len(lst.offsets) - 1
    return arr.reshape(n, -1) if n else arr.reshape(0, 0)
