"""Electrostatics on the (deformed) liquid metal, solved on the reference mesh.

    ∇·(σ J F⁻¹F⁻ᵀ ∇φ) = 0 in the LM,  φ = 0 on its part of x = 0,  φ = 1 on its part of x = L,
    insulated elsewhere (the elastomer does not conduct).

Dimensionless (σ = 1, lengths / R); the dimensional resistance is Ω = Ω̂ / (σ R). The resistance
comes from the energy, Ω̂ = V²/∫ (J F⁻¹F⁻ᵀ ∇φ)·∇φ with V = 1. A conforming Galerkin solution
minimises the energy over a subspace, so the computed conductance is an upper bound and
Ω̂_h ≤ Ω̂ (the error is of the order of the energy error, O(h^{2p}) for smooth fields).

The potential lives on a submesh of the liquid-metal cells only (the elastomer's dofs would be
dead weight). The linear solver is MUMPS Cholesky up to :data:`AUTO_ITERATIVE_DOFS` potential
dofs and CG + BoomerAMG above (``solver="auto"``); either can be asked for. At the reference
chain's 9.5 k dofs a factorisation and solve take 0.025 s against 0.17 s for the AMG set-up and
12 CG iterations; bench/electrostatics_solver.py measures the crossover.
"""

from __future__ import annotations

import time

import numpy as np
import ufl
import dolfinx.fem.petsc  # noqa: F401
from dolfinx import fem
from dolfinx.mesh import locate_entities_boundary
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat
from ..errors import ElementInverted, LinearSolverFailed
from .dofs import assemble, global_min
from .kinematics import deformation_gradient, pulled_back_conductivity

#: "auto" solves with CG + BoomerAMG above this many potential dofs, with MUMPS Cholesky below
#: (bench/electrostatics_solver.py, one core: the direct solve is 3.5–4× faster up to 110 k dofs
#: and 2.5× at 190 k; beyond, its fill, growing like N^(4/3), is what limits it)
AUTO_ITERATIVE_DOFS = 200_000
SOLVERS = ("auto", "direct", "iterative")


def _half_droplet(centre, radius, normal):
    """Marker of the points of a droplet on the side of its mid-plane that ``normal`` points
    to (reference coordinates, in R); a 1e-9 R margin keeps the plane itself out."""
    c, n = np.asarray(centre, float)[:, None], np.asarray(normal, float)[:, None]

    def inside(x):
        q = x - c
        return (np.einsum("ij,ij->j", q, q) <= (radius + 1e-9) ** 2) & \
            (np.einsum("ij,ij->j", q, n) > 1e-9)
    return inside


def potential_solver(comm, A, solver: str, rtol: float, prefix: str):
    """KSP for the SPD stiffness ``A`` of the potential: MUMPS Cholesky (``solver="direct"``) or
    CG + BoomerAMG to relative tolerance ``rtol`` ("iterative"); ``prefix``: a PETSc options
    prefix of its own."""
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(A)
    if solver == "direct":
        A.setOption(PETSc.Mat.Option.SPD, True)
        ksp.setType("preonly")
        ksp.getPC().setType("cholesky")
        ksp.getPC().setFactorSolverType("mumps")
    else:
        ksp.setType("cg")
        ksp.getPC().setType("hypre")
        ksp.getPC().setHYPREType("boomeramg")
        ksp.setTolerances(rtol=rtol, atol=1e-50, max_it=2000)
        # CG needs a symmetric preconditioner: symmetric hybrid Gauss–Seidel smoothing.
        ksp.setOptionsPrefix(prefix)
        PETSc.Options()[f"{prefix}pc_hypre_boomeramg_relax_type_all"] = "symmetric-SOR/Jacobi"
        ksp.setFromOptions()
    return ksp


