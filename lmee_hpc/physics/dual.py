"""Upper bound of the resistance from a dual (flux) solve: with the primal Ω_h, a two-sided interval.

The primal potential φ_h (:mod:`.electrostatics`) minimises the electrostatic energy over a
subspace, so its conductance is too large and Ω_h ≤ Ω. The complementary principle (Thomson's)
bounds Ω from above: for every current density j that is divergence-free in the liquid metal,
has zero normal component on its insulated surface (the LM–elastomer interface and mirror
planes) and carries the total current I from one electrode to the other,

    Ω I² ≤ ∫ K⁻¹ j·j dV,        K = σ J F⁻¹F⁻ᵀ,   K⁻¹ = F Fᵀ/(σ J),

with equality for the true current (the cross term vanishes because φ is constant on each
electrode and j − j_true is divergence-free with no net current). So Ω_up = ∫K⁻¹ j_h·j_h / I_h²
is an upper bound for any admissible discrete j_h, however accurate.

j_h comes from the mixed (Raviart–Thomas) problem on the same reference LM mesh: find
j_h ∈ RT_k, ψ_h ∈ DG_{k−1} with j_h·n = 0 on the insulated facets and

    ∫ K⁻¹ j_h·τ − ∫ ψ_h ∇·τ = −∫_{x=L} V τ·n,      ∫ q ∇·j_h = 0

for all τ (τ·n = 0 on the insulated facets) and q. The divergence of RT_k lies in DG_{k−1}, so
∇·j_h = 0 holds pointwise (on curved cells too: the Piola map keeps it), and the normal trace
vanishes exactly on the insulated facets: j_h is admissible and Ω_h ≤ Ω ≤ Ω_up holds on the
mesh's geometry. The interval does not cover the geometry error (the LM surface of the mesh is
not the true one; straight cells cut the droplets' curvature) nor the mechanics error (the
displacement that deforms K is itself discrete): it bounds the electrostatic error of the
resistance of the meshed, discretely deformed liquid metal. Two more caveats: K⁻¹ of a deformed
state is rational in the cell coordinates, so its integral is exact only up to the quadrature
degree (``quadrature_degree``, default 2k + 4); and ∇·j_h = 0 holds to the accuracy of the
direct solve (MUMPS, ~1e-12 relative).

Degree: RT_k's energy error is O(h^{2k}); with k = 2 (the default) it matches the primal P2
potential's O(h⁴), so the interval closes as fast as the primal converges. The saddle-point
system is solved with MUMPS LDLᵀ (:class:`~.linear.DirectSolver`); it has about ten times the
primal's unknowns, so the bound is an output a scene asks for (``outputs.resistance_bounds``).
"""

from __future__ import annotations

import time

import numpy as np
import ufl
import dolfinx.fem.petsc  # noqa: F401
from dolfinx import fem
from dolfinx.mesh import locate_entities_boundary, meshtags
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat
from ..errors import LinearSolverFailed
from .dofs import assemble
from .kinematics import deformation_gradient
from .linear import DirectSolver

_LEFT, _RIGHT = 1, 2


