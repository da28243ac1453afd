"""One run: spec → geometry → mesh → mechanics → electrostatics → :class:`RunResult`.

Collective over ``comm``: every rank calls :func:`run_scene` with the same spec; every rank gets
the same result (rank 0's record is the one to store).

Internally everything is dimensionless — lengths / R, stresses / μ, conductivity 1 — and the
record carries both forms: Ω = Ω̂/(σR), P = μ·P̂. A scene scaled by any factor therefore gives the
same ΔΩ/Ω0 by construction, and meshing never sees metres (gmsh/OCC tolerances are absolute).

Stage pruning: λ_max = 1 builds no mechanics at all; fields (:mod:`lmee_hpc.physics.fields`,
at λ = 1 and every reported step) are gathered only when ``outputs.fields`` asks; mirror planes
of the scene are used unless ``mesh.symmetry = "none"``.

Gauge factor: G = d(ΔΩ/Ω0)/dλ at λ = 1, the slope at the origin of the least-squares quadratic
ΔΩ/Ω0 ≈ G(λ−1) + c(λ−1)² through (1, 0) and the first (up to three) load steps. It is exact for
Pouillet's law λ² − 1 (G = 2); with one step it is the secant.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from mpi4py import MPI

from . import __version__
from .errors import ElementInverted, LmeeError, NewtonDiverged, QualityCheckFailed
from .resources import peak_mb, reset_peak
from .result import RunResult, StepRecord
from .spec.scene import SceneSpec

#: LM volume must be kept to this relative accuracy (the P1 pressure test space contains the
#: constant, so ∫(J − 1) = 0 up to the Newton tolerance).
LM_VOLUME_TOL = 1e-6

#: The dual bound may sit below the primal value by this much (relative) only: the two are
#: equal for an exact discrete field (a straight prism) up to the solvers' tolerances.
BOUND_RTOL = 1e-8

#: Necks thinner than this (radius in R) with sharp rims get a warning: their ΔΩ/Ω0 is set by
#: the rim. Measured on two-droplet chains at λ = 1.1: a fillet of 0.1 R moves k = 1.7
#: (a = 0.53 R) by 0.4 % and k = 1.9 (a = 0.31 R) by 12 %, and there the sharp value rises
#: 1.4 % per halving of the neck cells (bench/RESULTS.md).
THIN_NECK = 0.4

_log = logging.getLogger("lmee_hpc.pipeline")


def gauge_weights(lams) -> np.ndarray | None:
    """Weights w of G = Σ w_i ΔΩ/Ω0(λ_i) over the first ≤ 3 steps (λ_i ≠ 1); None: no step.

    The least-squares slope at λ = 1 of ΔΩ/Ω0 ≈ G(λ−1) + c(λ−1)² is linear in the data: w is the
    first row of the pseudo-inverse of [x, x²], x = λ − 1 (1/x for a single step: the secant).
    """
    x = np.array([l - 1.0 for l in lams if abs(l - 1.0) > 0][:3])
    if len(x) == 0:
        return None
    if len(x) == 1:
        return np.array([1.0 / x[0]])
    return np.linalg.pinv(np.vstack([x, x * x]).T)[0]


def gauge_factor(lams, dRs) -> tuple[float | None, str]:
    """Slope at λ = 1 of the quadratic through the origin fitted to the first ≤ 3 points."""
    pts = [d for l, d in zip(lams, dRs) if abs(l - 1.0) > 0][:3]
    w = gauge_weights(lams)
    if w is None:
        return None, "none (no load step)"
    G = float(np.dot(w, pts))
    if len(pts) == 1:
        return G, "secant over the first step"
    return G, f"quadratic through the origin, first {len(pts)} steps"


def elastocapillary_number(spec: SceneSpec) -> float:
    """γ_s/(μR): the interface tension in the units of the mechanics (0 without one)."""
    mat = spec.material
    return mat.surface_tension / (mat.mu * spec.geometry.radius)


def run_scene(spec: SceneSpec, comm: MPI.Comm = MPI.COMM_WORLD, progress=None) -> RunResult:
    """Run one scene (collective). Raises an :class:`~lmee_hpc.errors.LmeeError` subclass.

    With ``outputs.error_estimate = "two_level"`` the scene is solved a second time on a coarser
    mesh for its error estimate (:func:`lmee_hpc.errorest.two_level`). With
    ``solver.model = "network"`` the run is :func:`lmee_hpc.network.model.run_network`.
    """
    reset_peak()  # memory_peak_mb is this run's, not the worker process's so far
    if spec.solver.model == "network":  # droplets as resistors: no mesh, no dolfinx
        from .network.model import run_network
        return run_network(spec, comm, progress=progress)
    from .errorest import two_level
    from .geometry import build_scene

    t_start = time.perf_counter()
    cpu_start = time.process_time()
    t0 = time.perf_counter()
    scene = build_scene(spec.geometry)
    timings = {"geometry": time.perf_counter() - t0}
    if not getattr(scene, "percolates", True):
        return _not_percolating(spec, scene, comm, timings, t_start)
    result = solve_scene(spec, scene, comm, progress=progress, timings=timings, t_start=t_start)
    result = two_level(spec, scene, comm, result, solve_scene)
    # CPU seconds of all ranks (a loaded machine stretches wall time, not this)
    result.cpu_time_s = comm.allreduce(time.process_time() - cpu_start, op=MPI.SUM)
    return result


def _ticker(progress, comm, done: int, total: int, lam: float):
    """A check for the inner loops (load-step attempts, the capillary reference): it reports the
    progress made so far again, so that a worker whose run was cancelled or whose lease was lost
    stops it there (its progress callback raises) instead of at the next reported step."""
    if progress is None or comm.rank != 0:
        return None
    return lambda: progress(done, total, lam)


def solve_scene(spec: SceneSpec, scene, comm: MPI.Comm = MPI.COMM_WORLD, progress=None,
                timings: dict | None = None, t_start: float | None = None) -> RunResult:
    """Mesh and solve a ready :class:`~lmee_hpc.geometry.scene.Scene` (collective)."""
    from . import compat
    from .mesh import build_mesh
    from .physics.electrostatics import Electrostatics
    from .physics.mechanics import Mechanics
    from .physics.stepping import advance

    logging.getLogger("ffcx").setLevel(logging.WARNING)
    logging.getLogger("UFL").setLevel(logging.WARNING)
    t_start = time.perf_counter() if t_start is None else t_start
    timings = {} if timings is None else timings
    sol, ld, mat = spec.solver, spec.loading, spec.material
    deadline = None if sol.timeout_s is None else time.monotonic() + sol.timeout_s
    R, mu, sigma = spec.geometry.radius, mat.mu, mat.sigma

    ms = build_mesh(scene, spec.mesh, comm)
    timings["mesh"] = ms.seconds
    factor = ms.symmetry_factor
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))  # reduced cross-section, R²
    need_mechanics = ld.lambda_max != 1.0
    tension = elastocapillary_number(spec)
    mech = None
    if need_mechanics:
        capillarity = None
        if tension > 0.0:
            from .physics import capillarity as cap
            capillarity = cap.for_scene(scene, ms, tension,
                                        preload=mat.capillary_reference == "preloaded")
        mech = Mechanics(ms, lm_model=mat.lm_model, lm_ratio=mat.lm_ratio, quadrature_degree=sol.quadrature_degree,
                         rtol=sol.newton_rtol, atol=sol.newton_atol, max_it=sol.newton_max_it,
                         linear_solver=sol.mechanics, timings=timings, capillarity=capillarity,
                         plane_strain=spec.loading.mode == "plane_strain")
    reference = {"reaction": 0.0}
    warnings: list[str] = []
    if mech is not None and mech.cavity:
        # where the LM mesh cannot follow (also while the necks relax under surface tension),
        # the electrostatics is remeshed; not with fields or bounds, which need the LM map
        mech.lm_remesh = (sol.lm_remesh and not scene.terminals
                          and not spec.outputs.resistance_bounds and not spec.outputs.fields)
    if mech is not None and mech.capillarity is not None:
        from .physics.capillarity import settle
        try:
            reference = settle(mech, check=_ticker(progress, comm, 0, ld.steps, 1.0))
        except LmeeError as exc:
            mech.destroy()
            _locate_fold(exc, scene)
            if mat.capillary_reference == "preloaded":
                exc.message += (f": necks held by the dead pre-load are unstable at "
                                f"γ_s/(μR) = {tension:.3g} once it is not small against their "
                                "rims' curvature (above about 0.3 for the default rims of "
                                "0.15 R); material.capillary_reference: relaxed lets them "
                                "reshape, or lower material.surface_tension")
            else:
                exc.message += (": lower material.surface_tension or refine the interface "
                                "mesh (mesh.h)")
            raise
        reference["negative_modes"] = modes = mech.negative_modes()
        if modes:
            warnings.append(
                f"the reference state under surface tension γ_s/(μR) = {tension:.3g} is "
                f"unstable ({modes} negative mode(s) of the constrained tangent stiffness at "
                "λ = 1): it is an equilibrium a real sample would leave"
                + ("; with the necks held by the pre-load, material.capillary_reference: "
                   "relaxed lets them reshape" if mat.capillary_reference == "preloaded" else ""))
    # the reference state at λ = 1 (u = 0, or the state settled under surface tension)
    reference_state = mech.w.x.array.copy() if mech is not None else None
    es = Electrostatics(ms, mech, degree=sol.electro_degree, rtol=sol.electro_rtol,
                        timings=timings, terminals=scene.terminals, solver=sol.electrostatics)
    remeshed, switch = None, None
    if mech is not None and mech.lm_detached:
        # the necks relaxed under surface tension further than the LM mesh could follow:
        # the electrostatics of every state, the reference included, is remeshed
        remeshed, switch = _remesh_from_reference(es, sol.electro_degree, timings)
        warnings.append(_remesh_warning(switch))
    dual = None
    if spec.outputs.resistance_bounds:
        from .physics.dual import DualBound
        dual = DualBound(es, degree=sol.electro_degree, timings=timings)
    omega0_hat = (es.resistance() if remeshed is None else switch["omega0_remeshed"]) / factor
    omega0_up_hat = dual.upper_bound() / factor if dual is not None else None
    recorder = None
    if spec.outputs.fields:
        from .physics.fields import FieldRecorder
        t0 = time.perf_counter()
        recorder = FieldRecorder(ms, es, mech)
        recorder.record(1.0)
        timings["io"] = timings.get("io", 0.0) + time.perf_counter() - t0
    steps: list[StepRecord] = []
    lams = [1.0 + (ld.lambda_max - 1.0) * i / ld.steps for i in range(1, ld.steps + 1)]
    history = [1.0]
    pressure_ok = True
    stability = {"checked": False, "first_unstable_lambda": None, "max_negative_modes": 0,
                 "softest_mode": None}
    try:
        for i, lam in enumerate(lams if need_mechanics else []):
            krylov_before = mech.krylov_iterations
            try:
                st = advance(mech, history[-1], lam, history, min_increment=ld.min_increment,
                             max_cutbacks=ld.max_cutbacks, deadline=deadline,
                             check=_ticker(progress, comm, i, len(lams), history[-1]))
            except (NewtonDiverged, ElementInverted) as exc:
                # the stepper left the last accepted state: say whether it was still stable
                modes = mech.negative_modes() if "lam" in exc.context else None
                if modes:
                    mode = _locate_mode(mech, scene, ms.rims)
                    exc.message += (f"; the last accepted state (λ = {exc.context['lam']:.6g}) "
                                    f"is unstable: {modes} negative mode(s) of the constrained "
                                    "tangent stiffness, so the path lost stability before this "
                                    f"point; its softest mode {mode['where']}")
                    exc.context["negative_modes"] = modes
                    exc.context["softest_mode"] = mode
                if stability["first_unstable_lambda"] is not None:
                    exc.context["first_unstable_lambda"] = stability["first_unstable_lambda"]
                _locate_fold(exc, scene)
                raise
            modes = mech.negative_modes()
            if modes is not None:
                stability["checked"] = True
                stability["max_negative_modes"] = max(stability["max_negative_modes"], modes)
                if modes > 0 and stability["first_unstable_lambda"] is None:
                    stability["first_unstable_lambda"] = lam
                    mode = stability["softest_mode"] = _locate_mode(mech, scene, ms.rims)
                    warnings.append(
                        f"the equilibrium path is unstable at λ = {lam:.6g} ({modes} negative "
                        "mode(s) of the constrained tangent stiffness, first seen at this "
                        "reported step): states from here on are equilibria a real sample would "
                        f"leave; the softest mode {mode['where']}")
            try:
                if mech.lm_detached and remeshed is None:
                    remeshed, switch = _start_remesh(es, mech, sol.electro_degree, timings,
                                                     omega0_hat * factor, reference_state)
                    warnings.append(_remesh_warning(switch))
                if remeshed is None:
                    omega_hat = es.resistance() / factor
                else:  # Ω/Ω0 of the remeshed discretisation, carried on the run's Ω0
                    omega_hat = omega0_hat * remeshed.resistance() / switch["omega0_remeshed"]
            except ElementInverted as exc:
                if mech.lm_detached:
                    exc.context["lam"] = history[-1]
                    exc.message += (f" (at λ = {lam:.6g}; the extension of the LM mesh "
                                    f"stopped after λ = {mech.detached_from[0]:.6g})")
                    if "fold_site" not in exc.context and mech.detached_site is not None:
                        exc.context["fold_site"] = mech.detached_site  # where it was squeezed
                    _locate_fold(exc, scene)
                raise
            omega_up_hat = dual.upper_bound() / factor if dual is not None else None
            lm = mech.lm_state()
            stress_hat = (mech.reaction() - reference["reaction"]) / area
            rec = StepRecord(
                lam=lam, omega=omega_hat / (sigma * R), dR=omega_hat / omega0_hat - 1.0,
                stress=stress_hat * mu, stress_dimless=stress_hat,
                lm_pressure=[c["pressure"] for c in lm],
                lm_pressure_spread=[c["spread"] for c in lm],
                min_det_f=mech.min_det_f(),
                lm_volume_change=max((abs(c["volume_change"]) for c in lm), default=0.0),
                newton_iterations=st.newton_iterations, cutbacks=st.cutbacks,
                electro_iterations=es.iterations,
                krylov_iterations=mech.krylov_iterations - krylov_before,
                omega_upper=None if omega_up_hat is None else omega_up_hat / (sigma * R))
            _check_step(rec)
            steps.append(rec)
            if recorder is not None:
                t0 = time.perf_counter()
                recorder.record(lam)
                timings["io"] = timings.get("io", 0.0) + time.perf_counter() - t0
            if progress is not None and comm.rank == 0:
                progress(i + 1, len(lams), lam)
    finally:
        if mech is not None:
            mech.destroy()
        if dual is not None:
            dual.destroy()
    warnings.extend(_lowered_rims_warning(ms.rims, spec.mesh.neck_fillet))
    warnings.extend(_short_snap_warning(ms.info.get("refine")))
    if need_mechanics:
        warnings.extend(_thin_neck_warning(scene, ms.rims))
        sharp = sum(1 for r in ms.rims if r.rho <= 0.0)
        if tension > 0.0 and sharp:
            warnings.append(f"surface tension with {sharp} sharp neck rim(s): the two spheres' "
                            "tensions pull each sharp rim with a line force, under which the "
                            "elastomer's displacement grows like the log of the rim cells' "
                            "size, so the answer depends on the mesh there; round the necks "
                            "(mesh.neck_fillet; neck_rims says why a rim was left sharp)")
    fields = recorder.fields() if recorder is not None else {}
    es.destroy()

    G, fit = gauge_factor([s.lam for s in steps], [s.dR for s in steps])
    last = steps[-1] if steps else None
    dR_max = last.dR if last else 0.0
    secant = (dR_max / (ld.lambda_max - 1.0)) if last and ld.lambda_max != 1.0 else None
    path = scene.path
    memory = comm.allreduce(peak_mb(), op=MPI.MAX)
    versions = compat.versions()
    versions.update({"gmsh": ms.gmsh_version, "lmee_hpc": __version__})
    solver_options = dict(mech.solver_options) if mech else {"mechanics": "skipped (λ_max = 1)"}
    solver_options.update({"electrostatics": ("mumps cholesky" if es.solver == "direct"
                                              else "cg+boomeramg"),
                           "electro_degree": sol.electro_degree})
    if es.solver == "iterative":
        solver_options["electro_rtol"] = sol.electro_rtol
    if remeshed is not None:
        switch.update(remeshes=remeshed.remeshes, seconds=timings.get("lm_remesh", 0.0),
                      dofs=remeshed.dofs, cells=remeshed.cells)
    bounds = {}
    if dual is not None:
        solver_options["dual"] = f"RT{dual.degree} × DG{dual.degree - 1}, mumps ldlt"
        bounds = resistance_bounds(omega0_hat / (sigma * R), omega0_up_hat / (sigma * R), steps)
    timings["total"] = time.perf_counter() - t_start
    return RunResult(
        family=scene.family,
        params=spec.geometry.model_dump(exclude={"family"}),
        radius=R, mu=mu, sigma=sigma, length=scene.length * R,
        omega0=omega0_hat / (sigma * R), omega0_dimless=omega0_hat,
        gauge_factor=G, gauge_fit=fit, lambda_max=ld.lambda_max,
        dR_at_lambda_max=dR_max, secant_at_lambda_max=secant,
        gamma=float(scene.family_gamma),
        gamma_path=None if path is None else float(path.gamma_path),
        tortuosity=None if path is None else float(path.tortuosity),
        n_necks=None if path is None else int(path.n_necks),
        neck_radii=[] if path is None else [float(a) for a in path.neck_radii],
        n_droplets=scene.n_droplets,
        adjusted_pairs=[vars(a) for a in scene.adjusted],
        steps=steps,
        dofs={"mechanics": mech.dofs if mech else 0, "electrostatics": es.dofs,
              **({"dual": dual.dofs} if dual is not None else {})},
        cells=ms.mesh.topology.index_map(3).size_global,
        h=spec.mesh.h_effective, symmetry=list(ms.mirror),
        timings=timings, wall_time_s=timings["total"], versions=versions,
        solver_options=solver_options, ranks=comm.size, memory_peak_mb=memory,
        checks={"mesh_volumes": ms.volumes, "min_det_f": min((s.min_det_f for s in steps), default=1.0),
                "max_lm_volume_change": max((s.lm_volume_change for s in steps), default=0.0),
                "max_lm_pressure_spread": max((max(s.lm_pressure_spread, default=0.0)
                                               for s in steps), default=0.0),
                "electro_direct_fallbacks": es.fallbacks,
                **({"lm_remesh": switch} if switch is not None else {}),
                **({"refinement": ms.info["refine"]} if spec.mesh.refine else {}),
                **({"capillary_reference": {
                    "kind": mat.capillary_reference,
                    "newton_iterations": reference["newton_iterations"],
                    "stress_dimless": reference["reaction"] / area,
                    "lm_pressure": reference["lm_pressure"],
                    "negative_modes": reference["negative_modes"]}} if "lm_pressure" in reference
                   else {}),
                "stability": stability,
                "resistance_bound": "Ω_h ≤ Ω (conforming energy: conductance over-estimated)"},
        fields=fields, warnings=warnings, neck_rims=neck_rims(ms.rims),
        resistance_bounds=bounds,
        surface_tension=mat.surface_tension, elastocapillary_number=tension,
    )


def _start_remesh(es, mech, degree: int, timings: dict, omega0_es: float,
                  reference_state: np.ndarray):
    """Switch the electrostatics to fresh meshes of the deformed liquid metal (collective).

    Called at the first reported step after the extension of the LM mesh failed
    (:meth:`~lmee_hpc.physics.mechanics.Mechanics.detach_lm`). The remeshed discretisation
    solves the reference state (``reference_state``: the mixed state at λ = 1, u = 0 or the one
    settled under surface tension) too, and later steps report Ω/Ω0 of that discretisation, so
    the two meshes' different discretisation errors do not enter ΔΩ/Ω0. At the last state with
    a sound extension both discretisations are solved: the difference of their ΔΩ/Ω0 there is
    recorded (``dR_difference``) as a measure of what the switch changes."""
    from .physics.remesh import RemeshedElectrostatics

    remeshed = RemeshedElectrostatics(es, degree=degree, timings=timings)
    lam_s, state = mech.detached_from
    current = mech.w.x.array.copy()

    def at(values):
        mech.w.x.array[:] = values
        mech.w.x.scatter_forward()

    try:
        at(state)
        omega_ext = es.resistance()
        omega_new = remeshed.resistance()
        at(reference_state)
        omega0_new = remeshed.resistance()
    finally:
        at(current)
    return remeshed, {
        "from_lambda": float(lam_s), "omega0_remeshed": float(omega0_new),
        "omega0_ratio": float(omega0_new / omega0_es),
        "dR_difference": float(omega_new / omega0_new - omega_ext / omega0_es),
        "dR_at_switch": float(omega_ext / omega0_es - 1.0)}


def _remesh_from_reference(es, degree: int, timings: dict):
    """The remeshed electrostatics from the reference state on (collective): the LM mesh
    could not follow the necks while they relaxed under surface tension at λ = 1, so no state
    of the run has a sound extension to compare with (``dR_difference`` is None)."""
    from .physics.remesh import RemeshedElectrostatics

    remeshed = RemeshedElectrostatics(es, degree=degree, timings=timings)
    omega0 = remeshed.resistance()
    return remeshed, {"from_lambda": 1.0, "omega0_remeshed": float(omega0),
                      "omega0_ratio": None, "dR_difference": None, "dR_at_switch": 0.0,
                      "during": "the reference state under surface tension"}


def _remesh_warning(switch: dict) -> str:
    if switch.get("during"):
        return ("the liquid-metal mesh could not follow the necks while they relaxed under "
                "surface tension at λ = 1 (the mechanics converged): the electrostatics of "
                "every state, the reference included, is solved on fresh meshes of the deformed "
                "liquid metal (checks.lm_remesh)")
    return (f"the liquid-metal mesh could not follow its boundary beyond λ = "
            f"{switch['from_lambda']:.6g} (the mechanics converged): the electrostatics of the "
            "later steps is solved on fresh meshes of the deformed liquid metal, with its own "
            f"Ω0; at λ = {switch['from_lambda']:.6g} the two discretisations' ΔΩ/Ω0 differ by "
            f"{switch['dR_difference']:.2g} (checks.lm_remesh)")


def resistance_bounds(omega0: float, omega0_up: float, steps: list[StepRecord]) -> dict:
    """Guaranteed intervals of the electrostatic part of Ω, ΔΩ/Ω0 and G (ohm, dimensionless).

    Ω_h ≤ Ω ≤ Ω_up at every step (primal and dual solves, :mod:`lmee_hpc.physics.dual`), so
    ΔΩ/Ω0 = Ω/Ω0 − 1 lies in [Ω_h/Ω0_up − 1, Ω_up/Ω0_h − 1]; G, a linear combination
    Σ w_i ΔΩ/Ω0(λ_i) of the fitted steps (:func:`gauge_factor`), lies between the sums that
    take each ΔΩ/Ω0 at the end of its interval that lowers or raises it. They bound the error
    of the electrostatic solves on the meshed, discretely deformed liquid metal only.
    """
    lams = [s.lam for s in steps]
    lo = [s.omega / omega0_up - 1.0 for s in steps]
    hi = [s.omega_upper / omega0 - 1.0 for s in steps]
    out = {"omega0": [omega0, omega0_up],
           "steps": [{"lambda": s.lam, "omega": [s.omega, s.omega_upper], "dR": [a, b]}
                     for s, a, b in zip(steps, lo, hi)],
           "covers": "electrostatic discretisation on the meshed, deformed LM (not geometry, "
                     "not mechanics)"}
    w = gauge_weights(lams)
    if w is not None:
        k = len(w)
        out["gauge_factor"] = [float(sum(min(wi * a, wi * b) for wi, a, b in zip(w, lo[:k], hi[:k]))),
                               float(sum(max(wi * a, wi * b) for wi, a, b in zip(w, lo[:k], hi[:k])))]
    return out


def _thin_neck_warning(scene, rims) -> list[str]:
    """The warning for sharp necks thinner than :data:`THIN_NECK` on the path, if any."""
    if scene.path is None:
        return []
    on_path = {frozenset(p) for p in zip(scene.path.nodes[:-1], scene.path.nodes[1:])}
    thin = [r.a for r in rims if r.rho <= 0.0 and r.a < THIN_NECK
            and frozenset((r.i, r.j)) in on_path]
    if not thin:
        return []
    return [f"{len(thin)} neck(s) on the path are thinner than {THIN_NECK} R (the thinnest "
            f"{min(thin):.3g} R) and have sharp rims: there ΔΩ/Ω0 depends on the rim and does "
            "not converge under neck refinement; rounded rims (mesh.neck_fillet, the default "
            "0.15 R) give a converged answer"]


def _short_snap_warning(stats) -> list[str]:
    """A warning when refinement left surface nodes short of their CAD surface
    (:func:`lmee_hpc.mesh.refine.snap`): there the geometry does not converge with the levels."""
    if not stats or not stats.get("partly_snapped"):
        return []
    return [f"mesh.refine: {stats['partly_snapped']} of "
            f"{stats['partly_snapped'] + stats['snapped']} new surface nodes of the last "
            f"refinement stop up to {stats['max_gap']:.2g} R short of their CAD surface (moving "
            "them onto it would fold cells); a finer base mesh (mesh.h, mesh.rim_size at rims) "
            "lets them reach it"]


def _lowered_rims_warning(rims, asked: float) -> list[str]:
    """A warning naming the necks whose rim is smaller than ``mesh.neck_fillet``."""
    low = [r for r in rims if r.rho < asked]
    if not low or asked <= 0.0:
        return []
    sharp = sum(1 for r in low if r.rho <= 0.0)
    first = low[0]
    return [f"{len(low)} of {len(rims)} neck rims are smaller than mesh.neck_fillet = {asked:g} R "
            f"({sharp} left sharp; smallest ρ {min(r.rho for r in low):.3g} R): e.g. droplets "
            f"{first.i} and {first.j}: {first.reason}; every neck's ρ is in neck_rims"]


def neck_rims(rims) -> list[dict]:
    """The record of every neck's rim (:attr:`RunResult.neck_rims`)."""
    out = []
    for r in rims:
        row = {"i": r.i, "j": r.j, "rho": r.rho, "a": r.a,
               "waist": (r.centre[1] - r.rho) if r.rho > 0.0 else r.a}
        if r.reason:
            row["reason"] = r.reason
        out.append(row)
    return out


