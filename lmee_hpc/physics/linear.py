"""Linear solvers of the mechanics Newton step: MUMPS LDLᵀ, or Krylov with a block preconditioner.

The Newton system of the Taylor–Hood problem is the saddle point

    [ K   Bᵀ ] [du]   [r_u]
    [ B   C  ] [dp] = [r_p],     C = 0 in the incompressible elastomer,

with K the displacement stiffness (in the fluid-cavity model its rows of liquid-metal-only dofs
are identity rows, the mesh extension being solved afterwards with :func:`extension_solver`;
both solvers leave those rows out of the system they solve; the cluster pressures are
eliminated outside, see :mod:`.mechanics`).

``direct``: MUMPS LDLᵀ of the whole (symmetric) matrix (METIS ordering, null-pivot detection).
Robust on every scene; memory and time grow like n^{4/3}–n² in 3D, and yet on the measured
random cubes it is about five times faster per load step than the Krylov solver wherever it
fits in memory, so ``auto`` keeps it until it no longer fits (:func:`choose`).

``iterative``: FGMRES on the monolithic matrix, right-preconditioned by PETSc's Schur-complement
field split (upper factorisation)

    P⁻¹ = [ K̂⁻¹  0 ] [ I  −Bᵀ ] [ I   0  ]
          [ 0    I ] [ 0   I  ] [ 0  Ŝ⁻¹ ],

where K̂⁻¹ is one smoothed-aggregation AMG cycle (PETSc GAMG) on K with the six rigid-body modes as
its near-nullspace, and Ŝ = −(1/μ_phase) M_p, the pressure mass matrix scaled by the phase's
shear modulus (μ = 1 in the elastomer, ε in a soft-solid liquid metal), is the classical
spectrally equivalent approximation of the Schur complement −B K⁻¹ Bᵀ of incompressible
elasticity. Only the diagonal of M_p is inverted (Jacobi), which is spectrally equivalent for
P1 on shape-regular meshes. Ŝ is handed to PETSc as a pressure-block matrix of its own
(``SchurPreType.USER``), so the Jacobian serves as its own preconditioning matrix and is not
copied. The Krylov tolerance ``rtol`` is relative to ‖r‖; the outer
Newton iteration decides convergence on the nonlinear residual alone, so the two solvers give
the same accepted states to the Newton tolerance.

A failed Krylov solve (stagnation, breakdown) is reported as a failed linear solve; the load
stepper then cuts the step back like any other failed attempt.
"""

from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat

#: Peak memory of a direct (MUMPS) run per mechanics dof per rank, bytes: measured on random
#: cubes (φ = 0.35, h = 0.4 R, to λ = 1.2): 2238 MB at 182,543 dofs on 1 rank (12.3 kB/dof),
#: 4347 MB at 363,776 (11.9 kB), 2717 MB per rank at 363,776 on 2 ranks (14.9 kB); rounded up.
#: The whole process is counted (mesh, forms, extension, electrostatics), not only the factors.
#: A run to λ = 1.5 whose liquid metal was remeshed peaked at 28 kB per dof per rank (417,390
#: dofs, 2 ranks, 5.8 GB each): AUTO_MEMORY_FRACTION leaves room for that.
DIRECT_BYTES_PER_DOF = 16e3
#: The dofs of those measurements: beyond them the factors' fill is taken to grow like n^{4/3}
#: (nested dissection in 3-D), the bytes per dof like (n/DIRECT_MEASURED_DOFS)^{1/3}.
DIRECT_MEASURED_DOFS = 400_000
#: Share of the memory available to a rank that "auto" lets a direct solve plan on.
AUTO_MEMORY_FRACTION = 0.5


def direct_bytes_per_rank(n_dofs: int, ranks: int) -> float:
    """Planned peak bytes per rank of a direct (MUMPS) mechanics run of ``n_dofs`` dofs."""
    growth = max(1.0, n_dofs / DIRECT_MEASURED_DOFS) ** (1.0 / 3.0)
    return DIRECT_BYTES_PER_DOF * growth * n_dofs / ranks