class DualBound:
    """Upper bound Ω_up of the resistance of the current state of an :class:`Electrostatics`.

    Lives on the electrostatics' LM submesh and reads its displacement copy (call
    :meth:`upper_bound` right after ``es.resistance()``). Dimensionless like the primal: σ = 1,
    V = 1, lengths / R, reduced (mirrored) model. Collective.

    Args:
        es: the primal :class:`~.electrostatics.Electrostatics`.
        degree: Raviart–Thomas degree k (1: lowest order; 2: matches a P2 potential).
        quadrature_degree: quadrature of the forms (default 2k + 4 deformed, 2k at rest).
        timings: dict to which ``dual`` seconds are added (forms in ``forms``).
    """

    def __init__(self, es, degree: int = 2, quadrature_degree: int | None = None,
                 timings: dict | None = None):
        self.es = es
        self.timings = timings if timings is not None else {}
        t0 = time.perf_counter()
        sub = es.submesh
        self.comm = sub.comm
        self.degree = degree
        fdim = sub.topology.dim - 1
        sub.topology.create_connectivity(fdim, sub.topology.dim)
        lo, hi = float(es.ms.box_lo[0]), float(es.ms.box_hi[0])
        tol = 1e-9 * max(1.0, hi - lo)
        left = locate_entities_boundary(sub, fdim, lambda x: np.abs(x[0] - lo) < tol)
        right = locate_entities_boundary(sub, fdim, lambda x: np.abs(x[0] - hi) < tol)
        boundary = locate_entities_boundary(sub, fdim,
                                            lambda x: np.ones(x.shape[1], dtype=bool))
        insulated = np.setdiff1d(boundary, np.union1d(left, right)).astype(np.int32)
        idx = np.concatenate([left, right]).astype(np.int32)
        val = np.concatenate([np.full(len(left), _LEFT), np.full(len(right), _RIGHT)])
        order = np.argsort(idx)
        tags = meshtags(sub, fdim, idx[order], val[order].astype(np.int32))

        rt = compat.element(sub, "RT", degree)
        dg = compat.element(sub, "DG", degree - 1)
        W = compat.function_space(sub, compat.mixed_element([rt, dg]))
        self.W = W
        deformed = es.mech is not None
        qdeg = quadrature_degree or (2 * degree + (4 if deformed else 0))
        dx = ufl.Measure("dx", domain=sub, metadata={"quadrature_degree": qdeg})
        ds = ufl.Measure("ds", domain=sub, subdomain_data=tags,
                         metadata={"quadrature_degree": 2 * degree})
        if deformed:
            F = deformation_gradient(es.u_sub)
            resistivity = F * F.T / ufl.det(F)   # K⁻¹ = F Fᵀ / J
        else:
            resistivity = ufl.Identity(3)
        j, psi = ufl.TrialFunctions(W)
        tau, q = ufl.TestFunctions(W)
        n = ufl.FacetNormal(sub)
        one = fem.Constant(sub, compat.ScalarType(1.0))
        self.a = fem.form(ufl.inner(resistivity * j, tau) * dx - psi * ufl.div(tau) * dx
                          - q * ufl.div(j) * dx)
        self.L = fem.form(-one * ufl.inner(tau, n) * ds(_RIGHT))
        self.w = fem.Function(W)
        jh = self.w.sub(0)
        self.energy = fem.form(ufl.inner(resistivity * jh, jh) * dx)
        self.current_right = fem.form(-ufl.inner(jh, n) * ds(_RIGHT))
        self.current_left = fem.form(ufl.inner(jh, n) * ds(_LEFT))

        # j·n = 0 on the insulated facets: the RT dofs there (in W's numbering) take the value
        # of a zero Function on W itself (no collapsed sub-space: collapsing the RT part
        # crashes 0.5 on a rank without liquid-metal cells)
        dofs = fem.locate_dofs_topological(W.sub(0), fdim, insulated)
        self.bcs = [fem.dirichletbc(fem.Function(W), dofs)]
        self.A = fem.petsc.create_matrix(self.a)
        self.b = fem.petsc.create_vector(self.L)
        self.solver = DirectSolver(self.comm, f"lmee_dual{id(self)}_")
        self.timings["forms"] = self.timings.get("forms", 0.0) + time.perf_counter() - t0

    @property
    def dofs(self) -> int:
        """Global number of flux and multiplier dofs."""
        return self.W.dofmap.index_map.size_global * self.W.dofmap.index_map_bs

    def upper_bound(self) -> float:
        """Ω̂_up of the reduced model for the displacement the primal last used (collective).

        Raises:
            LinearSolverFailed: the saddle-point solve failed or carries no current.
        """
        t0 = time.perf_counter()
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
        self.solver.set_operator(A)
        x = compat.petsc_vec(self.w)
        reason = self.solver.solve(b, x)
        if reason <= 0:
            raise LinearSolverFailed(f"dual (flux) solve failed (PETSc reason {reason})")
        self.w.x.scatter_forward()
        energy = assemble(self.comm, self.energy)
        current = assemble(self.comm, self.current_right)
        balance = assemble(self.comm, self.current_left)
        self.timings["dual"] = self.timings.get("dual", 0.0) + time.perf_counter() - t0
        if not (current > 0.0 and np.isfinite(energy)):
            raise LinearSolverFailed(f"dual (flux) solve carries no current (I = {current:g})")
        if abs(balance - current) > 1e-6 * abs(current):
            raise LinearSolverFailed(f"dual flux is not conserved: {current:.12g} in, "
                                     f"{balance:.12g} out")
        return energy / current ** 2

    def destroy(self) -> None:
        self.solver.destroy()
        self.A.destroy()
        self.b.destroy()