def _locate_fold(exc: LmeeError, scene) -> None:
    """Add the neck nearest to the most folded cell (``context['fold_site']``, from the
    stepper) to a fold's failure message and context (lengths in R)."""
    from .geometry.graph import nearest_neck

    fold = exc.context.get("fold_site")
    if not fold or fold.get("at") is None:
        return
    near = nearest_neck(np.asarray(fold["at"]), scene.centres, scene.radii, scene.links)
    if near is None:
        return
    (i, j), dist = near
    fold["neck"], fold["neck_distance"] = [i, j], float(dist)
    exc.message += f"; that place is {dist:.2f} R from the neck circle of droplets {i} and {j}"


def _locate_mode(mech, scene, rims=()) -> dict:
    """:meth:`Mechanics.softest_mode` plus the nearest neck circle and a sentence saying where
    the mode lives (lengths in R); ``rims`` (the meshed scene's) tell whether that neck is
    rounded."""
    from .geometry.graph import nearest_neck, neck_distance
    mode = mech.softest_mode(
        lambda x: neck_distance(x, scene.centres, scene.radii, scene.links))
    at = ", ".join(f"{c + 0.0:.3f}" for c in np.round(mode["at"], 3))
    where = f"peaks at ({at}) R"
    near = nearest_neck(mode["at"], scene.centres, scene.radii, scene.links)
    if near is not None:
        (i, j), dist = near
        mode["neck"], mode["neck_distance"] = [i, j], dist
        share = mode["near_necks"]
        where += (f", {dist:.2f} R from the neck circle of droplets {i} and {j}, with "
                  f"{share:.0%} of it within {mech.NECK_BAND} R of neck circles")
        ring = next((r for r in rims if {r.i, r.j} == {i, j}), None)
        rho, planned = getattr(ring, "rho", 0.0), getattr(ring, "reason", "")
        if share >= 0.5 and rho > 0.0:
            where += (f": the elastomer around that neck gives way (its rim is rounded, "
                      f"ρ = {rho:.3g} R, so this is not the sharp-edge mode; whether it moves "
                      "with finer neck cells, mesh.neck_refinement, tells a physical loss of "
                      "stability from a discretisation one)")
        elif share >= 0.5 and planned:
            where += (": a mode of a sharp neck edge, whose onset depends on the cells there; "
                      f"this neck has no rim ({planned})")
        elif share >= 0.5:
            where += (": a mode of the sharp neck edges, whose onset depends on the cells "
                      "there; rounded necks (mesh.neck_fillet) remove that edge")
    else:
        where += f", 90 % of it within {mode['r90']:.2f} R"
    mode["where"] = where
    return mode


