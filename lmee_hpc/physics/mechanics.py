"""Finite-strain incompressible mechanics of the elastomer with liquid-metal inclusions.

Dimensionless: lengths / R, stresses / μ (so μ = 1 in the elastomer).

Elastomer: incompressible neo-Hookean, Taylor–Hood (displacement P2, pressure p_e P1 used only in
elastomer cells; its dofs outside the elastomer are fixed to 0).

Liquid metal, two discretisations (either is acceptable if it passes the checks C1–C9 of
docs/theory/checks.md):

``fluid_cavity`` (default; the hydrostatic-fluid elements of commercial codes). Each connected LM
cluster c is a cavity of the elastomer filled with an incompressible fluid of uniform pressure
P_c, one unknown per cluster, that keeps the cluster's volume:

    Π(u, p_e, P) = ∫_E W(F) − p_e (J − 1) dV − Σ_c P_c (V_c(u) − V_c⁰),   V_c(u) = ∫_{LM_c} J dV.

V_c depends only on the cluster's boundary motion (det ∇φ is a null Lagrangian, and the cubic
J is integrated exactly), so the displacement dofs inside the liquid metal carry no mechanics:
the system is block-triangular and is solved in two stages per load level:

1. *Mechanics*: Newton on the elastomer displacements, p_e and the P_c, with the LM-only
   displacement rows held as identity rows (those dofs do not move). Each Newton step
   factorises the sparse Jacobian A once (MUMPS) and eliminates the m cluster pressures through
   the m×m Schur complement S = Bᵀ A⁻¹ B, B_c = ∂V_c/∂u (m + 1 cheap re-solves).
2. *Extension*: with the LM boundary now fixed, the LM-only dofs are moved to the stationary
   point of a compressible neo-Hookean energy ½(tr C − 3) − ln J + ½κ ln²J (κ = 10) over the LM,
   whose −ln J barrier keeps the map invertible; see :meth:`Mechanics.extend`. It carries no
   mechanics and is used only to pull electrostatics back to the reference mesh.

Solving the two together (as one Newton system) let the extension, which is the harder
nonlinear problem at the re-entrant neck creases, stall the mechanics: on the k = 1.7 chain the
elastomer residual was at 1e-14 while the coupled iteration stalled near λ = 1.8 on the extension
rows alone.

``soft_solid``. The LM is a neo-Hookean solid of shear modulus ε = μ_LM/μ, incompressible, with
its own P1 pressure p_l in LM cells only, so the pressure may jump across the interface. Converges
to the fluid as ε → 0 (check C6), but its near-zero shear lets the LM mesh distort at large
stretch; it is kept as the independent check of the fluid model.

Surface tension of the LM–elastomer interface, when given, adds its energy and the reference
pre-load of :mod:`.capillarity` to either model.

Boundary conditions: u_x = 0 on x = 0, u_x = (λ − 1)L on x = L, end faces free to contract,
lateral faces traction-free, u·n = 0 on mirror planes, and the rigid motions the symmetry leaves
(translations y, z; rotation about x) removed by pinning box corners on x = 0 — pins that carry no
load in the exact solution. In plane strain (``plane_strain=True``) the faces z = const of the box
are held in z as well (u_z = 0), so a homogeneous block takes F = diag(λ, 1/λ, 1) and the nominal
stress μ(λ − λ⁻³); no z pins are needed then.

Convergence is declared only if the residual norm (including the volume constraints) falls below
max(rtol·‖r₀‖, atol), and, in the cavity model, the extension converged too; NaN, growth or a
failed factorisation abort the attempt.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np
import ufl
import dolfinx.fem.petsc  # noqa: F401
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat
from ..mesh import tags as T
from . import capillarity as cap_forms
from . import linear
from .anderson import Anderson
from .dofs import assemble, facets, global_max, global_min, touched_dofs
from .kinematics import deformation_gradient, isochoric_neo_hookean

LM_MODELS = ("fluid_cavity", "soft_solid")


@dataclass
class NewtonOutcome:
    converged: bool
    iterations: int
    residual: float
    reason: str  # "converged", "max_it", "diverged", "stalled", "nan", "linear_solver"
    #: residual norm after the predictor and after each correction (dimensionless)
    residuals: list[float] = field(default_factory=list)
    #: null pivots MUMPS found in the last factorisation of a failed attempt (None: not known,
    #: e.g. the iterative solver)
    null_pivots: int | None = None
    #: Jacobians assembled and factorised by a converged attempt (0: it converged on the
    #: factors it started with); None: not counted
    factorisations: int | None = None

    def trace(self, last: int = 4) -> str:
        """The residual norms of the attempt, shortened: "1.3e-03 → 2.2e-05 → … → 2.0e-05"."""
        r = [f"{x:.2g}" for x in self.residuals]
        if len(r) > last + 1:
            r = r[:1] + ["…"] + r[-last:]
        return " → ".join(r)


class Mechanics:
    """Nonlinear problem on a meshed scene (collective over the mesh communicator).

    Args:
        ms: meshed scene (lengths in R).
        lm_model: "fluid_cavity" or "soft_solid".
        lm_ratio: ε = μ_LM/μ (soft_solid only).
        quadrature_degree: quadrature degree of the hyperelastic forms (set deliberately: the
            estimated degree of these forms is far too high).
        rtol, atol, max_it: Newton controls (atol on the dimensionless residual norm).
        linear_solver: "direct" (MUMPS), "iterative" (FGMRES + Schur field split with GAMG) or
            "auto" (MUMPS while its planned memory fits the ranks' available memory,
            :func:`.linear.choose`); see :mod:`.linear`.
        krylov_rtol: relative tolerance of the iterative linear solves.
        timings: dict to which stage times are added.
        capillarity: interface tension and reference LM pressures
            (:class:`.capillarity.Capillarity`); None or zero tension: none.
    """

    #: with the iterative solver, keep the preconditioner while each iteration cuts the
    #: residual at least this much (the direct solver's rule is :meth:`keep_factors`)
    REUSE_RATE = 0.05
    #: cost of a Jacobian assembly and factorisation in units of one Newton iteration on old
    #: factors (a residual and a re-solve). Measured on the reference chain (k = 1.7, n = 4,
    #: 46.5 k dofs, one rank): 0.81 s against 0.068 s; the ratio grows with the problem
    #: (the factorisation grows faster than a solve), so a fixed 12 errs towards refactorising
    FACTOR_COST = 12.0
    #: residual cut per iteration of Newton on fresh factors, for the cost comparison (measured
    #: 10⁻³–10⁻² on the reference chain)
    FRESH_RATE = 1e-2
    #: quadrature degree of the cavity terms (volume, its gradient and Hessian: exact at 3)
    VOLUME_QUADRATURE = 3
    #: differences kept by the Anderson acceleration of iterations on kept factors (0: none)
    ANDERSON_DEPTH = 5
    #: backtracking halvings of a Newton correction that raises the residual
    LINE_SEARCH_HALVINGS = 4
    #: an attempt is abandoned as stalled if after STALL_IT iterations ‖r‖ > STALL_RATIO·‖r₀‖
    #: and the last STALL_WINDOW iterations cut ‖r‖ by less than STALL_PROGRESS in all: a
    #: plateau. Steady linear convergence (rate ≈ 1/2, as Newton's at a nearly singular
    #: tangent: a state close to a bifurcation or limit point) goes on to ``max_it``.
    STALL_IT, STALL_RATIO, STALL_WINDOW, STALL_PROGRESS = 10, 1e-3, 3, 0.5
    #: bulk modulus κ of the LM mesh extension, relative to its shear modulus 1 (ν ≈ 0.45): an
    #: extension that resists volume change follows the volume-preserving motion of the liquid
    #: far better than κ = 1, which squashed the LM cells at the neck crease of a k = 1.7 chain
    #: to det F ≈ 0.11 at λ = 1.8 (κ = 10: 0.30, and 7 instead of 16 Newton iterations)
    EXT_BULK = 10.0

    def __init__(self, ms, lm_model: str = "fluid_cavity", lm_ratio: float = 1e-4,
                 quadrature_degree: int = 4, rtol: float = 1e-9, atol: float = 1e-11,
                 max_it: int = 25, timings: dict | None = None,
                 linear_solver: str = "direct", krylov_rtol: float = 1e-8,
                 options_prefix: str = "lmee_mech_", capillarity=None,
                 plane_strain: bool = False):
        if lm_model not in LM_MODELS:
            raise ValueError(f"lm_model must be one of {LM_MODELS}")
        self.ms = ms
        self.plane_strain = plane_strain
        self.comm = ms.mesh.comm
        self.timings = timings if timings is not None else {}
        self.rtol, self.atol, self.max_it = rtol, atol, max_it
        self.lm_ratio = lm_ratio
        mesh = ms.mesh
        self.has_lm = bool(ms.lm_clusters)
        self.model = lm_model if self.has_lm else "none"
        self.cavity = self.model == "fluid_cavity"
        t0 = time.perf_counter()
        P2 = compat.element(mesh, "Lagrange", 2, shape=(3,))
        P1 = compat.element(mesh, "Lagrange", 1)
        parts = [P2, P1, P1] if self.model == "soft_solid" else [P2, P1]
        self.W = compat.function_space(mesh, compat.mixed_element(parts))
        self.w = fem.Function(self.W)
        self.w_prev = fem.Function(self.W)   # last accepted state
        self.w_prev2 = fem.Function(self.W)  # the one before (for the predictor)
        dx = ufl.Measure("dx", domain=mesh, subdomain_data=ms.cell_tags,
                         metadata={"quadrature_degree": quadrature_degree})
        self.dx = dx
        dx_el = dx(T.ELASTOMER)
        dx_lm = sum((dx(t) for t in ms.lm_clusters[1:]), dx(ms.lm_clusters[0])) if self.has_lm else None
        fields = ufl.split(self.w)
        test = ufl.TestFunction(self.W)
        tests = ufl.split(test)
        u, v = fields[0], tests[0]
        self.u = u
        F = ufl.variable(deformation_gradient(u))
        J = ufl.det(F)
        one = fem.Constant(mesh, compat.ScalarType(1.0))

        def phase(mu, p, q, measure):
            W_ = isochoric_neo_hookean(F, mu)
            P = ufl.diff(W_, F) - p * J * ufl.inv(F).T
            return ufl.inner(P, ufl.grad(v)) * measure - q * (J - 1.0) * measure

        R = phase(one, fields[1], tests[1], dx_el)
        n_clusters = len(ms.lm_clusters)
        # cluster pressures (fluid cavity): one Constant each, and their history
        self.P = np.zeros(n_clusters)
        self.P_prev = np.zeros(n_clusters)
        self.P_prev2 = np.zeros(n_clusters)
        self._P_const = []
        self._dV_forms, self._V_forms = [], []
        if self.model == "soft_solid":
            eps = fem.Constant(mesh, compat.ScalarType(lm_ratio))
            R = R + phase(eps, fields[2], tests[2], dx_lm)
        elif self.cavity:
            # cof F = J F⁻ᵀ written without the division, so that a folded extension (J = 0 at
            # a point) cannot put a NaN into the elastomer rows
            dVdu = ufl.inner(ufl.cofac(F), ufl.grad(v))
            # J of the P2 map is a cubic, cof F a quadratic and ∂cof F/∂F linear in ∇u: the
            # volume, its gradient and its Hessian are cubics per cell, integrated exactly at
            # degree 3 (11 → 6 points; the Jacobian's LM cells are 8 % cheaper)
            dx3 = ufl.Measure("dx", domain=mesh, subdomain_data=ms.cell_tags,
                              metadata={"quadrature_degree": self.VOLUME_QUADRATURE})
            for tag in ms.lm_clusters:
                Pc = fem.Constant(mesh, compat.ScalarType(0.0))
                self._P_const.append(Pc)
                R = R - Pc * dVdu * dx3(tag)
                self._dV_forms.append(fem.form(dVdu * dx3(tag)))
                self._V_forms.append(fem.form(J * dx3(tag)))
            # Mesh-motion extension of the LM interior: a compressible neo-Hookean energy
            # ½(tr C − 3) − ln J + ½κ ln²J, whose −ln J barrier keeps the extension invertible
            # where a harmonic one folds (at the re-entrant neck creases under large stretch).
            Fe = deformation_gradient(u)
            Je = ufl.det(Fe)
            kappa = self.EXT_BULK
            psi = 0.5 * (ufl.tr(Fe.T * Fe) - 3.0) - ufl.ln(Je) + 0.5 * kappa * ufl.ln(Je) ** 2
            # The barrier acts where J is checked (min_det_f): on the forms' points and on
            # the degree-6 points; on the first alone, the P2 map could fold between them.
            dx6 = ufl.Measure("dx", domain=mesh, subdomain_data=ms.cell_tags,
                              metadata={"quadrature_degree": 6})
            dx_lm6 = sum((dx6(t) for t in ms.lm_clusters[1:]), dx6(ms.lm_clusters[0]))
            r_ext = ufl.derivative(0.5 * psi * (dx_lm + dx_lm6), self.w, test)
            self._ext_res = fem.form(r_ext)
            self._ext_jac = fem.form(ufl.derivative(r_ext, self.w, ufl.TrialFunction(self.W)))
        self.capillarity = None  # the interface tension's forms and reference pre-load
        if self.has_lm and capillarity is not None and capillarity.tension > 0.0:
            self.capillarity = cap_forms.InterfaceTension(
                capillarity, ms, self.W, self.w, test, [dx(t) for t in ms.lm_clusters],
                {"quadrature_degree": quadrature_degree})
            R = R + self.capillarity.residual
        self.R = fem.form(R)
        self.Jform = fem.form(ufl.derivative(R, self.w, ufl.TrialFunction(self.W)))
        # Reaction: the residual tested with the x-indicator of the right grip's dofs.
        self.w_react = fem.Function(self.W)
        self.reaction_form = fem.form(ufl.replace(R, {test: self.w_react}))
        # J of the P2 map is a cubic per cell: checked on the degree-6 points (as used by
        # electrostatics) as well as the forms' own, which alone missed folds between them
        pts = np.vstack([compat.quadrature_points(quadrature_degree), compat.quadrature_points(6)])
        self.detF_expr = compat.expression(J, pts)
        self._lm_forms = []
        if self.has_lm:
            p_l = fields[2] if self.model == "soft_solid" else one
            self._lm_forms = [(t, fem.form(p_l * dx(t)), fem.form(one * dx(t)), fem.form(J * dx(t)))
                              for t in ms.lm_clusters]
        self.timings["forms"] = self.timings.get("forms", 0.0) + time.perf_counter() - t0

        self._setup_bcs()
        plain = ufl.Measure("dx", domain=mesh, subdomain_data=ms.cell_tags)
        self._lm_dofs = []
        if self.model == "soft_solid":
            Q, to_W = self.W.sub(2).collapse()
            to_W = np.asarray(to_W)
            self._lm_dofs = [to_W[touched_dofs(Q, plain, [t])] for t in ms.lm_clusters]
        self.A = fem.petsc.create_matrix(self.Jform)
        self.A.setOption(PETSc.Mat.Option.KEEP_NONZERO_PATTERN, True)
        self.b = fem.petsc.create_vector(self.R)
        self.dw = self.A.createVecRight()
        if self.cavity:
            self._setup_cavity(plain)
        available = (linear.available_bytes_per_rank(self.comm) if linear_solver == "auto"
                     else float("inf"))
        kind = linear.choose(linear_solver, self.dofs, self.comm.size, available)
        owned = self.W.dofmap.index_map.size_local * self.W.dofmap.index_map_bs
        if kind == "direct":
            keep = None
            if self.cavity:  # the LM-only rows are identity rows: left out of the factorisation
                rows = np.setdiff1d(np.arange(owned, dtype=np.int64), self.ext_rows)
                start = self.A.getOwnershipRange()[0]
                keep = PETSc.IS().createGeneral((rows + start).astype(PETSc.IntType),
                                                comm=self.comm)
            self.linear = linear.DirectSolver(self.comm, options_prefix, keep=keep)
        else:
            pressures = [(1, dx_el, 1.0)]
            if self.model == "soft_solid":
                pressures.append((2, dx_lm, 1.0 / lm_ratio))
            keep = None
            if self.cavity:
                # the nodes whose three rows are all LM-only identity rows are left out; a node
                # with a constrained component keeps all three (GAMG aggregates whole nodes)
                out = np.zeros(owned, dtype=bool)
                out[self.ext_rows] = True
                _, to_W = self.W.sub(0).collapse()
                to_W = np.asarray(to_W, dtype=np.int64)
                nodes = to_W[: len(to_W) // 3 * 3].reshape(-1, 3)
                nodes = nodes[np.all(nodes < owned, axis=1)]
                partial = nodes[out[nodes].any(axis=1) & ~out[nodes].all(axis=1)]
                out[partial.ravel()] = False
                keep = np.flatnonzero(~out)
            self.linear = linear.BlockKrylov(self.W, self.bcs, pressures, self.comm,
                                             options_prefix, rtol=krylov_rtol, keep=keep)
        if linear_solver == "auto":  # why, in the record's solver options
            self.linear.options["auto"] = (
                f"{kind}: MUMPS planned at "
                f"{linear.direct_bytes_per_rank(self.dofs, self.comm.size) / 1e9:.2f} GB per "
                f"rank, {available / 1e9:.2f} GB available per rank")
        self.ksp = self.linear.ksp
        self.krylov_iterations = 0  # linear iterations of the iterative solver, cumulative
        #: the factors (and cavity solves) are those of the Jacobian at the accepted state, left
        #: by :meth:`negative_modes`; the next :meth:`newton` starts on them
        self._tangent_warm = False
        self.extension_iterations = 0  # Newton iterations of the LM extension, cumulative
        #: where the extension cannot follow its boundary: detach the LM interior (the
        #: electrostatics then remeshes the deformed liquid metal, :mod:`.remesh`) instead of
        #: failing the attempt; set by the caller
        self.lm_remesh = False
        self.lm_detached = False
        self.lam = self.lam_accepted = 1.0
        #: (λ, state) of the last accepted state whose extension was sound, kept at detaching
        self.detached_from = None
        self.detached_site = None
        self._elastomer_cells = None
        self.ext_tolerance = None  # residual tolerance of the extension's last try
        #: Anderson acceleration of the iterations on kept factors (direct solver)
        self._anderson = Anderson(self.comm, self.ANDERSON_DEPTH, shared=len(self.P) * self.cavity)
        if self.cavity:
            self._ext_solver = linear.extension_solver(self.comm, options_prefix + "ext_", kind)
            self._anderson_ext = Anderson(self.comm, self.ANDERSON_DEPTH)
        self.solver_options = {**self.linear.options, "quadrature_degree": quadrature_degree,
                               "newton_rtol": rtol, "newton_atol": atol, "newton_max_it": max_it,
                               "lm_model": self.model}
        if self.model == "soft_solid":
            self.solver_options["lm_ratio"] = lm_ratio
        if self.capillarity is not None:
            self.set_lm_pressures(self.capillarity.cap.pressures, history=True)

    # ----------------------------------------------------------------------------------- set-up
    def _setup_bcs(self):
        ms, W = self.ms, self.W
        mesh = ms.mesh
        fdim = mesh.topology.dim - 1
        mesh.topology.create_connectivity(fdim, mesh.topology.dim)
        self.length = float(ms.box_hi[0] - ms.box_lo[0])
        bcs = []
        self._bc_values = []  # (dofs in W, dofs in the value's space, value), per BC

        def add(value, dofs, space):
            bcs.append(fem.dirichletbc(value, dofs, space))
            self._bc_values.append((np.asarray(dofs[0]), np.asarray(dofs[1]), value))

        def component(i):
            sub = W.sub(0).sub(i)
            return sub, sub.collapse()[0]

        (Wx, Vx), (Wy, Vy), (Wz, Vz) = component(0), component(1), component(2)
        left = facets(ms.facet_tags, T.LEFT)
        right = facets(ms.facet_tags, T.RIGHT)
        add(fem.Function(Vx), fem.locate_dofs_topological((Wx, Vx), fdim, left), Wx)
        self.u_right = fem.Function(Vx)
        right_dofs = fem.locate_dofs_topological((Wx, Vx), fdim, right)
        add(self.u_right, right_dofs, Wx)
        self.w_react.x.array[right_dofs[0]] = 1.0
        if "y" in ms.mirror:
            dofs = fem.locate_dofs_topological((Wy, Vy), fdim, facets(ms.facet_tags, [T.SYM_Y]))
            add(fem.Function(Vy), dofs, Wy)
        if "z" in ms.mirror:
            dofs = fem.locate_dofs_topological((Wz, Vz), fdim, facets(ms.facet_tags, [T.SYM_Z]))
            add(fem.Function(Vz), dofs, Wz)
        lo, hi = ms.box_lo, ms.box_hi
        tol = 1e-8 * max(1.0, float(np.max(np.abs(hi - lo))))
        if self.plane_strain:  # u_z = 0 on the faces z = const (on the mirror plane already)
            zs = [hi[2]] if "z" in ms.mirror else [lo[2], hi[2]]
            dofs = fem.locate_dofs_geometrical(
                (Wz, Vz), lambda x: np.any([np.abs(x[2] - z) < tol for z in zs], axis=0))
            add(fem.Function(Vz), dofs, Wz)

        def corner(y, z):
            return lambda x: (np.abs(x[0] - lo[0]) < tol) & (np.abs(x[1] - y) < tol) & (np.abs(x[2] - z) < tol)

        pins = []
        if "y" not in ms.mirror:
            pins.append((Wy, Vy, corner(lo[1], lo[2])))            # translation y
        if "z" not in ms.mirror and not self.plane_strain:
            pins.append((Wz, Vz, corner(lo[1], lo[2])))            # translation z
            if "y" not in ms.mirror:
                pins.append((Wz, Vz, corner(hi[1], lo[2])))        # rotation about x
        for Wi, Vi, where in pins:
            dofs = fem.locate_dofs_geometrical((Wi, Vi), where)
            if self.comm.allreduce(len(dofs[0]), op=MPI.SUM) == 0:
                raise RuntimeError("rigid-motion pin: box corner is not a mesh vertex")
            add(fem.Function(Vi), dofs, Wi)
        # Pressure dofs outside their own phase carry no equation: fix them to zero.
        dx = ufl.Measure("dx", domain=mesh, subdomain_data=ms.cell_tags)
        phases = [(1, [T.ELASTOMER])]
        if self.model == "soft_solid":
            phases.append((2, list(ms.lm_clusters)))
        for i, phase_tags in phases:
            Q, to_W = W.sub(i).collapse()
            n_local = Q.dofmap.index_map.size_local + Q.dofmap.index_map.num_ghosts
            idle = np.setdiff1d(np.arange(n_local, dtype=np.int32), touched_dofs(Q, dx, phase_tags))
            if self.comm.allreduce(len(idle), op=MPI.SUM):
                to_W = np.asarray(to_W, dtype=np.int32)
                add(fem.Function(Q), [to_W[idle], idle], W.sub(i))
        self.bcs = bcs

    def _setup_cavity(self, dx):
        """Rows of the LM-only displacement dofs (extension rows) and the extension matrix."""
        W = self.W
        owned = W.dofmap.index_map.size_local * W.dofmap.index_map_bs
        bc_dofs = np.unique(np.concatenate([bc.dof_indices()[0] for bc in self.bcs]))
        self._bc_owned = bc_dofs[bc_dofs < owned]
        rows = []
        for i in range(3):
            Qi, to_W = W.sub(0).sub(i).collapse()
            to_W = np.asarray(to_W, dtype=np.int32)
            lm_only = np.setdiff1d(touched_dofs(Qi, dx, list(self.ms.lm_clusters)),
                                   touched_dofs(Qi, dx, [T.ELASTOMER]))
            rows.append(to_W[lm_only])
        rows = np.setdiff1d(np.concatenate(rows), bc_dofs)
        self.ext_rows = rows[rows < owned].astype(np.int32)  # owned rows only
        self.K_ext = fem.petsc.create_matrix(self._ext_jac)
        self.K_ext.setOption(PETSc.Mat.Option.KEEP_NONZERO_PATTERN, True)
        self._ext_vec = fem.petsc.create_vector(self._ext_res)
        start = self.A.getOwnershipRange()[0]
        self._ext_is = PETSc.IS().createGeneral((self.ext_rows + start).astype(PETSc.IntType),
                                                comm=self.comm)
        self._K_ii = None
        self._ext_warm = False  # the factors of K_ii are those of the last accepted extension
        self._ext_at_done = False  # they are the tangent at the continuation's converged state
        self._ext_predictor_folded = False  # the last try failed at its predictor step
        self._ext_full = self.K_ext.createVecRight()  # an increment of the whole state
        self._ext_tmp = self.K_ext.createVecLeft()
        self._B = [fem.petsc.create_vector(f) for f in self._dV_forms]  # ghosted: assembled into
        self._X = [self.A.createVecLeft() for _ in self.ms.lm_clusters]
        self._S = None  # S = BᵀX of the current factors (None: X to be solved again)
        self.V0 = np.array([assemble(self.comm, f) for f in self._V_forms])

    def set_lm_pressures(self, pressures, history: bool = False) -> None:
        """Set every LM cluster's pressure (/μ) in the current state, and with ``history`` in
        the accepted ones too (the start of the load stepping)."""
        if self.cavity:
            for arr in (self.P, self.P_prev, self.P_prev2) if history else (self.P,):
                arr[:] = pressures
            return
        for fn in (self.w, self.w_prev, self.w_prev2) if history else (self.w,):
            for dofs, P0 in zip(self._lm_dofs, pressures):
                fn.x.array[dofs] = P0
            fn.x.scatter_forward()

    # ---------------------------------------------------------------------------------- loading
    def set_stretch(self, lam: float) -> None:
        self.lam = lam
        self.u_right.x.array[:] = (lam - 1.0) * self.length

    def initial_guess(self, lam: float, lam_prev: float, lam_prev2: float | None) -> None:
        """Predictor for the next load level (call after :meth:`set_stretch` of ``lam``: the
        predictor takes the Dirichlet values as they are then).

        With two accepted states: linear extrapolation in λ. With one (the first step): the last
        state plus the increment of the homogeneous incompressible stretch,
        u = ((λ−1)x, (λ^(−1/2)−1)(y−y_c), (λ^(−1/2)−1)(z−z_c)), p_e = (λ⁻¹ − λ²)/3; in plane
        strain u = ((λ−1)x, (λ⁻¹−1)(y−y_c), 0), p_e = (2λ⁻² − λ² − 1)/3 (σ_yy = 0 in both).
        """
        if lam_prev2 is not None:
            r = (lam - lam_prev) / (lam_prev - lam_prev2)
            self.w.x.array[:] = self.w_prev.x.array + r * (self.w_prev.x.array - self.w_prev2.x.array)
            self.P[:] = self.P_prev + r * (self.P_prev - self.P_prev2)
            self._impose_bcs()
            return
        self.w.x.array[:] = self.w_prev.x.array
        self.P[:] = self.P_prev
        yc = 0.0 if "y" in self.ms.mirror else 0.5 * (self.ms.box_lo[1] + self.ms.box_hi[1])
        zc = 0.0 if "z" in self.ms.mirror else 0.5 * (self.ms.box_lo[2] + self.ms.box_hi[2])
        x0 = self.ms.box_lo[0]
        a1 = lam - lam_prev
        if self.plane_strain:
            a2, a3 = 1.0 / lam - 1.0 / lam_prev, 0.0

            def p_e(s):
                return (2.0 / s ** 2 - s ** 2 - 1.0) / 3.0
        else:
            a2 = a3 = lam ** -0.5 - lam_prev ** -0.5

            def p_e(s):
                return (1.0 / s - s ** 2) / 3.0
        V0, to_W = self.W.sub(0).collapse()
        du = fem.Function(V0)
        du.interpolate(lambda x: np.vstack([a1 * (x[0] - x0), a2 * (x[1] - yc), a3 * (x[2] - zc)]))
        self.w.x.array[np.asarray(to_W)] += du.x.array
        dp = p_e(lam) - p_e(lam_prev)
        scales = ((1, 1.0), (2, self.lm_ratio)) if self.model == "soft_solid" else ((1, 1.0),)
        for i, scale in scales:
            _, to_Q = self.W.sub(i).collapse()
            self.w.x.array[np.asarray(to_Q)] += scale * dp
        self._impose_bcs()

    def _impose_bcs(self) -> None:
        """Give the state its Dirichlet values exactly (the predictor reaches the grip's only to
        rounding, and moves the pressure dofs that carry no equation). A state that holds them
        needs no lifting term. The grip's are those of the last :meth:`set_stretch`."""
        a = self.w.x.array
        for in_w, in_v, value in self._bc_values:
            a[in_w] = value.x.array[in_v]
        self.w.x.scatter_forward()

    def _bcs_hold(self) -> bool:
        """Whether the state has every Dirichlet value exactly (on every rank): then the
        lifting term A·(g − w) of the residual is zero and is not assembled."""
        a = self.w.x.array
        ok = all(np.array_equal(a[in_w], value.x.array[in_v])
                 for in_w, in_v, value in self._bc_values)
        return bool(self.comm.allreduce(ok, op=MPI.LAND))

    def accept(self) -> None:
        self.lam_accepted = self.lam
        self.w_prev2.x.array[:] = self.w_prev.x.array
        self.w_prev.x.array[:] = self.w.x.array
        self.P_prev2[:] = self.P_prev
        self.P_prev[:] = self.P

    def restore(self) -> None:
        self.w.x.array[:] = self.w_prev.x.array
        self.P[:] = self.P_prev
        self._ext_warm = False  # the extension's last factors belong to a rejected attempt

    # ----------------------------------------------------------------------------------- Newton
    def _sync_pressures(self):
        for c, Pc in zip(self.P, self._P_const):
            Pc.value = c

    def _assemble_residual(self):
        """Residual b (with BC rows) and, for the cavity model, the volume misfits g; returns
        the norm of (b, g)."""
        self._sync_pressures()
        b = self.b
        with b.localForm() as loc:
            loc.set(0.0)
        fem.petsc.assemble_vector(b, self.R)
        x = compat.petsc_vec(self.w)
        if not self._bcs_hold():  # a pass over the cells as costly as a residual
            fem.petsc.apply_lifting(b, [self.Jform], [self.bcs], [x], -1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        if self.capillarity is not None and self.capillarity.preload is not None:
            b.axpy(-1.0, self.capillarity.preload)
        fem.petsc.set_bc(b, self.bcs, x, -1.0)
        if not self.cavity:
            return b.norm()
        b.array[self.ext_rows] = 0.0  # the extension is solved afterwards (extend)
        self.g = np.array([assemble(self.comm, f) for f in self._V_forms]) - self.V0
        return float(np.sqrt(b.norm() ** 2 + np.sum(self.g ** 2)))

    def _assemble_jacobian(self):
        A = self.A
        self._S = None  # X = A⁻¹B belongs to the old Jacobian
        A.zeroEntries()
        fem.petsc.assemble_matrix(A, self.Jform, self.bcs)
        A.assemble()
        if self.cavity:
            A.zeroRowsLocal(self.ext_rows, diag=1.0)
            for Bc, form in zip(self._B, self._dV_forms):
                with Bc.localForm() as loc:
                    loc.set(0.0)
                fem.petsc.assemble_vector(Bc, form)
                Bc.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
                Bc.array[self._bc_owned] = 0.0
                Bc.array[self.ext_rows] = 0.0

    def _solve_update(self) -> bool:
        """One Newton correction; False if the linear solver failed."""
        ksp, x = self.ksp, compat.petsc_vec(self.w)
        t2 = time.perf_counter()
        reason = self.linear.solve(self.b, self.dw)
        self.krylov_iterations += ksp.getIterationNumber()
        # a factorisation with (near-)null pivots can return non-finite corrections silently
        if reason <= 0 or not np.isfinite(self.dw.norm()):
            return False
        if self.cavity:
            if self._S is None:  # a new Jacobian: X = A⁻¹B again (a reused one reuses X)
                for Bc, Xc in zip(self._B, self._X):
                    # X changes little from one Jacobian to the next: the last X is the
                    # Krylov solver's start. Measured on the C4 sample (4 clusters, 42.5 k
                    # dofs, λ 1 → 1.2): 1497 against 2751 FGMRES iterations, 93 against
                    # 141 s, the same stress to 1e-15
                    reason = self.linear.solve(Bc, Xc, guess=True)
                    self.krylov_iterations += ksp.getIterationNumber()
                    if reason <= 0:
                        return False
                self._S = self._cavity_schur()
            rhs = self.g - np.array([Bc.dot(self.dw) for Bc in self._B])
            try:
                dP = np.linalg.solve(self._S, rhs)
            except np.linalg.LinAlgError:
                return False
            for Xc, d in zip(self._X, dP):
                self.dw.axpy(d, Xc)
            self.P -= dP
            self._dP = dP
        self.timings["solve"] = self.timings.get("solve", 0.0) + time.perf_counter() - t2
        x.axpy(-1.0, self.dw)
        self.w.x.scatter_forward()
        return True

    def _cavity_schur(self) -> np.ndarray:
        """S = BᵀX, X = A⁻¹B (the m×m cavity Schur complement; X solved beforehand)."""
        return np.array([[Bi.dot(Xj) for Xj in self._X] for Bi in self._B])

    def _step_back(self, fraction: float) -> None:
        """Undo ``fraction`` of the last Newton correction (line search)."""
        compat.petsc_vec(self.w).axpy(fraction, self.dw)
        self.w.x.scatter_forward()
        if self.cavity:
            self.P += fraction * self._dP

    def _accelerate(self) -> None:
        """Replace the correction just taken, f = −(dw, dP) from the factors in hand, by
        Anderson's combination of it with the earlier ones on the same factors (see
        :mod:`.anderson`); dw and dP become the step actually taken, so that
        :meth:`_step_back` undoes it."""
        n = self.dw.getLocalSize()
        x = compat.petsc_vec(self.w)
        dw = self.dw.array
        dP = self._dP if self.cavity else np.zeros(0)
        z = np.concatenate([x.array[:n] + dw, self.P + dP if self.cavity else dP])
        f = -np.concatenate([dw, dP])
        s = self._anderson.step(z, f)
        x.array[:n] = z[:n] + s[:n]
        self.w.x.scatter_forward()
        self.dw.array[:] = -s[:n]
        if self.cavity:
            self.P[:] = z[n:] + s[n:]
            self._dP = -s[n:]

    @classmethod
    def stalled(cls, trace: list[float]) -> bool:
        """Whether an attempt with residual norms ``trace`` (r₀, then one per iteration) is on a
        plateau (see ``STALL_IT``)."""
        it, r = len(trace) - 1, trace[-1]
        return (it >= cls.STALL_IT and r > cls.STALL_RATIO * trace[0]
                and r > cls.STALL_PROGRESS * trace[-1 - cls.STALL_WINDOW])

    def newton(self) -> NewtonOutcome:
        """Solve the current load level from the current state ``w`` (collective).

        The Jacobian is assembled and factorised on the first iteration, unless the factors of
        the accepted state's Jacobian are at hand (the stability check leaves them, direct
        solver): then the attempt starts on those. Later iterations reuse the factors while
        that is expected to be cheaper than refactorising (:meth:`keep_factors`; the iterative
        solver: while the residual falls by at least ``REUSE_RATE`` per iteration). A
        correction on reused factors that does not lower the residual is undone and taken
        again on a fresh Jacobian. Only the residual decides convergence, so reuse never
        changes what is accepted, only the path to it (to the Newton tolerance).

        A fresh Newton correction that raises the residual norm is halved (backtracking, at most
        ``LINE_SEARCH_HALVINGS`` times): near the neck creases at large stretch the full step
        overshoots. An attempt whose residual is still above ``STALL_RATIO``·‖r₀‖ after
        ``STALL_IT`` iterations and has not halved over the last ``STALL_WINDOW`` is abandoned
        as stalled, so the stepper cuts back early instead of spending ``max_it`` iterations on
        a plateau.
        """
        tm = self.timings
        t0 = time.perf_counter()
        r0 = self._assemble_residual()
        if not np.isfinite(r0):
            # the extrapolated predictor folds cells: start from the last accepted state (the
            # first correction then carries the new grip displacement)
            self.restore()
            r0 = self._assemble_residual()
        tm["assembly"] = tm.get("assembly", 0.0) + time.perf_counter() - t0
        r = r0
        trace = [float(r0)]

        def failed(it, res, why):
            null = getattr(self.linear, "null_pivots", None)
            return NewtonOutcome(False, it, res, why, trace,
                                 null() if null is not None and self.factorisations else None)

        if not np.isfinite(r0):
            return NewtonOutcome(False, 0, r0, "nan", trace)
        refactor = not self._tangent_warm
        self._tangent_warm = False
        self.factorisations = 0
        self._anderson.reset()
        target = max(self.rtol * r0, self.atol)
        for it in range(1, self.max_it + 1):
            if refactor:
                t0 = time.perf_counter()
                self._assemble_jacobian()
                t1 = time.perf_counter()
                tm["assembly"] = tm.get("assembly", 0.0) + t1 - t0
                self.linear.set_operator(self.A)
                try:
                    self.ksp.setUp()
                except PETSc.Error:
                    return failed(it, r, "linear_solver")
                tm["factorisation"] = tm.get("factorisation", 0.0) + time.perf_counter() - t1
                self.factorisations += 1
            if not self._solve_update():
                return failed(it, r, "linear_solver")
            if self.linear.kind == "direct" and self.ANDERSON_DEPTH:
                if refactor:
                    self._anderson.reset()
                self._accelerate()
            t0 = time.perf_counter()
            r_old, r = r, self._assemble_residual()
            if not refactor and not (np.isfinite(r) and r < r_old):
                # reused factors that no longer lower the residual: undo, refactorise
                self._step_back(1.0)
                r = self._assemble_residual()
                tm["assembly"] = tm.get("assembly", 0.0) + time.perf_counter() - t0
                refactor = True
                continue
            # Backtracking: a full step that raises the residual (or gives NaN, e.g. a log of a
            # negative J) is halved up to LINE_SEARCH_HALVINGS times; the last try is kept.
            alpha = 1.0
            for _ in range(self.LINE_SEARCH_HALVINGS if refactor else 0):
                if np.isfinite(r) and r <= r_old:
                    break
                self._step_back(0.5 * alpha)
                alpha *= 0.5
                r = self._assemble_residual()
            tm["assembly"] = tm.get("assembly", 0.0) + time.perf_counter() - t0
            trace.append(float(r))
            if not np.isfinite(r):
                return failed(it, r, "nan")
            if self.stalled(trace):
                return failed(it, r, "stalled")
            if r <= target:
                if self.cavity and not self.lm_detached and not self.extend():
                    if not self.lm_remesh:
                        return failed(it, r, "extension")
                    self.detach_lm()
                return NewtonOutcome(True, it, r, "converged", trace,
                                     factorisations=self.factorisations)
            if r > 1e6 * max(r0, self.atol):
                return failed(it, r, "diverged")
            if self.linear.kind == "direct":
                refactor = not self.keep_factors(r, r_old, target, self.max_it - it)
            else:
                refactor = r > self.REUSE_RATE * r_old
        return failed(self.max_it, r, "max_it")

    @classmethod
    def keep_factors(cls, r: float, r_old: float, target: float, its_left: int) -> bool:
        """Whether Newton's next iteration should reuse the factors it has (a chord iteration)
        instead of assembling and factorising the Jacobian again.

        The last iteration cut the residual norm from ``r_old`` to ``r``. Going on at that rate,
        the old factors reach ``target`` in n_old = ln(r/target)/ln(r_old/r) iterations; fresh
        ones, at ``FRESH_RATE`` per iteration, in n_new = ln(r/target)/ln(1/FRESH_RATE), after
        a factorisation that costs ``FACTOR_COST`` iterations. Keep while
        n_old ≤ n_new + FACTOR_COST and n_old fits in the ``its_left`` iterations. On the
        reference chain the factors of the accepted state cut the next level's residual by
        0.05–0.2 per iteration: 9–11 chord iterations instead of a factorisation and 4–5
        iterations.
        """
        if not (np.isfinite(r) and r < r_old):
            return False
        if r <= target:
            return True
        need = math.log(r / target)
        n_old = need / math.log(r_old / r)
        n_new = need / math.log(1.0 / cls.FRESH_RATE)
        return n_old <= min(float(its_left), n_new + cls.FACTOR_COST)

    # -------------------------------------------------------------------------------- stability
    @functools.cached_property
    def n_constraints(self) -> int:
        """Pressure unknowns that carry a constraint (not fixed by a BC), plus the clusters'."""
        owned = self.W.dofmap.index_map.size_local * self.W.dofmap.index_map_bs
        bc = np.unique(np.concatenate([b.dof_indices()[0] for b in self.bcs]))
        n = 0
        for i in range(1, self.W.num_sub_spaces):
            _, to_Q = self.W.sub(i).collapse()
            to_Q = np.asarray(to_Q)
            n += len(np.setdiff1d(to_Q[to_Q < owned], bc))
        return self.comm.allreduce(n, op=MPI.SUM) + len(self.P) * self.cavity

    def negative_modes(self) -> int | None:
        """Unstable directions of the current equilibrium (collective; direct solver only,
        None otherwise): negative eigenvalues of the tangent stiffness restricted to the
        constraints J = 1 (and V_c = V_c⁰).

        Sylvester's law on the saddle-point matrix K = [[A, −B], [−Bᵀ, 0]] (A the Jacobian with
        the elastomer pressures, B the cavity volume gradients): a stable equilibrium has exactly
        as many negative eigenvalues as constraints, so the excess, In₋(A) + In₋(−BᵀA⁻¹B) minus
        the number of constraints, counts the unstable modes. In₋(A) comes free with MUMPS's
        LDLᵀ of A (assembled and factorised here at the current state); the m×m cavity Schur
        complement is formed by m re-solves. Measured on the reference chain (k = 1.7, n = 4,
        h = 0.3 R): 0 up to λ = 1.600, 1 from λ = 1.625 on; Newton stalls at λ = 1.673 (with
        2 modes at λ = 1.806 on a path where the iterations had carried it further).
        """
        if self.linear.kind != "direct":
            return None
        t0 = time.perf_counter()
        self._assemble_jacobian()
        self.linear.set_operator(self.A)
        self.ksp.setUp()
        neg = self.linear.inertia()[0]
        self._tangent_warm = True  # the next Newton attempt starts on these factors
        if self.cavity:
            for Bc, Xc in zip(self._B, self._X):
                self.linear.solve(Bc, Xc)
            S = self._S = self._cavity_schur()
            neg += int(np.sum(np.linalg.eigvalsh(0.5 * (S + S.T)) > 0.0))
        n_constraints = self.n_constraints
        self.timings["factorisation"] = (self.timings.get("factorisation", 0.0)
                                         + time.perf_counter() - t0)
        return neg - n_constraints

    #: inverse iterations of :meth:`softest_mode`
    MODE_ITERATIONS = 40
    #: distance from a neck circle within which :meth:`softest_mode` counts a mode as at the
    #: neck, R
    NECK_BAND = 0.25

    def softest_mode(self, neck_distance=None) -> dict:
        """Where the softest mode of the current equilibrium lives (collective; call right
        after :meth:`negative_modes`, whose factorisation and cavity solves it reuses).

        Inverse iteration zₖ₊₁ = K⁻¹ M zₖ on the constrained tangent K (incompressibility and
        cavity volumes as in :meth:`negative_modes`), M the identity on the free displacement
        rows: it converges to the eigenvalue θ of smallest |θ|, the mode that has just crossed
        zero at the first unstable state and the near-null direction where Newton stalls.
        Returned, lengths in R: ``theta`` (θ/μ after the iterations), ``at`` (the node of
        largest |z|), ``r90`` (radius about it holding 90 % of Σ|z|², from a histogram with
        bins of 2 % of the box size) and, given ``neck_distance`` (points (n, 3) → distance to
        the nearest neck circle), ``near_necks``: the share of Σ|z|² within
        :data:`NECK_BAND` of a neck circle. On the reference chain (k = 1.7, n = 4,
        h = 0.3 R, λ = 1.65): θ = 1.3e-3, the node on the neck circle between the last two
        droplets, 91 % of the mode within 0.1 R and 98 % within 0.2 R of that circle. Where
        several necks are alike the mode may be shared between them (``r90`` then spans
        them, ``near_necks`` does not change).
        """
        owned = self.W.dofmap.index_map.size_local * self.W.dofmap.index_map_bs
        V, to_W = self.W.sub(0).collapse()
        to_W = np.asarray(to_W, dtype=np.int64)
        free = np.zeros(owned)
        u_owned = to_W[to_W < owned]
        free[u_owned] = 1.0
        free[self._bc_owned] = 0.0
        if self.cavity:
            free[self.ext_rows] = 0.0
        A = self.A
        b, z, Az = A.createVecLeft(), A.createVecLeft(), A.createVecLeft()
        start = A.getOwnershipRange()[0]
        b.array[:] = free * np.random.default_rng(start).standard_normal(owned)
        m = len(self._B) if self.cavity else 0
        S = self._cavity_schur() if m else None
        theta = 0.0
        for _ in range(self.MODE_ITERATIONS):
            self.linear.solve(b, z)
            if m:  # stay on the cavity-volume constraints: z − X S⁻¹ Bᵀz
                c = np.linalg.solve(S, np.array([Bc.dot(z) for Bc in self._B]))
                for Xc, d in zip(self._X, c):
                    z.axpy(-d, Xc)
            b.array[:] = free * z.array
            nrm = b.norm()
            z.scale(1.0 / nrm)
            b.scale(1.0 / nrm)
            A.mult(z, Az)
            theta = z.dot(Az)
        # amplitude per owned node (|z|² over its components)
        x = V.tabulate_dof_coordinates()
        sel = np.flatnonzero(to_W < owned)
        amp = np.zeros(len(x))
        np.add.at(amp, sel // 3, (free[to_W[sel]] * z.array[to_W[sel]]) ** 2)
        n_owned = V.dofmap.index_map.size_local
        amp, x = amp[:n_owned], x[:n_owned]
        k = int(np.argmax(amp)) if len(amp) else 0
        best = (float(amp[k]) if len(amp) else -1.0, self.comm.rank)
        peak, owner = self.comm.allreduce(best, op=MPI.MAXLOC)
        at = self.comm.bcast(x[k] if self.comm.rank == owner else None, root=owner)
        size = float(np.linalg.norm(self.ms.box_hi - self.ms.box_lo))
        edges = np.linspace(0.0, size, 51)
        hist = np.histogram(np.linalg.norm(x - at, axis=1), edges, weights=amp)[0]
        hist = self.comm.allreduce(hist, op=MPI.SUM)
        cum = np.cumsum(hist) / max(hist.sum(), 1e-300)
        r90 = float(edges[1:][np.searchsorted(cum, 0.9)])
        b.destroy(), z.destroy(), Az.destroy()
        out = {"theta": float(theta), "at": [float(c) for c in at], "r90": r90}
        if neck_distance is not None:
            near = float(np.sum(amp[neck_distance(x) < self.NECK_BAND])) if len(x) else 0.0
            total = self.comm.allreduce(float(amp.sum()), op=MPI.SUM)
            out["near_necks"] = self.comm.allreduce(near, op=MPI.SUM) / max(total, 1e-300)
        return out

    # -------------------------------------------------------------------- LM mesh extension
    #: smallest fraction of the boundary increment the extension's continuation may try
    EXT_MIN_FRACTION = 1.0 / 64
    #: the same where the electrostatics may remesh the deformed liquid metal instead
    #: (``lm_remesh``): a boundary increment the map cannot follow in eight pieces means cells
    #: squeezed to det F ~ 10⁻³, whose pull-back is poor anyway, and continuing cost the
    #: rectangular family job (k = 1.7, m = p = 2) 132 tries and ~10 min between λ = 1.6 and 1.64
    EXT_MIN_FRACTION_REMESH = 1.0 / 8
    #: Newton iterations of one extension try
    EXT_MAX_IT = 25
    #: relative tolerance of an extension try, on ‖K_iΓ Δ_Γ‖ (the load of the boundary's
    #: motion). The map carries no mechanics, and the resistance of the deformed LM depends on
    #: its interior only through the discretisation: on the reference curve 1e-6 instead of
    #: the mechanics' 1e-9 moves G by 1.9e-8 and ΔΩ/Ω0(2) by 7e-9 (relative; the discretisation
    #: error is ~1e-3) and saves 1.3 s of 20
    EXT_RTOL = 1e-6

    def _ext_residual(self) -> np.ndarray:
        """Extension residual on the owned LM-only rows (NaN where the map has folded)."""
        e = self._ext_vec
        with e.localForm() as loc:
            loc.set(0.0)
        fem.petsc.assemble_vector(e, self._ext_res)
        e.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        return e.array[self.ext_rows].copy()

    def _ext_jacobian(self) -> None:
        """Assemble the extension Jacobian; factorise its LM-only block K_ii."""
        K = self.K_ext
        K.zeroEntries()
        fem.petsc.assemble_matrix(K, self._ext_jac)
        K.assemble()
        self._K_ii = K.createSubMatrix(self._ext_is, self._ext_is, submat=self._K_ii)
        self._ext_solver.set_operator(self._K_ii)
        self._ext_solver.ksp.setUp()

    def _ext_solve(self, rhs: np.ndarray) -> np.ndarray | None:
        """K_ii⁻¹ rhs on the owned LM-only rows, None if the solve failed."""
        b, x = self._K_ii.createVecs()
        b.array[:] = rhs
        out = x.array.copy() if self._ext_solver.solve(b, x) > 0 else None
        b.destroy(), x.destroy()
        if not self.comm.allreduce(out is not None and bool(np.all(np.isfinite(out))), op=MPI.LAND):
            return None
        return out

    def _norm(self, local: np.ndarray) -> float:
        return float(np.sqrt(self.comm.allreduce(float(local @ local), op=MPI.SUM)))

    def _set_state(self, values: np.ndarray, interior: np.ndarray | None = None) -> None:
        self.w.x.array[:] = values
        if interior is not None:
            self.w.x.array[self.ext_rows] = interior
        self.w.x.scatter_forward()

    def extend(self) -> bool:
        """Move the LM-only displacement dofs to the extension of the current LM boundary
        (collective; called once the mechanics has converged).

        Continuation from the last accepted state: every other dof (the LM boundary) goes a
        fraction s of the way from its accepted value to its new one. The interior starts from
        the tangent predictor δ_i = −K_ii⁻¹ K_iΓ Δ_Γ of the last converged extension, then
        Newton on the extension's stationarity, each correction halved while it folds the map
        (NaN from ln J, J ≤ 0) or raises the residual. A converged try doubles the next
        fraction, a failed one halves it; below :attr:`EXT_MIN_FRACTION` (or
        :attr:`EXT_MIN_FRACTION_REMESH` where the caller can remesh, ``lm_remesh``) the LM mesh
        cannot follow its boundary without folding, and False is returned (state left as it
        came, the interior at the last try). Iterations are added to ``extension_iterations``.

        The predictor's tangent is the one last factorised (by the previous try, or by the
        extension of the accepted state) rather than a new factorisation at the accepted state:
        the two states differ by at most the last Newton correction, and Newton decides
        convergence either way. A try that fails with it is repeated once with a fresh tangent
        before the fraction is halved, unless its predictor step already folded the map: that
        says the boundary's step is too long, not that the tangent is stale (on the sawtooth
        k = 1.7, θ = 60° at λ 1.9 → 2 a fresh tangent never saved such a try, and cost 1.6 s
        each time). The shorter try starts on the factors in hand if they are the tangent at
        ``done`` (the failed try never refactorised) or if the failed try's predictor only went
        too far, instead of assembling a tangent again. On the reference
        chain (k = 1.7, n = 4, λ 1 → 2 in 10 steps) this halves the extension's
        factorisations. Its iterations on kept factors are Anderson-accelerated like Newton's.
        """
        t0 = time.perf_counter()
        target = self.w.x.array.copy()
        done = self.w_prev.x.array.copy()
        base = done.copy()
        s_done, ds = 0.0, 1.0
        reuse = self._ext_warm
        self._ext_warm = False
        self._ext_at_done = False  # whether the factors in hand are the tangent at ``done``
        try:
            while s_done < 1.0:
                s = min(1.0, s_done + ds)
                trial = target if s == 1.0 else base + s * (target - base)
                if self._extend_to(done, trial, reuse):
                    done = self.w.x.array.copy()
                    s_done = s
                    ds *= 2.0
                    reuse = True  # the last factors are those of a state near the new ``done``
                    self._ext_at_done = False
                    continue
                if reuse and not self._ext_at_done and not self._ext_predictor_folded:
                    reuse = False  # the same try again, with the tangent at ``done`` itself
                    continue
                # a shorter try from the same ``done``, on the factors in hand if they are the
                # tangent there (the failed try never refactorised), or if they were good
                # enough for a predictor that only went too far
                reuse = self._ext_at_done or (reuse and self._ext_predictor_folded)
                ds *= 0.5
                if ds < (self.EXT_MIN_FRACTION_REMESH if self.lm_remesh else self.EXT_MIN_FRACTION):
                    self._set_state(target, done[self.ext_rows])
                    return False
            self._ext_warm = True
            return True
        finally:
            self.timings["extension"] = self.timings.get("extension", 0.0) + time.perf_counter() - t0

    def detach_lm(self) -> None:
        """Stop extending, where the extension cannot follow its boundary or its map folds
        at a check point of a converged state whose elastomer is sound (the stepper): from
        here on the LM-only dofs keep the values of the last extension and carry nothing. The mechanics does not see them: the cavity volume
        ∫ J over an LM cluster is a null Lagrangian, integrated exactly, so it and its
        derivatives depend on the LM boundary only, and the LM-only rows are identity rows of
        the Jacobian. Their cells are left out of the fold check (:meth:`min_det_f`); the
        elastomer's cells stay in it."""
        self.detached_site = self.fold_site()  # where the failed extension squeezed the LM
        self.lm_detached = True
        self.detached_from = (self.lam_accepted, self.w_prev.x.array.copy())

    def _extend_to(self, done: np.ndarray, trial: np.ndarray, reuse: bool = False) -> bool:
        """One continuation try: boundary from ``done`` (a converged extension) to ``trial``.

        ``reuse``: the predictor takes the last assembled and factorised extension tangent
        instead of the one at ``done`` (a state near ``done``: the end of the last successful
        try or extension); it is only the start of Newton, which decides convergence."""
        rows = self.ext_rows
        owned = len(self._ext_full.array)
        self._set_state(done)
        if not reuse:  # (reuse is only offered after a try that left factors)
            self._ext_jacobian()
            self._ext_at_done = True
        delta = trial[:owned] - done[:owned]
        delta[rows] = 0.0
        self._ext_full.array[:] = delta
        self.K_ext.mult(self._ext_full, self._ext_tmp)
        coupling = self._ext_tmp.array[rows].copy()
        step = self._ext_solve(coupling)
        if step is None:
            return False
        interior = done[rows] - step
        self._set_state(trial, interior)
        tol = self.ext_tolerance = max(self.atol, self.EXT_RTOL * self._norm(coupling))
        r_vec = self._ext_residual()
        r = self._norm(r_vec)
        self._ext_predictor_folded = not np.isfinite(r)
        refactor = False  # the first correction reuses the predictor's factors (chord step)
        self._anderson_ext.reset()
        for k in range(self.EXT_MAX_IT):
            if not np.isfinite(r):
                return False
            if r <= tol:
                return True
            if refactor:
                self._ext_jacobian()
                self._ext_at_done = False
                self._anderson_ext.reset()
            step = self._ext_solve(r_vec)
            self.extension_iterations += 1
            if step is None:
                return False
            step = -self._anderson_ext.step(interior, -step)
            r_old, r_vec_old, alpha = r, r_vec, 1.0
            halvings = self.LINE_SEARCH_HALVINGS + 2
            for h in range(halvings + 1):
                self._set_state(trial, interior - alpha * step)
                r_vec = self._ext_residual()
                r = self._norm(r_vec)
                if np.isfinite(r) and r < r_old:
                    break
                if h < halvings:
                    alpha *= 0.5
            else:
                # No length of this correction lowers the residual. On a tangent assembled at
                # this iterate the Newton direction is one of descent for ‖r‖, so the try is
                # beyond Newton's reach: fail it, and the continuation halves the fraction
                # (iterating on, as before, let failing tries run all EXT_MAX_IT iterations
                # with residuals rising tenfold, 35 s each on the k = 1.7, θ = 60° sawtooth).
                # On older factors: stay, and take the correction again on a fresh tangent.
                if refactor:
                    return False
                self._set_state(trial, interior)
                r, r_vec, refactor = r_old, r_vec_old, True
                continue
            interior = interior - alpha * step
            refactor = alpha < 1.0 or not self.keep_factors(r, r_old, tol,
                                                             self.EXT_MAX_IT - k - 1)
        return False

    # ------------------------------------------------------------------------------ diagnostics
    def reaction(self) -> float:
        """x-force on the right grip of the reduced model (dimensionless, μR²)."""
        self._sync_pressures()
        force = assemble(self.comm, self.reaction_form)
        if self.capillarity is not None and self.capillarity.preload is not None:
            force -= self.capillarity.preload.dot(compat.petsc_vec(self.w_react))
        return force

    def _det_f_by_cell(self) -> tuple[np.ndarray, np.ndarray]:
        """The owned cells checked and the smallest det F of each over its check points (see
        ``detF_expr``)."""
        mesh = self.ms.mesh
        n = mesh.topology.index_map(3).size_local
        cells = np.arange(n, dtype=np.int32)
        if self.lm_detached:  # the LM cells carry a map no longer used (see detach_lm)
            if self._elastomer_cells is None:
                el = self.ms.cell_tags.find(T.ELASTOMER)
                self._elastomer_cells = el[el < n].astype(np.int32)
            cells = self._elastomer_cells
        vals = compat.eval_expression(self.detF_expr, mesh, cells)
        return cells, (np.min(vals.reshape(len(cells), -1), axis=1) if vals.size
                       else np.zeros(0))

    def min_det_f(self) -> float:
        """Smallest det F over the cells' check points (see ``detF_expr``): all phases, or
        the elastomer's cells alone once the LM interior is detached (:meth:`detach_lm`)."""
        _, per_cell = self._det_f_by_cell()
        return global_min(self.comm, float(np.min(per_cell)) if per_cell.size else np.inf)

    def fold_site(self) -> dict:
        """Where det F is smallest (collective): ``det_f``, the reference midpoint ``at`` of that
        cell (in R) and its ``phase`` ("elastomer" or "liquid metal"). Used to say where cells
        fold when a converged state has det F ≤ 0."""
        from dolfinx.mesh import compute_midpoints

        cells, per_cell = self._det_f_by_cell()
        k = int(np.argmin(per_cell)) if per_cell.size else -1
        c = int(cells[k]) if k >= 0 else -1  # a cell of the mesh (the checked ones may be a part)
        local = (float(per_cell[k]) if k >= 0 else np.inf, self.comm.rank, c)
        v, rank, c = min(self.comm.allgather(local))
        at, phase = None, None
        if self.comm.rank == rank and c >= 0:
            at = [float(x) for x in
                  compute_midpoints(self.ms.mesh, 3, np.array([c], dtype=np.int32))[0]]
            tags = self.ms.cell_tags
            hit = np.flatnonzero(tags.indices == c)
            tag = int(tags.values[hit[0]]) if len(hit) else T.ELASTOMER
            phase = "elastomer" if tag == T.ELASTOMER else "liquid metal"
        at, phase = self.comm.bcast((at, phase), root=rank)
        return {"det_f": float(v), "at": at, "phase": phase}

    def lm_state(self) -> list[dict]:
        """Per LM cluster: mean pressure, pressure spread (max − min over its dofs; 0 by
        construction in the cavity model) and volume change ∫(J − 1)/V, dimensionless."""
        out = []
        vals = self.w.x.array
        for c, (tag, p_form, vol_form, j_form) in enumerate(self._lm_forms):
            vol = assemble(self.comm, vol_form)
            if self.cavity:
                mean, spread = float(self.P[c]), 0.0
            else:
                dofs = self._lm_dofs[c]
                mean = assemble(self.comm, p_form) / vol
                lo = global_min(self.comm, float(vals[dofs].min()) if len(dofs) else np.inf)
                hi = global_max(self.comm, float(vals[dofs].max()) if len(dofs) else -np.inf)
                spread = hi - lo
            out.append({"tag": tag, "pressure": mean, "spread": spread,
                        "volume_change": assemble(self.comm, j_form) / vol - 1.0})
        return out

    @property
    def dofs(self) -> int:
        im = self.W.dofmap.index_map
        return im.size_global * self.W.dofmap.index_map_bs + len(self.P) * self.cavity

    def destroy(self):
        self.linear.destroy()
        if self.capillarity is not None:
            self.capillarity.destroy()
        for obj in (self.A, self.b, self.dw):
            obj.destroy()
        if self.cavity:
            self._ext_solver.destroy()
            for obj in (self.K_ext, self._K_ii, self._ext_is, self._ext_full, self._ext_tmp,
                        self._ext_vec, *self._B, *self._X):
                if obj is not None:
                    obj.destroy()
