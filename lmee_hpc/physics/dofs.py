"""Parallel-safe dof selections on tagged meshes (collective over the mesh communicator)."""

from __future__ import annotations

import numpy as np
import ufl
import dolfinx.fem.petsc  # noqa: F401  (registers fem.petsc)
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat


def touched_dofs(V, dx, tags) -> np.ndarray:
    """Local dofs (owned and ghost) of the scalar space ``V`` whose support meets cells with any of
    ``tags``, on any rank.

    Found by assembling ∫ q dx(tag): a Lagrange basis function has a positive integral over every
    cell it touches, and the reverse scatter adds contributions from cells that live on other
    ranks, so an interface dof is seen as touched even when its neighbour cell is not ghosted.
    """
    q = ufl.TestFunction(V)
    one = fem.Constant(V.mesh, compat.ScalarType(1.0))
    form = sum((one * q * dx(int(t)) for t in tags[1:]), one * q * dx(int(tags[0])))
    b = fem.petsc.assemble_vector(fem.form(form))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    b.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    with b.localForm() as loc:
        vals = loc.array.copy()
    b.destroy()
    return np.flatnonzero(np.abs(vals) > 0).astype(np.int32)


def facets(facet_tags, values) -> np.ndarray:
    """Local facet indices carrying any of ``values``."""
    found = [facet_tags.find(int(v)) for v in values]
    return np.unique(np.concatenate(found)).astype(np.int32) if found else np.zeros(0, np.int32)


def global_sum(comm, value: float) -> float:
    return comm.allreduce(float(value), op=MPI.SUM)


def global_min(comm, value: float) -> float:
    return comm.allreduce(float(value), op=MPI.MIN)


def global_max(comm, value: float) -> float:
    return comm.allreduce(float(value), op=MPI.MAX)


def assemble(comm, form) -> float:
    """Assemble a compiled scalar form and sum over ranks."""
    return global_sum(comm, fem.assemble_scalar(form))
