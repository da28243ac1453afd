"""Peer benchmark: the same mechanics on the same mesh with lmee_hpc and with FElupe.

    pip install -e .[bench]                                # FElupe into the venv
    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/peer_felupe.py [--case block|inclusion|all]
        [--repeat N] [--steps N] [--lambda-max L] [--h H]

Two scenes, one rank, deterministic meshes (a structured block; gmsh with fixed options):

* ``block``: a homogeneous incompressible neo-Hookean block in uniaxial stretch (quarter model,
  mirror planes y = 0 and z = 0). Exact nominal stress μ(λ − λ⁻²) (check C2).
* ``inclusion``: one liquid droplet (radius R) in the middle of a cube of side 6.4 R (φ = 1.6 %,
  quarter model, the scene of check C3; gmsh, h = 0.2 R at the droplet, 0.6 R far from it).
  The liquid is a very soft incompressible solid of shear modulus ε·μ in both codes (lmee_hpc
  ``material.lm_model: soft_solid``); lmee_hpc's own ``fluid_cavity`` model on the same mesh is
  reported beside it.

The discrete problem is identical in both codes: Taylor–Hood P2 displacement / P1 pressure,
exactly incompressible (u–p Lagrangian ∫W(F) − p(J − 1)), the pressure split per phase (each phase
has its own P1 pressure, so it may jump across the interface), the same quadrature rule (basix's
degree-4 rule for tetrahedra, handed to FElupe as a ``felupe.quadrature.Scheme``), the same
Dirichlet conditions (u_x = 0 at x = 0, u_x = (λ − 1)L at x = L, u·n = 0 on the mirror planes), the
same load steps, Newton from the last state. The FElupe model is FElupe's own mixed-field machinery
(``RegionQuadraticTetra``, ``FieldContainer``, ``SolidBody``, ``Step``) with FElupe's
``NeoHooke(mu)`` (isochoric part only) wrapped in a two-field incompressible material defined here:
FElupe's ``NearlyIncompressible``/``ThreeFieldVariation`` need a finite bulk modulus, which would
change the answer by O(μ/K). The mesh goes from DOLFINx to FElupe as vertex coordinates and cells;
FElupe adds the edge midpoints (its ``tetra10``), which are exactly DOLFINx's P2 nodes on an affine
mesh. The pressure of each phase lives on that phase's own copy of its vertices.

FElupe cannot express the fluid-cavity model: it has no hydrostatic-fluid (volume-controlled
cavity) element and no global unknown tied to a volume constraint; its ``SolidBodyPressure`` is a
prescribed follower pressure, and it has boundary regions for quads and hexahedra only, so not even
that can be put on the interface of a tetrahedral mesh. The soft solid is what FElupe can do.

Timed per code (best of ``--repeat`` runs, alternating lmee/FElupe): from the mesh arrays in memory
to the last converged step — set-up (forms, function spaces / regions, fields, solver) plus
the Newton solves. Meshing and the export are outside both timings and printed separately.
Newton tolerances: lmee_hpc ‖r‖ ≤ max(1e-9·‖r₀‖, 1e-11) (dimensionless residual);
FElupe ‖r_free‖/‖r_fixed‖ < 1e-9 and ‖δx‖ < 1e-9 (its own criterion, default √eps). Both
converge quadratically, so the tighter of the two costs at most one more iteration.
Linear solver: lmee_hpc MUMPS LU (reusing the factorisation while Newton contracts fast);
FElupe ``scipy.sparse.linalg.spsolve`` (SuperLU), its default.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("FELUPE_VERBOSE", "false")

import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402

QUADRATURE_DEGREE = 4
RTOL, ATOL = 1e-9, 1e-11          # lmee_hpc Newton (its defaults)
FELUPE_TOL = 1e-9                 # FElupe Newton (‖r_free‖/‖r_fixed‖ and ‖δx‖)


# ------------------------------------------------------------------------------------ scenes
def block_scene(comm, n=(16, 6, 6), size=(4.0, 1.5, 1.5)):
    """Quarter of a 4 × 3 × 3 block, structured tets (no gmsh), mirror planes y = 0, z = 0."""
    from dolfinx import mesh as dmesh

    from lmee_hpc.mesh import MeshedScene
    from lmee_hpc.mesh import tags as T

    lo, hi = np.zeros(3), np.array(size)
    m = dmesh.create_box(comm, [lo, hi], list(n), dmesh.CellType.tetrahedron)
    tdim = m.topology.dim
    ncell = m.topology.index_map(tdim).size_local + m.topology.index_map(tdim).num_ghosts
    ct = dmesh.meshtags(m, tdim, np.arange(ncell, dtype=np.int32),
                        np.full(ncell, T.ELASTOMER, dtype=np.int32))
    m.topology.create_connectivity(tdim - 1, tdim)
    where = [(T.LEFT_EL, lambda x: np.isclose(x[0], lo[0])),
             (T.RIGHT_EL, lambda x: np.isclose(x[0], hi[0])),
             (T.SYM_Y, lambda x: np.isclose(x[1], 0.0)),
             (T.SYM_Z, lambda x: np.isclose(x[2], 0.0))]
    idx, val = [], []
    for tag, f in where:
        found = dmesh.locate_entities_boundary(m, tdim - 1, f)
        idx.append(found)
        val.append(np.full(len(found), tag, dtype=np.int32))
    idx, val = np.concatenate(idx), np.concatenate(val)
    idx, first = np.unique(idx, return_index=True)  # an edge facet keeps its first tag
    ft = dmesh.meshtags(m, tdim - 1, idx.astype(np.int32), val[first])
    return MeshedScene(mesh=m, cell_tags=ct, facet_tags=ft, mirror=("y", "z"), lm_clusters=(),
                       box_lo=lo, box_hi=hi, volumes={"box": float(np.prod(size))})


def inclusion_scene(comm, h: float, h_far: float):
    """One droplet (R = 1) centred in a cube of side 6.4, quarter model (the scene of check C3)."""
    from lmee_hpc.geometry.scene import Scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.spec.scene import MeshOptions

    half = 3.2
    scene = Scene(family="custom", centres=np.array([[half, 0.0, 0.0]]), radii=np.ones(1),
                  box_lo=np.array([0.0, -half, -half]), box_hi=np.array([2 * half, half, half]),
                  mirror=("y", "z"))
    return build_mesh(scene, MeshOptions(h=h, h_far=h_far), comm)


def export_mesh(ms):
    """Vertex coordinates, tetrahedra (positively oriented) and an LM-cell mask (one rank)."""
    from lmee_hpc import compat
    from lmee_hpc.mesh import tags as T

    mesh = ms.mesh
    V1 = compat.function_space(mesh, compat.element(mesh, "Lagrange", 1))
    cells = compat.dofmap_array(V1.dofmap).astype(np.int64).copy()
    points = V1.tabulate_dof_coordinates()[:, :3].copy()
    a, b, c, d = (points[cells[:, i]] for i in range(4))
    neg = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) < 0
    cells[neg, 1], cells[neg, 2] = cells[neg, 2], cells[neg, 1].copy()
    lm = np.zeros(len(cells), dtype=bool)
    for tag in ms.lm_clusters:
        lm[ms.cell_tags.find(tag)] = True
    assert not lm[ms.cell_tags.find(T.ELASTOMER)].any()
    return points, cells, lm


# ---------------------------------------------------------------------------------- lmee_hpc
def solve_lmee(ms, model: str, eps: float, lams) -> dict:
    """Mechanics + load stepping of lmee_hpc on a meshed scene; returns figures and timings."""
    import ufl
    from dolfinx import fem

    from lmee_hpc.physics.dofs import assemble
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    mech = Mechanics(ms, lm_model=model, lm_ratio=eps, quadrature_degree=QUADRATURE_DEGREE,
                     rtol=RTOL, atol=ATOL, timings=timings)
    t_setup = time.perf_counter() - t0
    history, its, facts = [1.0], [], 0
    for lam in lams:
        st = advance(mech, history[-1], lam, history, min_increment=1e-4, max_cutbacks=8)
        its.append(st.newton_iterations)
        facts += mech.factorisations
    t_total = time.perf_counter() - t0
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))
    out = {"setup": t_setup, "total": t_total, "its": its, "factorisations": facts,
           "linear": timings.get("factorisation", 0.0) + timings.get("solve", 0.0),
           "stress": mech.reaction() / area, "dofs": mech.dofs}
    if ms.lm_clusters:
        dx = ufl.Measure("dx", domain=ms.mesh, subdomain_data=ms.cell_tags)
        tag = ms.lm_clusters[0]
        vol = assemble(ms.mesh.comm, fem.form(fem.Constant(ms.mesh, 1.0) * dx(tag)))
        out["lm_strain"] = assemble(ms.mesh.comm, fem.form(mech.u[0].dx(0) * dx(tag))) / vol
        out["lm_dvol"] = mech.lm_state()[0]["volume_change"]
    mech.destroy()
    return out


# ------------------------------------------------------------------------------------ FElupe
def incompressible_material(fe, mu: float):
    """FElupe material for the exactly incompressible u–p Lagrangian ∫ Ŵ(F) + p (J − 1) dV.

    Ŵ is FElupe's isochoric ``NeoHooke(mu)`` (μ/2 (J^(−2/3) tr C − 3)); FElupe's sign of p is the
    opposite of lmee_hpc's (P = ∂Ŵ/∂F + p J F⁻ᵀ). Gradient and Hessian as in FElupe's
    ``NearlyIncompressible`` without the dilatation field.
    """
    from felupe.math import cdya_il, det, dya, inv, transpose

    class IncompressibleUP(fe.ConstitutiveMaterial):
        def __init__(self, material):
            self.material = material
            self.parallel = False
            self.x = [material.x[0], np.zeros(1), material.x[-1]]

        def _gradient(self, x):
            F, p, statevars = x[0], x[1], x[-1]
            J = det(F)
            P, statevars_new = self.material.gradient([F, statevars])
            P = P + p * J * transpose(inv(F, determinant=J))
            return [P, J - 1.0, statevars_new]

        def _hessian(self, x):
            F, p, statevars = x[0], x[1], x[-1]
            J = det(F)
            iFT = transpose(inv(F, determinant=J))
            A = self.material.hessian([F, statevars])[0]
            A = A + p * J * (dya(iFT, iFT) - cdya_il(iFT, iFT))
            return [A, J * iFT, np.zeros_like(p)]

    return IncompressibleUP(fe.NeoHooke(mu=mu))


class TimedSolver:
    """``scipy.sparse.linalg.spsolve`` (FElupe's default) with its wall time accumulated."""

    def __init__(self):
        from scipy.sparse.linalg import spsolve
        self._solve, self.seconds, self.calls = spsolve, 0.0, 0

    def __call__(self, A, b):
        t0 = time.perf_counter()
        x = self._solve(A, b)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return x


class MumpsSolver(TimedSolver):
    """FElupe's linear solves through PETSc's MUMPS LU with lmee_hpc's options (METIS ordering,
    one factorisation per Newton iteration, as FElupe's Newton asks): the same LU in both codes."""

    def __init__(self):
        super().__init__()
        from petsc4py import PETSc

        self.PETSc = PETSc
        opts = PETSc.Options()
        for key, val in (("ksp_type", "preonly"), ("pc_type", "lu"),
                         ("pc_factor_mat_solver_type", "mumps"), ("mat_mumps_icntl_14", 200),
                         ("mat_mumps_icntl_24", 1), ("mat_mumps_icntl_7", 5)):
            opts[f"peer_felupe_{key}"] = val

        def solve(A, b):
            A = A.tocsr()
            it = PETSc.IntType
            M = PETSc.Mat().createAIJ(size=A.shape, comm=PETSc.COMM_SELF,
                                      csr=(A.indptr.astype(it), A.indices.astype(it), A.data))
            ksp = PETSc.KSP().create(PETSc.COMM_SELF)
            ksp.setOptionsPrefix("peer_felupe_")
            ksp.setOperators(M)
            ksp.setFromOptions()
            x, rhs = M.createVecs()
            rhs.array[:] = np.asarray(b).ravel()
            ksp.solve(rhs, x)
            if ksp.getConvergedReason() <= 0:
                raise RuntimeError(f"MUMPS failed (reason {ksp.getConvergedReason()})")
            out = x.array.copy()
            for obj in (ksp, M, x, rhs):
                obj.destroy()
            return out

        self._solve = solve


def solve_felupe(points, cells, lm, eps: float, lams, box_lo, box_hi,
                 linear: str = "superlu") -> dict:
    """The same problem with FElupe (see the module docstring); ``linear``: "superlu" (FElupe's
    default, ``scipy.sparse.linalg.spsolve``) or "mumps"."""
    import basix
    import felupe as fe

    qp, qw = basix.make_quadrature(basix.CellType.tetrahedron, QUADRATURE_DEGREE)
    t0 = time.perf_counter()
    quad = fe.quadrature.Scheme(np.asarray(qp), np.asarray(qw))
    mesh10 = fe.Mesh(points, cells, "tetra").add_midpoints_edges()
    p10, c10 = mesh10.points, mesh10.cells
    phases = [(~lm, 1.0), (lm, eps)]
    phases = [(mask, mu) for mask, mu in phases if mask.any()]
    # one P1 pressure per phase: each phase gets its own copy of its vertices
    p_points, p_cells, offset = [], [], 0
    for mask, _ in phases:
        verts = np.unique(cells[mask])
        remap = np.full(len(points), -1, dtype=np.int64)
        remap[verts] = offset + np.arange(len(verts))
        p_cells.append(remap[cells[mask]])
        p_points.append(points[verts])
        offset += len(verts)
    pp = np.vstack(p_points)
    x0 = fe.FieldContainer([
        fe.Field(fe.RegionQuadraticTetra(fe.Mesh(p10, c10, "tetra10"), quadrature=quad,
                                         grad=False), dim=3),
        fe.Field(fe.RegionTetra(fe.Mesh(pp, np.vstack(p_cells), "tetra"), quadrature=quad,
                                grad=False))])
    solids, fields = [], []
    for (mask, mu), pc in zip(phases, p_cells):
        ru = fe.RegionQuadraticTetra(fe.Mesh(p10, c10[mask], "tetra10"), quadrature=quad)
        rp = fe.RegionTetra(fe.Mesh(pp, pc, "tetra"), quadrature=quad, grad=False)
        field = fe.FieldContainer([fe.Field(ru, dim=3), fe.Field(rp)])
        fields.append(field)
        solids.append(fe.SolidBody(incompressible_material(fe, mu), field))
    u = x0[0]
    length = float(box_hi[0] - box_lo[0])
    right = fe.Boundary(u, fx=box_hi[0], skip=(0, 1, 1))
    boundaries = {"left": fe.Boundary(u, fx=box_lo[0], skip=(0, 1, 1)), "right": right,
                  "sym_y": fe.Boundary(u, fy=0.0, skip=(1, 0, 1)),
                  "sym_z": fe.Boundary(u, fz=0.0, skip=(1, 1, 0))}
    solver = TimedSolver() if linear == "superlu" else MumpsSolver()
    step = fe.Step(items=solids, ramp={right: (np.asarray(lams) - 1.0) * length},
                   boundaries=boundaries)
    t_setup = time.perf_counter() - t0
    its, res = [], None
    for res in step.generate(x0=x0, tol=FELUPE_TOL, solver=solver, verbose=0):
        its.append(res.iterations)
    t_total = time.perf_counter() - t0
    if len(its) < len(lams) or res is None or not res.success:
        raise RuntimeError(f"FElupe Newton failed after {len(its)} of {len(lams)} steps")
    # reaction: the residual's x-components on the right grip (internal force = reaction)
    r_u = np.asarray(res.fun).ravel()[: u.values.size].reshape(-1, 3)
    on_right = np.isclose(p10[:, 0], box_hi[0])
    area = float(np.prod((box_hi - box_lo)[1:]))
    out = {"setup": t_setup, "total": t_total, "its": its, "factorisations": solver.calls,
           "linear": solver.seconds, "stress": float(r_u[on_right, 0].sum()) / area,
           "dofs": int(sum(f.values.size for f in x0.fields))}
    if lm.any():
        field = fields[-1]
        field.link(x0)
        F = field.extract()[0]
        dV = field.region.dV
        vol = dV.sum()
        out["lm_strain"] = float(((F[0, 0] - 1.0) * dV).sum() / vol)
        out["lm_dvol"] = float(((np.linalg.det(F.transpose(2, 3, 0, 1)) - 1.0) * dV).sum() / vol)
    return out


# ------------------------------------------------------------------------------------ report
def best(runs: list[dict]) -> dict:
    return min(runs, key=lambda r: r["total"])


def table(header, rows) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    fmt = lambda row: "  ".join(str(c).ljust(w) if i == 0 else str(c).rjust(w)  # noqa: E731
                                for i, (c, w) in enumerate(zip(row, widths)))
    return "\n".join(ln.rstrip() for ln in [fmt(header), fmt(["-" * w for w in widths]),
                                              *map(fmt, rows)])


def case_rows(name, exact, cols: list[tuple[str, dict]]) -> tuple[str, list[str]]:
    """Table of one scene: ``cols[0]`` is lmee_hpc (the reference of the ratios); columns whose
    label starts with "FElupe" get a ratio column."""
    lmee = cols[0][1]
    peers = [(label, r) for label, r in cols if label.startswith("FElupe")]
    header = [name, *[c for c, _ in cols], *[f"{c} / lmee" for c, _ in peers]]
    n_its = lambda r: sum(r["its"])  # noqa: E731
    per_it = lambda r: r["total"] / max(n_its(r), 1)  # noqa: E731

    def row(label, f, fmt, ratio=False):
        return [label, *[fmt(f(r)) for _, r in cols],
                *[f"{f(r) / f(lmee):.2f}" if ratio else "" for _, r in peers]]

    rows = [row("dofs", lambda r: r["dofs"], "{:,}".format),
            row("Newton its / step", lambda r: " ".join(map(str, r["its"])), str),
            row("Newton its (total)", n_its, str, ratio=True),
            row("LU factorisations", lambda r: r["factorisations"], str),
            row("t set-up [s]", lambda r: r["setup"], "{:.2f}".format, ratio=True),
            row("t linear solves [s]", lambda r: r["linear"], "{:.2f}".format, ratio=True),
            row("t total [s]", lambda r: r["total"], "{:.2f}".format, ratio=True),
            row("t per Newton it [s]", per_it, "{:.3f}".format, ratio=True),
            row("P_xx/μ at λ_max", lambda r: r["stress"], "{:.9f}".format)]
    rel = lambda a, b: abs(a - b) / abs(b)  # noqa: E731
    notes = [f"|ΔP_xx|/P_xx {label} vs lmee_hpc: {rel(r['stress'], lmee['stress']):.2e}"
             for label, r in peers]
    if exact is not None:
        rows.append(["exact μ(λ − λ⁻²)", f"{exact:.9f}", *[""] * (len(header) - 2)])
        notes.append("error vs exact: " + ", ".join(f"{label} {rel(r['stress'], exact):.2e}"
                                                    for label, r in cols))
    if "lm_strain" in lmee:
        rows.append(row("⟨∂u_x/∂X⟩ in LM", lambda r: r["lm_strain"], "{:.7f}".format))
        rows.append(row("LM volume change", lambda r: r["lm_dvol"], "{:.1e}".format))
        notes += [f"|Δ⟨∂u_x/∂X⟩|/⟨∂u_x/∂X⟩ {label} vs lmee_hpc: "
                  f"{rel(r['lm_strain'], lmee['lm_strain']):.2e}" for label, r in peers]
        for label, r in cols:
            if "cavity" in label:
                notes.append(f"lmee_hpc soft solid vs fluid cavity: P_xx "
                             f"{rel(lmee['stress'], r['stress']):.2e}, ⟨∂u_x/∂X⟩ "
                             f"{rel(lmee['lm_strain'], r['lm_strain']):.2e}")
    return table(header, rows), notes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=("block", "inclusion", "all"), default="all")
    ap.add_argument("--repeat", type=int, default=2, help="runs per code, alternating (best kept)")
    ap.add_argument("--steps", type=int, default=5, help="load steps (default 5)")
    ap.add_argument("--lambda-max", type=float, default=1.5, help="final stretch (default 1.5)")
    ap.add_argument("--h", type=float, default=0.2, help="inclusion mesh size at the LM, in R")
    ap.add_argument("--h-far", type=float, default=0.6, help="inclusion mesh size far from it")
    ap.add_argument("--eps", type=float, default=1e-4, help="LM shear modulus / μ (soft solid)")
    ap.add_argument("--felupe-solver", nargs="+", choices=("superlu", "mumps"),
                    default=["superlu", "mumps"], help="FElupe's linear solver(s) (default both)")
    ap.add_argument("--superlu-repeat", type=int, default=1,
                    help="runs of FElupe with SuperLU (slow; default 1)")
    args = ap.parse_args(argv)
    comm = MPI.COMM_SELF
    if MPI.COMM_WORLD.size > 1:
        print("peer_felupe.py runs on one rank (FElupe is serial)", file=sys.stderr)
        return 2
    import dolfinx
    import felupe
    import scipy
    lams = [1.0 + (args.lambda_max - 1.0) * i / args.steps for i in range(1, args.steps + 1)]
    print(f"peer: lmee_hpc vs FElupe {felupe.__version__}, λ 1 → {args.lambda_max:g} in "
          f"{args.steps} steps, best of {args.repeat}; DOLFINx {dolfinx.__version__}, NumPy "
          f"{np.__version__}, SciPy {scipy.__version__}, Python {platform.python_version()}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}", flush=True)
    cases = ("block", "inclusion") if args.case == "all" else (args.case,)
    for case in cases:
        t0 = time.perf_counter()
        ms = block_scene(comm) if case == "block" else inclusion_scene(comm, args.h, args.h_far)
        t_mesh = time.perf_counter() - t0
        t0 = time.perf_counter()
        points, cells, lm = export_mesh(ms)
        t_export = time.perf_counter() - t0
        model = "soft_solid" if lm.any() else "fluid_cavity"
        variants = [("lmee_hpc", lambda: solve_lmee(ms, model, args.eps, lams))]
        for linear in args.felupe_solver:
            variants.append((f"FElupe {'SuperLU' if linear == 'superlu' else 'MUMPS'}",
                             lambda linear=linear: solve_felupe(points, cells, lm, args.eps, lams,
                                                                ms.box_lo, ms.box_hi, linear)))
        if lm.any():
            variants.append(("lmee fluid_cavity",
                             lambda: solve_lmee(ms, "fluid_cavity", args.eps, lams)))
        runs: dict[str, list] = {label: [] for label, _ in variants}
        for i in range(args.repeat):
            for label, run in variants:
                if "SuperLU" in label and i >= args.superlu_repeat:
                    continue
                runs[label].append(run())
                print(f"  [{case}] run {i + 1}/{args.repeat} {label}: "
                      f"{runs[label][-1]['total']:.2f} s", flush=True)
        lam = args.lambda_max
        exact = lam - lam ** -2 if case == "block" else None
        title = (f"block 4×3×3 (quarter), {len(cells):,} tets" if case == "block" else
                 f"inclusion φ = 1.6 %, ε = {args.eps:g}, h = {args.h:g} R, "
                 f"h_far = {args.h_far:g} R (quarter), "
                 f"{len(cells):,} tets ({int(lm.sum()):,} LM)")
        text, notes = case_rows(case, exact, [(label, best(r)) for label, r in runs.items()])
        print(f"\n{title}; mesh {t_mesh:.2f} s, export to FElupe {t_export:.2f} s")
        print(text)
        for n in notes:
            print(f"  {n}")
        print(flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