class Electrostatics:
    """Resistance of the LM network for the current displacement (collective).

    The potential lives on a submesh of the liquid-metal cells only; the displacement is copied
    cell by cell from the parent mesh before each solve (same element, same cell vertex order).

    Args:
        ms: the meshed scene.
        u: the parent-mesh displacement Function space holder — a :class:`Mechanics` instance or
            None for the undeformed body (then no mechanics coefficient is compiled in).
        degree: Lagrange degree of φ.
        rtol: CG relative tolerance (iterative solver only).
        solver: "auto", "direct" (MUMPS Cholesky) or "iterative" (CG + BoomerAMG); "auto" is
            direct up to :data:`AUTO_ITERATIVE_DOFS` potential dofs.
        timings: dict to which stage times are added (seconds).
        terminals: () for the end faces; else two terminals (φ = 0, φ = 1) of
            :attr:`lmee_hpc.geometry.scene.Scene.terminals` ("face" or (centre, radius,
            normal)): the potential is fixed on the LM dofs of each terminal region, in the
            reference configuration (the regions are material and move with the droplet).
    """

    def __init__(self, ms, mech=None, degree: int = 2, rtol: float = 1e-10,
                 timings: dict | None = None, terminals: tuple = (), solver: str = "auto"):
        if solver not in SOLVERS:
            raise ValueError(f"solver.electrostatics must be one of {SOLVERS}, got {solver!r}")
        self.ms = ms
        self.mech = mech
        self.timings = timings if timings is not None else {}
        mesh = ms.mesh
        self.comm = mesh.comm
        t0 = time.perf_counter()
        lm_cells = np.unique(np.concatenate([ms.cell_tags.find(t) for t in ms.lm_clusters]))
        sub, parent_cells = compat.create_submesh(mesh, mesh.topology.dim, lm_cells)
        self.submesh = sub
        self.parent_cells = parent_cells  # parent cell of each local submesh cell
        V = compat.function_space(sub, compat.element(sub, "Lagrange", degree))
        self.V = V
        deformed = mech is not None
        qdeg = 2 * degree + (2 if deformed else 0)
        dx = ufl.Measure("dx", domain=sub, metadata={"quadrature_degree": qdeg})
        phi, psi = ufl.TrialFunction(V), ufl.TestFunction(V)
        if deformed:
            Vu = compat.function_space(sub, compat.element(sub, "Lagrange", 2, shape=(3,)))
            self.u_sub = fem.Function(Vu)
            self._copy_map = self._displacement_map(mech, Vu, parent_cells)
            K = pulled_back_conductivity(deformation_gradient(self.u_sub))
            # J at the points where K is integrated: K is positive definite only where J > 0
            self._det = compat.expression(ufl.det(deformation_gradient(self.u_sub)),
                                          compat.quadrature_points(qdeg))
        else:
            K = ufl.Identity(3)
        self.a = fem.form(ufl.inner(K * ufl.grad(phi), ufl.grad(psi)) * dx)
        self.phi = fem.Function(V, name="potential")
        zero = fem.Constant(sub, compat.ScalarType(0.0))
        self.L = fem.form(zero * psi * dx)
        self.energy = fem.form(ufl.inner(K * ufl.grad(self.phi), ufl.grad(self.phi)) * dx)
        self.timings["forms"] = self.timings.get("forms", 0.0) + time.perf_counter() - t0

        fdim = sub.topology.dim - 1
        sub.topology.create_connectivity(fdim, sub.topology.dim)
        lo, hi = float(ms.box_lo[0]), float(ms.box_hi[0])
        tol = 1e-9 * max(1.0, hi - lo)
        left = locate_entities_boundary(sub, fdim, lambda x: np.abs(x[0] - lo) < tol)
        right = locate_entities_boundary(sub, fdim, lambda x: np.abs(x[0] - hi) < tol)
        dofs = [fem.locate_dofs_topological(V, fdim, left),
                fem.locate_dofs_topological(V, fdim, right)]
        for i, term in enumerate(terminals):
            if term != "face":
                dofs[i] = fem.locate_dofs_geometrical(V, _half_droplet(*term))
        if min(self.comm.allreduce(len(d), op=MPI.SUM) for d in dofs) == 0:
            raise LinearSolverFailed("the liquid metal does not touch both electrodes (end "
                                     "faces or terminals): no electrode")
        self.bcs = [fem.dirichletbc(compat.ScalarType(float(v)), d, V)
                    for v, d in zip((0.0, 1.0), dofs)]
        self.A = fem.petsc.create_matrix(self.a)
        self.b = fem.petsc.create_vector(self.L)
        if solver == "auto":
            solver = "iterative" if self.dofs > AUTO_ITERATIVE_DOFS else "direct"
        self.solver = solver
        self.rtol = rtol
        # (the stiffness is symmetric positive definite: J > 0 is checked before each solve)
        self.ksp = potential_solver(self.comm, self.A, solver, rtol, f"lmee_es{id(self)}_")
        self.fallbacks = 0
        self.iterations = 0

    @staticmethod
    def _displacement_map(mech, Vu, parent_cells):
        """(submesh dof indices, parent mixed-space dof indices) for copying u cell by cell.

        Both spaces use the same P2 vector element on cells with the same vertex order, so the
        k-th dof of a submesh cell is the k-th displacement dof of its parent cell; the vector
        layout inside a cell is node-major (node·3 + component) in both.
        """
        parent = compat.dofmap_array(mech.W.sub(0).dofmap)[parent_cells]
        nodes = compat.dofmap_array(Vu.dofmap)
        if len(nodes) == 0:  # this rank holds no liquid metal
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        bs = Vu.dofmap.index_map_bs
        # flattened cell by cell (C order), so a rank without LM cells gives empty maps
        sub = nodes[:, :, None] * bs + np.arange(bs)[None, None, :]
        return sub.ravel(), parent.ravel()

    def _update_displacement(self):
        dst, src = self._copy_map
        self.u_sub.x.array[dst] = self.mech.w.x.array[src]
        self.u_sub.x.scatter_forward()

    def _direct_solve(self, b, x) -> int:
        self.fallbacks += 1
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(self.A)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        ksp.solve(b, x)
        reason = ksp.getConvergedReason()
        ksp.destroy()
        return reason

    @property
    def dofs(self) -> int:
        """Global number of potential dofs (all in the liquid metal)."""
        return self.V.dofmap.index_map.size_global * self.V.dofmap.index_map_bs

    def _check_orientation(self) -> None:
        """Refuse a folded liquid metal: with J ≤ 0 at a quadrature point the pulled-back
        conductivity J F⁻¹F⁻ᵀ is indefinite and the "resistance" is meaningless (seen as a jump
        of ΔΩ/Ω0 from 2.5 to 7e6 in one step once a neck cell folded between the mechanics'
        check points). The mechanics checks J at its own (degree-4) points only; J of a P2
        map is cubic, so it is checked again here at the electrostatic quadrature points."""
        sub = self.submesh
        n = sub.topology.index_map(sub.topology.dim).size_local
        vals = compat.eval_expression(self._det, sub, np.arange(n, dtype=np.int32))
        j_min = global_min(self.comm, float(np.min(vals)) if vals.size else np.inf)
        if not j_min > 0.0:
            raise ElementInverted(f"the deformed liquid metal folds (det F = {j_min:.3g} at an "
                                  "electrostatic quadrature point): refine the mesh at necks "
                                  "(mesh.neck_refinement) or lower lambda_max")

    def resistance(self) -> float:
        """Solve and return Ω̂ of the reduced model (V = 1, σ = 1); collective."""
        t0 = time.perf_counter()
        if self.mech is not None:
            self._update_displacement()
            self._check_orientation()
        A, b = self.A, self.b
        A.zeroEntries()
        fem.petsc.assemble_matrix(A, self.a, self.bcs)
        A.assemble()
        with b.localForm() as loc:
            loc.set(0.0)
        fem.petsc.assemble_vector(b, self.L)
        fem.petsc.apply_lifting(b, [self.a], [self.bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem.petsc.set_bc(b, self.bcs)
        x = compat.petsc_vec(self.phi)
        try:
            self.ksp.solve(b, x)
            reason = self.ksp.getConvergedReason()
        except PETSc.Error:  # a failed Cholesky factorisation raises
            reason = -1
        self.iterations = self.ksp.getIterationNumber()
        if reason <= 0:
            # Strongly anisotropic pulled-back conductivity (thin, stretched necks) can defeat
            # AMG, and a nearly singular stiffness a Cholesky factorisation: fall back to MUMPS
            # LU rather than fail.
            reason = self._direct_solve(b, x)
            if reason <= 0:
                first = "MUMPS Cholesky" if self.solver == "direct" else "CG + BoomerAMG"
                raise LinearSolverFailed(f"electrostatic solve failed: {first}, then MUMPS LU "
                                         f"(PETSc reason {reason})")
        self.phi.x.scatter_forward()
        power = assemble(self.comm, self.energy)
        self.timings["electrostatics"] = (self.timings.get("electrostatics", 0.0)
                                          + time.perf_counter() - t0)
        if not power > 0.0 or not np.isfinite(power):
            raise LinearSolverFailed(f"electrostatic power is {power}: no conducting path")
        return 1.0 / power

    def destroy(self):
        self.ksp.destroy()
        self.A.destroy()
        self.b.destroy()