def _not_percolating(spec, scene, comm, timings, t_start) -> RunResult:
    """A sample with no electrode-to-electrode path: a result (Ω = ∞), not a failure."""
    from . import compat
    timings["total"] = time.perf_counter() - t_start
    net = getattr(scene, "network", None)
    return RunResult(
        family=scene.family, params=spec.geometry.model_dump(exclude={"family"}),
        radius=spec.geometry.radius, mu=spec.material.mu, sigma=spec.material.sigma,
        length=scene.length * spec.geometry.radius, omega0=math.inf, omega0_dimless=math.inf,
        gauge_factor=None, gauge_fit="none (does not percolate)",
        lambda_max=spec.loading.lambda_max, dR_at_lambda_max=None, secant_at_lambda_max=None,
        gamma=float(scene.family_gamma), gamma_path=None, tortuosity=None, n_necks=None,
        neck_radii=[], n_droplets=int(len(net.centres)) if net is not None and hasattr(net, "centres")
        else scene.n_droplets, adjusted_pairs=[vars(a) for a in scene.adjusted], steps=[],
        dofs={"mechanics": 0, "electrostatics": 0}, cells=0, h=spec.mesh.h_effective, symmetry=[],
        timings=timings, wall_time_s=timings["total"],
        versions={**compat.versions(), "lmee_hpc": __version__},
        solver_options={"mechanics": "skipped (does not percolate)"}, ranks=comm.size,
        memory_peak_mb=comm.allreduce(peak_mb(), op=MPI.MAX),
        checks={}, percolates=False, surface_tension=spec.material.surface_tension,
        elastocapillary_number=elastocapillary_number(spec))


def _check_step(rec: StepRecord) -> None:
    values = [rec.omega, rec.dR, rec.stress, rec.min_det_f, rec.lm_volume_change,
              *rec.lm_pressure, *rec.lm_pressure_spread]
    if not all(math.isfinite(v) for v in values):
        raise QualityCheckFailed(f"non-finite value in the state at λ = {rec.lam:.6g}", lam=rec.lam)
    if rec.omega_upper is not None and not rec.omega_upper >= rec.omega * (1.0 - BOUND_RTOL):
        raise QualityCheckFailed(f"the dual upper bound of Ω ({rec.omega_upper:.9g}) is below "
                                 f"the primal value ({rec.omega:.9g}) at λ = {rec.lam:.6g}",
                                 lam=rec.lam)
    if rec.lm_volume_change > LM_VOLUME_TOL:
        raise QualityCheckFailed(f"liquid-metal volume changed by {rec.lm_volume_change:.2e} at "
                                 f"λ = {rec.lam:.6g} (allowed {LM_VOLUME_TOL:g})", lam=rec.lam)


__all__ = ["run_scene", "solve_scene", "gauge_factor", "elastocapillary_number", "LmeeError"]