def available_bytes_per_rank(comm) -> float:
    """Memory available to each rank: the node's available memory (``MemAvailable`` of
    /proc/meminfo) over the ranks on that node, the least over all nodes (so every rank decides
    alike); infinite where /proc/meminfo is not there."""
    try:
        with open("/proc/meminfo") as fh:
            kb = next(int(ln.split()[1]) for ln in fh if ln.startswith("MemAvailable:"))
        mine = kb * 1024.0
    except (OSError, StopIteration, ValueError):
        mine = float("inf")
    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    per_rank = mine / node.size
    node.Free()
    return comm.allreduce(per_rank, op=MPI.MIN)


def choose(kind: str, n_dofs: int, ranks: int = 1, available: float = float("inf")) -> str:
    """Resolve ``solver.mechanics`` ("auto" | "direct" | "iterative") for a problem size.

    "auto" is MUMPS while its planned memory per rank (:func:`direct_bytes_per_rank`) fits
    ``AUTO_MEMORY_FRACTION`` of the ``available`` bytes per rank, the Krylov solver beyond: on
    the measured random cubes MUMPS is about five times faster per load step wherever it fits
    (182,543 dofs, 1 rank: 19 s against 102 s)."""
    if kind == "auto":
        fits = direct_bytes_per_rank(n_dofs, ranks) <= AUTO_MEMORY_FRACTION * available
        return "direct" if fits else "iterative"
    if kind not in ("direct", "iterative"):
        raise ValueError(f"solver.mechanics must be auto, direct or iterative, got {kind!r}")
    return kind


def _solve_kept(ksp, keep, b, x, guess: bool = False) -> int:
    """Solve with ``ksp`` on the rows ``keep`` of b and x (all rows if None), x = 0 on the
    others; ``guess``: start a Krylov solve from x as it is (its other rows must be 0 already).
    Returns PETSc's converged reason."""
    ksp.setInitialGuessNonzero(guess)
    if keep is None:
        ksp.solve(b, x)
        return ksp.getConvergedReason()
    if not guess:
        x.set(0.0)
    b_k, x_k = b.getSubVector(keep), x.getSubVector(keep)
    ksp.solve(b_k, x_k)
    b.restoreSubVector(keep, b_k)
    x.restoreSubVector(keep, x_k)
    return ksp.getConvergedReason()


class DirectSolver:
    """MUMPS LDLᵀ of the assembled Jacobian (``preonly`` + ``cholesky``, MUMPS's symmetric
    indefinite mode): the Jacobian of the mixed potential is symmetric, so this factorises half
    the matrix, and the inertia of the factors (:meth:`inertia`) tells the stability of an
    equilibrium.

    ``keep``: optional index set of the rows (and columns) to factorise; the others must be
    decoupled identity rows with a zero right-hand side (the fluid-cavity model's LM-only
    rows), whose solution is 0. Leaving them out of the factorisation saves their share of the
    fill: the stored pattern still couples them through entries that are zero only in value.
    """

    kind = "direct"

    def __init__(self, comm, prefix: str, keep=None):
        self.keep = keep
        self._A = None
        ksp = PETSc.KSP().create(comm)
        ksp.setOptionsPrefix(prefix)
        opts = PETSc.Options()
        opts[f"{prefix}ksp_type"] = "preonly"
        opts[f"{prefix}pc_type"] = "cholesky"
        opts[f"{prefix}pc_factor_mat_solver_type"] = "mumps"
        opts[f"{prefix}mat_mumps_icntl_14"] = 200   # workspace headroom for pivoting
        opts[f"{prefix}mat_mumps_icntl_24"] = 1     # detect null pivots instead of dying
        opts[f"{prefix}mat_mumps_icntl_7"] = 5      # METIS ordering (fastest here)
        ksp.setFromOptions()
        self.ksp = ksp
        self.options = {"mechanics": "direct", "ksp_type": "preonly", "pc_type": "cholesky",
                        "factor": "mumps (symmetric indefinite LDLᵀ)"}
        self.iterations = 0

    def set_operator(self, A) -> None:
        if self.keep is not None:
            self._A = A.createSubMatrix(self.keep, self.keep, submat=self._A)
            A = self._A
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        self.ksp.setOperators(A)

    def inertia(self) -> tuple[int, int, int]:
        """(negative, zero, positive) pivots of the current factorisation (after setUp)."""
        neg, zero, pos = self.ksp.getPC().getFactorMatrix().getInertia()
        return int(neg), int(zero), int(pos)

    def solve(self, b, x, guess: bool = False) -> int:
        """x = A⁻¹ b (0 on the rows left out); returns PETSc's converged reason. ``guess`` is
        for the Krylov solver's interface (a direct solve needs no starting point)."""
        return _solve_kept(self.ksp, self.keep, b, x)

    def null_pivots(self) -> int | None:
        """Pivots MUMPS found null in the current factorisation (INFOG(28), with ICNTL(24) =
        1): the directions in which the Jacobian is numerically singular, and in which its
        corrections are therefore zero. None if there is no factorisation."""
        try:
            return int(self.ksp.getPC().getFactorMatrix().getMumpsInfog(28))
        except PETSc.Error:
            return None

    def destroy(self) -> None:
        self.ksp.destroy()
        for obj in (self._A, self.keep):
            if obj is not None:
                obj.destroy()


class KrylovSolver:
    """A plain PETSc Krylov solve with the given options (same interface as DirectSolver)."""

    kind = "iterative"

    def __init__(self, comm, prefix: str, settings: dict):
        ksp = PETSc.KSP().create(comm)
        ksp.setOptionsPrefix(prefix)
        opts = PETSc.Options()
        for key, value in settings.items():
            opts[f"{prefix}{key}"] = value
        ksp.setFromOptions()
        self.ksp = ksp

    def set_operator(self, A) -> None:
        self.ksp.setOperators(A)

    def solve(self, b, x) -> int:
        self.ksp.solve(b, x)
        return self.ksp.getConvergedReason()

    def destroy(self) -> None:
        self.ksp.destroy()


def extension_solver(comm, prefix: str, kind: str):
    """Solver of the LM mesh-extension block (the Hessian of the extension energy: symmetric,
    positive definite near the reference state): MUMPS LDLᵀ with the direct mechanics, CG + GAMG
    with the iterative one."""
    if kind == "direct":
        return DirectSolver(comm, prefix)
    return KrylovSolver(comm, prefix, {"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": 1e-10,
                                       "ksp_atol": 1e-30, "ksp_max_it": 500})


class BlockKrylov:
    """FGMRES + Schur field split (GAMG on displacements, scaled pressure mass on pressures).

    Args:
        W: the mixed space (displacement = sub 0, pressures = subs 1…).
        pressure_forms: list of (sub index, measure, 1/μ_phase) — one per pressure field.
        rtol: Krylov relative tolerance.
        keep: owned local rows to solve for (sorted); the others must be decoupled identity
            rows with a zero right-hand side (the fluid-cavity model's LM-only nodes), whose
            solution is 0. The Krylov solve then runs on the kept submatrix. Measured on a
            random cube (L = 6 R, φ = 0.35, seed 0, h = 0.5 R; 214,409 dofs of which 99,537
            LM-only rows), first two Newton corrections, one rank: 124 s against 149 s with
            the identity rows in (FGMRES 434 against 337 iterations, each 40 % cheaper).
    """

    kind = "iterative"

    def __init__(self, W, bcs, pressure_forms, comm, prefix: str, rtol: float = 1e-8,
                 max_it: int = 400, keep: np.ndarray | None = None):
        self.comm = comm
        im = W.dofmap.index_map
        bs = W.dofmap.index_map_bs
        owned = im.size_local * bs
        # ``keep``: the owned rows solved for (sorted, local); the others are decoupled identity
        # rows with zero right-hand side, left out as in DirectSolver. Rows are numbered in the
        # kept submatrix, whose owned block on each rank is this rank's kept rows in order.
        keep = np.arange(owned, dtype=np.int64) if keep is None else np.asarray(keep, np.int64)
        self.keep = None
        if len(keep) < owned or comm.allreduce(len(keep) < owned, op=MPI.LOR):
            start = im.local_range[0] * bs
            self.keep = PETSc.IS().createGeneral((keep + start).astype(PETSc.IntType), comm=comm)
        offset = comm.scan(len(keep)) - len(keep)
        position = np.full(owned, -1, dtype=np.int64)
        position[keep] = np.arange(len(keep))
        self._A = None
        V, to_W = W.sub(0).collapse()
        to_W = np.asarray(to_W, dtype=np.int64)
        sel = np.flatnonzero(to_W < owned)
        sel = sel[position[to_W[sel]] >= 0]
        sel = sel[np.argsort(to_W[sel])]
        u_rows = position[to_W[sel]]
        p_rows = []
        for i, _, _ in pressure_forms:
            _, to_Q = W.sub(i).collapse()
            to_Q = np.asarray(to_Q, dtype=np.int64)
            p_rows.append(to_Q[to_Q < owned])
        p_full = np.sort(np.concatenate(p_rows))  # pressure rows are always kept
        p_rows = position[p_full]
        self.is_u = PETSc.IS().createGeneral((u_rows + offset).astype(PETSc.IntType), comm=comm)
        # Nodal aggregation: GAMG groups the three components of a node when the index set
        # says so (measured: same iterations, half the time of a Newton correction).
        blocked = len(u_rows) % 3 == 0
        if blocked:
            blocked = bool(np.all(np.diff(u_rows.reshape(-1, 3), axis=1) == 1)
                           and np.all(sel.reshape(-1, 3) % 3 == np.arange(3))
                           and np.all(sel.reshape(-1, 3) // 3 == (sel[::3] // 3)[:, None]))
        if comm.allreduce(blocked, op=MPI.LAND):
            self.is_u.setBlockSize(3)
        self.is_p = PETSc.IS().createGeneral((p_rows + offset).astype(PETSc.IntType), comm=comm)
        self.nullspace = _rigid_body_modes(V, sel, comm)
        self.is_u.compose("nearnullspace", self.nullspace)

        # Schur preconditioner: −(1/μ) M_p per phase on the pressure rows only, a matrix of the
        # pressure block's size (the Jacobian itself is the preconditioning matrix of the
        # displacement block, so no copy of it is kept). Pressure rows the Jacobian holds as
        # identity rows (BCs, pressure dofs no phase touches) get its diagonal added.
        trial, test = ufl.TrialFunction(W), ufl.TestFunction(W)
        ps, qs = ufl.split(trial), ufl.split(test)
        m = sum(-scale * ps[i] * qs[i] * dx for i, dx, scale in pressure_forms)
        # a zero term over the whole mesh allocates the diagonal of every pressure row
        # (the same measure over every cell: a form takes one set of subdomain data)
        zero = fem.Constant(W.mesh, compat.ScalarType(0.0))
        everywhere = pressure_forms[0][1].reconstruct(subdomain_id="everywhere")
        m = m + sum(zero * ps[i] * qs[i] * everywhere for i, _, _ in pressure_forms)
        mform = fem.form(m)
        M = fem.petsc.assemble_matrix(mform, bcs, diagonal=0.0)
        M.assemble()
        self._is_p_full = PETSc.IS().createGeneral(
            (p_full + im.local_range[0] * bs).astype(PETSc.IntType), comm=comm)
        self.M = M.createSubMatrix(self._is_p_full, self._is_p_full)
        M.destroy()
        self.Sp = self.M.duplicate(copy=True)

        ksp = PETSc.KSP().create(comm)
        ksp.setOptionsPrefix(prefix)
        opts = PETSc.Options()
        settings = {
            "ksp_type": "fgmres", "ksp_gmres_restart": 60, "ksp_rtol": rtol, "ksp_atol": 1e-30,
            "ksp_max_it": max_it, "ksp_norm_type": "unpreconditioned",
            "pc_type": "fieldsplit", "pc_fieldsplit_type": "schur",
            "pc_fieldsplit_schur_fact_type": "upper",
            "fieldsplit_u_ksp_type": "preonly", "fieldsplit_u_pc_type": "gamg",
            # threshold 0 (keep every graph edge): measured on the 214 k-dof random cube, one
            # Newton correction 32.2 s against 43.5 s at 0.02 (178 against 202 FGMRES
            # iterations); on a 44 k-dof sample the two are within 8 %
            "fieldsplit_u_pc_gamg_threshold": 0.0, "fieldsplit_u_mg_levels_ksp_type": "chebyshev",
            "fieldsplit_u_mg_levels_pc_type": "jacobi", "fieldsplit_u_mg_levels_ksp_max_it": 3,
            "fieldsplit_p_ksp_type": "preonly", "fieldsplit_p_pc_type": "jacobi",
        }
        for key, value in settings.items():
            opts[f"{prefix}{key}"] = value
        ksp.setFromOptions()
        ksp.getPC().setFieldSplitIS(("u", self.is_u), ("p", self.is_p))
        self.ksp = ksp
        self.options = {"mechanics": "iterative", "ksp_type": "fgmres",
                        "pc_type": "fieldsplit(schur upper): gamg | jacobi(-M_p/mu)",
                        "ksp_rtol": rtol, "ksp_max_it": max_it}
        self.iterations = 0

    def set_operator(self, A) -> None:
        if self.keep is not None:
            self._A = A.createSubMatrix(self.keep, self.keep, submat=self._A)
            A = self._A
        diag = A.getDiagonal()
        d_p = diag.getSubVector(self.is_p)
        self.M.copy(self.Sp, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        self.Sp.setDiagonal(d_p, addv=PETSc.InsertMode.ADD_VALUES)
        diag.restoreSubVector(self.is_p, d_p)
        diag.destroy()
        self.ksp.setOperators(A, A)
        self.ksp.getPC().setFieldSplitSchurPreType(PETSc.PC.SchurPreType.USER, self.Sp)

    def solve(self, b, x, guess: bool = False) -> int:
        """x ≈ A⁻¹ b to ``rtol`` (0 on the rows left out), from x if ``guess``; returns PETSc's
        converged reason."""
        guess = guess and bool(np.isfinite(x.norm()))  # not from a failed solve's debris
        return _solve_kept(self.ksp, self.keep, b, x, guess)

    def destroy(self) -> None:
        for obj in (self.ksp, self.M, self.Sp, self.is_u, self.is_p, self.nullspace, self._A,
                    self.keep, self._is_p_full):
            if obj is not None:
                obj.destroy()


def _rigid_body_modes(V, sel, comm):
    """Orthonormal translations and rotations of the (collapsed, blocked) displacement space,
    restricted to the owned unrolled dofs ``sel`` in the order of the displacement index set."""
    x = V.tabulate_dof_coordinates()
    bs = V.dofmap.index_map_bs
    node, comp = sel // bs, sel % bs
    xs = x[node]
    n = len(sel)
    modes = np.zeros((6, n))
    for c in range(3):
        modes[c, comp == c] = 1.0
    # rotations about z, x, y: (−y, x, 0), (0, −z, y), (z, 0, −x)
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        on_a, on_b = comp == a, comp == b
        modes[3 + k, on_a] = -xs[on_a, b]
        modes[3 + k, on_b] = xs[on_b, a]
    vecs = []
    for row in modes:
        v = PETSc.Vec().createMPI((n, PETSc.DECIDE), comm=comm)
        v.array[:] = row
        for w in vecs:
            v.axpy(-v.dot(w), w)
        v.normalize()
        vecs.append(v)
    return PETSc.NullSpace().create(vectors=vecs, comm=comm)
