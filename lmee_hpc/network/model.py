"""One network run: spec → droplets → network → Kirchhoff at every load step → RunResult.

``solver.model: network``. The droplets are the finite-element scene's (deterministic families,
custom centres, random clusters with the sequential process) or the Boolean model of
:mod:`lmee_hpc.network.graph` (``placement: boolean``). Each link is a resistor whose law
(:mod:`.law`) is evaluated at the link's reference state and the macroscopic stretch λ.

**Affine centres.** The centres follow the macroscopic incompressible stretch,
x → (λx, λ^−1/2 y, λ^−1/2 z): every link sees the far-field stretch of the sample, and its
resistance is that of an isolated pair (the calibration scene) under that stretch. This leaves
out (measured against the finite elements in docs/network.md): the non-affine motion of droplets
in a heterogeneous cluster, the redistribution of liquid among the droplets of a cluster through
their common pressure, and the interaction of neighbouring necks and of the electrode faces with
the necks near them. The network topology does not change with λ (necks neither open nor close;
the finite elements keep them too).

**Error estimate** (``error_method``): where the law has a stored validation on the scene's
family (``lmee network validate``, :mod:`.validate`), ``validated_discrepancy``: the RMS difference
from the finite elements measured there, for Ω0, ΔΩ/Ω0 at λ_max and G (the record's ``errors``).
Otherwise the law's own estimate of ΔΩ/Ω0 at λ_max only: with a calibrated law,
``law_fit_propagation``: the law's
relative RMS error ε(λ) of f at the calibration points, propagated to Ω(λ)/Ω0 with Tellegen's
power shares wₑ (:mod:`.kirchhoff`): δ(Ω/Ω0)/(Ω/Ω0) = ε(λ) Σwₑ = ε(λ) when the errors of all links
are alike (the estimate stored), ε(λ)·√(Σwₑ²) when independent (in ``error_detail``). With the
affine law, ``affine_vs_eshelby``: |ΔΩ/Ω0(affine) − ΔΩ/Ω0(Eshelby)| at λ_max, the spread of two
idealisations (the Eshelby law is f = exp(G_E(λ − 1)) with the small-strain slope G_E of
:func:`.law.eshelby_gauge`), because the affine law has no calibration to propagate.

Serial: on a group of several ranks, rank 0 computes and broadcasts the result.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import __version__
from ..errors import GeometryInvalid, SpecInvalid
from ..resources import peak_mb, reset_peak
from ..result import RunResult, StepRecord
from .graph import (Network, boolean_placement, build_network, coverage, path_of_least_resistance,
                    path_statistics)
from .kirchhoff import Solution, solve
from .law import AffineLaw, LinkLaw, TableLaw, contact_proxy, eshelby_gauge, link_states

__all__ = ["network_of_spec", "resolve_law", "run_network", "solve_curve"]


def network_of_spec(geometry) -> tuple[Network, dict, object]:
    """(network, facts about the geometry, the finite-element scene or None)."""
    g = geometry
    if g.family == "cylinder":
        raise GeometryInvalid("solver.model: the network model needs droplets; the cylinder "
                              "family has none (its answer is Pouillet's λ² − 1)",
                              parameter="solver.model")
    facts: dict = {}
    if g.family == "random" and getattr(g, "placement", "sequential") == "boolean":
        t0 = time.perf_counter()
        c, r = boolean_placement(g)
        facts["placement_s"] = time.perf_counter() - t0
        lo = np.array([0.0, -0.5 * g.Ly, -0.5 * g.Lz])
        hi = np.array([g.Lx, 0.5 * g.Ly, 0.5 * g.Lz])
        phi, se = coverage(c, r, lo, hi, seed=g.seed)
        facts.update(phi_target=float(g.phi), phi_achieved=phi, phi_achieved_se=se,
                     placement="boolean", placed=int(len(r)))
        return build_network(c, r, g.Lx), facts, None
    from ..geometry import build_scene
    scene = build_scene(g)
    if scene.network is not None:
        facts.update(phi_target=scene.network.phi_target, phi_achieved=scene.network.phi_achieved,
                     placement="sequential", placed=int(len(scene.network.radii)))
    if not scene.percolates or not len(scene.radii):
        return build_network(np.zeros((0, 3)), np.zeros(0), scene.length), facts, scene
    return build_network(scene.centres, scene.radii, scene.length, scene.links), facts, scene


def _contacts(net: Network):
    h = np.concatenate([net.centres[net.lo, 0], net.length - net.centres[net.hi, 0]])
    r = np.concatenate([net.radii[net.lo], net.radii[net.hi]])
    return h, r


def solve_curve(net: Network, law: LinkLaw, lams, rho: float = 0.0, gamma_s: float = 0.0,
                method: str = "auto", reference: bool = True) -> list[Solution]:
    """Kirchhoff solutions at λ = 1 (unless ``reference`` is False) and at each of ``lams``
    (resistances in 1/(σR))."""
    st = link_states(net.centres, net.radii, net.links)
    h, r = _contacts(net)
    r0_links = st.omega0 * law.link_scale(st)
    r0_contacts = contact_proxy(h, r) * law.contact_scale()
    # a droplet centred on a face (zero contact resistance) is part of the electrode
    ideal = r0_contacts <= 1e-12 * (float(np.median(r0_links)) if len(r0_links) else 1.0)
    nlo = len(net.lo)
    out = []
    for lam in ([1.0] if reference else []) + list(lams):
        f = law.link_factor(st, lam, rho, gamma_s) if lam != 1.0 else np.ones(len(st.k))
        fc = law.contact_factor(np.abs(h) / r, lam) if lam != 1.0 else np.ones(len(h))
        g = 1.0 / (r0_links * f)
        with np.errstate(divide="ignore"):
            gc = np.where(ideal, np.inf, 1.0 / (r0_contacts * fc))
        if not (np.all(np.isfinite(g)) and np.all(g > 0)):
            raise GeometryInvalid(f"a link has no finite positive conductance at λ = {lam:g} "
                                  "(degenerate neck)", parameter="geometry")
        out.append(solve(net.n, net.links, g, net.lo, gc[:nlo], net.hi, gc[nlo:], method=method))
    return out


class _EshelbyLaw(AffineLaw):
    """The small-strain Eshelby slope as a law, f = exp(G_E(k, θ)(λ − 1)) with
    G_E of :func:`.law.eshelby_gauge` clipped to [−5, 5] (the estimate diverges for necks
    thinner than ~0.2 R, where a small-strain argument says nothing), for the error estimate of
    the affine law; contacts as the affine law."""

    name = "eshelby"

    def link_factor(self, st, lam, rho=0.0, gamma_s=0.0):
        k = np.clip(st.k, 1e-3, 1.999)
        return np.exp(np.clip(eshelby_gauge(k, st.theta), -5.0, 5.0) * (lam - 1.0))


def resolve_law(name: str, store=None) -> LinkLaw:
    """The law a spec names: ``affine`` or the id of a law stored by ``lmee network fit``
    (looked up in ``store``, else in the database of ``$LMEE_DB``, which a worker sets to its
    own)."""
    if name == "affine":
        return AffineLaw()
    from .store import load_law
    law = load_law(name, store=store)
    if law is None:
        raise SpecInvalid(f"solver.link_law: no stored link law '{name}' (see `lmee network "
                          "laws`)")
    return law


def run_network(spec, comm=None, progress=None, store=None, validated: bool = True
                ) -> RunResult:
    """Run one scene with the network model (collective: rank 0 computes, all ranks return it).

    ``store``: the database of stored laws and validations (default ``$LMEE_DB``, if set).
    ``validated``: take the error estimate from the law's stored validation on the scene's
    family where there is one (:mod:`.validate`); False keeps the law's own estimate only."""
    reset_peak()
    if comm is not None and comm.size > 1:
        res, err = None, None
        if comm.rank == 0:
            try:
                res = _run(spec, progress, store, validated)
            except Exception as exc:  # re-raised on every rank
                err = exc
        res, err = comm.bcast((res, err), root=0)
        if err is not None:
            raise err
        res.ranks = comm.size
        return res
    return _run(spec, progress, store, validated)


def _validation(law_id: str, family: str, store):
    """The newest stored validation of the law on the family, or None (no database given and
    no ``$LMEE_DB``, or none stored)."""
    import os

    from .validate import latest_validation
    if store is not None:
        return latest_validation(store, law_id, family)
    if not os.environ.get("LMEE_DB"):
        return None
    from ..store.engine import open_store
    own = open_store(None, create=False)
    try:
        return latest_validation(own, law_id, family)
    finally:
        own.dispose()


def _run(spec, progress, store=None, validated: bool = True) -> RunResult:
    from ..pipeline import gauge_factor
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    geo, ld, mat = spec.geometry, spec.loading, spec.material
    R, sigma = geo.radius, mat.sigma
    net, facts, scene = network_of_spec(geo)
    timings["geometry"] = time.perf_counter() - t_start
    law = resolve_law(spec.solver.link_law, store)
    rho, gamma_s = float(spec.mesh.neck_fillet), 0.0
    lams = [1.0 + (ld.lambda_max - 1.0) * i / ld.steps for i in range(1, ld.steps + 1)]
    if ld.lambda_max == 1.0:
        lams = []
    common = dict(family=geo.family, params=geo.model_dump(exclude={"family"}), radius=R,
                  mu=mat.mu, sigma=sigma, length=net.length * R, lambda_max=ld.lambda_max,
                  gamma=float(scene.family_gamma) if scene is not None else math.nan,
                  adjusted_pairs=[vars(a) for a in scene.adjusted] if scene is not None else [],
                  cells=0, h=0.0, symmetry=[], ranks=1)
    if not net.percolates:
        timings["total"] = time.perf_counter() - t_start
        return RunResult(**common, omega0=math.inf, omega0_dimless=math.inf, gauge_factor=None,
                         gauge_fit="none (does not percolate)", dR_at_lambda_max=None,
                         secant_at_lambda_max=None, gamma_path=None, tortuosity=None,
                         n_necks=None, neck_radii=[], n_droplets=facts.get("placed", net.n_placed),
                         steps=[], dofs={"network": 0}, timings=timings,
                         wall_time_s=timings["total"], versions=_versions(),
                         solver_options=_options(spec, law, "none"), memory_peak_mb=_memory(),
                         checks={"network": facts}, percolates=False)
    t0 = time.perf_counter()
    sols = solve_curve(net, law, lams, rho, gamma_s)
    timings["solve"] = time.perf_counter() - t0
    omega0 = sols[0].omega
    steps = []
    for i, (lam, s) in enumerate(zip(lams, sols[1:])):
        steps.append(StepRecord(lam=lam, omega=s.omega / (sigma * R), dR=s.omega / omega0 - 1.0,
                                stress=math.nan, stress_dimless=math.nan,
                                electro_iterations=s.iterations))
        if progress is not None:
            progress(i + 1, len(lams), lam)
    G, fit = gauge_factor([s.lam for s in steps], [s.dR for s in steps])
    dR_max = steps[-1].dR if steps else 0.0
    est, method, detail = _error_estimate(net, law, lams, sols, rho, gamma_s)
    validation = _validation(law.law_id, geo.family, store) if validated else None
    errors, est, method, detail = _errors(
        validation, law, geo.family, ld.lambda_max,
        {"omega0": omega0 / (sigma * R), "dR_at_lambda_max": dR_max if steps else None,
         "gauge_factor": G}, (est, method, detail), int(facts.get("placed", net.n_placed)))
    t0 = time.perf_counter()
    if scene is not None and scene.path is not None:
        p = scene.path
        path = {"gamma_path": p.gamma_path, "tortuosity": p.tortuosity, "n_necks": p.n_necks,
                "neck_radii": list(p.neck_radii)}
    else:
        nodes = path_of_least_resistance(net)
        path = path_statistics(net, nodes)
    timings["path"] = time.perf_counter() - t0
    facts["gauge_factor_tellegen"] = _tellegen_gauge(net, law, sols[0], rho, gamma_s)
    share = sols[0].link_share
    carrying = int(np.count_nonzero(share > 1e-12 * max(float(share.max(initial=0.0)), 1e-300)))
    degree = np.bincount(net.links.ravel(), minlength=net.n)
    facts.update(nodes=net.n, links=int(len(net.links)), placed_links=net.n_links_placed,
                 contacts_lo=int(len(net.lo)), contacts_hi=int(len(net.hi)),
                 coordination_spanning=float(degree.mean()) if net.n else math.nan,
                 current_carrying_links=carrying,
                 solve_method=sols[0].method, max_current_imbalance=max(s.imbalance for s in sols),
                 cg_iterations=[s.iterations for s in sols])
    if isinstance(law, TableLaw):
        st = link_states(net.centres, net.radii, net.links)
        facts["links_outside_calibration"] = law.clamped(st, 1.0, rho, gamma_s)
    timings["total"] = time.perf_counter() - t_start
    warnings = []
    fixed_rho = getattr(law, "fixed", {}).get("rho")
    if fixed_rho is not None and abs(fixed_rho - rho) > 1e-12:
        warnings.append(f"the link law was calibrated with neck rims ρ = {fixed_rho:g} R; this "
                        f"scene has mesh.neck_fillet = {rho:g} R")
    head = errors.get("dR_at_lambda_max", {})
    if head.get("method") == "validated_discrepancy":
        if head["extrapolated"]:
            warnings.append(f"λ_max = {ld.lambda_max:g} lies beyond the validated stretches of "
                            "the link law: the error estimate is extrapolated in proportion to "
                            "λ − 1")
        if not head["inside_validated_droplets"]:
            lo, hi = head["validated_droplets"]
            warnings.append(f"this scene has {head['n_droplets']} droplets, the link law's "
                            f"validation {lo}–{hi}: its error estimate is carried over, not "
                            "measured")
    if facts.get("links_outside_calibration"):
        warnings.append(f"{facts['links_outside_calibration']} of {len(net.links)} links lie "
                        "outside the calibrated range of the link law and were evaluated at its "
                        "boundary")
    return RunResult(
        **common, omega0=omega0 / (sigma * R), omega0_dimless=omega0, gauge_factor=G,
        gauge_fit=fit, dR_at_lambda_max=dR_max,
        secant_at_lambda_max=dR_max / (ld.lambda_max - 1.0) if steps else None,
        gamma_path=float(path["gamma_path"]), tortuosity=float(path["tortuosity"]),
        n_necks=int(path["n_necks"]), neck_radii=[float(a) for a in path["neck_radii"]],
        n_droplets=int(facts.get("placed", net.n_placed)), steps=steps,
        dofs={"network": net.n}, timings=timings, wall_time_s=timings["total"],
        versions=_versions(), solver_options=_options(spec, law, sols[0].method),
        memory_peak_mb=_memory(), checks={"network": facts}, error_estimate=est,
        error_method=method, error_detail=detail, errors=errors, warnings=warnings)


def _errors(validation, law, family, lam_max, values, own, n_droplets):
    """The record's per-quantity ``errors`` and its headline estimate (ΔΩ/Ω0 at λ_max): from
    the law's validation on ``family`` where one is stored (the law's own estimate ``own`` is
    kept where larger, and in the detail), else the law's own estimate of ΔΩ/Ω0 only, the other
    quantities without a number and the reason."""
    from .validate import model_error
    est, method, detail = own
    if validation is not None:
        fit = {"dR_at_lambda_max": est if method == "law_fit_propagation" else None}
        errors = model_error(validation, lam_max, values, fit, n_droplets)
        head = errors.get("dR_at_lambda_max")
        if head is not None:
            detail = {"quantity": "dR_at_lambda_max", "method": head["method"],
                      "validation_id": head["validation_id"], "n_runs": head["n_runs"],
                      "bias": head["bias"], "worst": head["worst"],
                      "extrapolated": head["extrapolated"],
                      "inside_validated_droplets": head["inside_validated_droplets"],
                      "covers": "the difference from the finite elements measured on "
                                f"{head['n_runs']} {family} scenes (lmee network validate)",
                      "law_own": {"error": est, "method": method, **(detail or {})}}
            return errors, head["error"], head["method"], detail
        return errors, est, method, detail
    why = (f"no stored validation of link law {law.law_id} on {family} scenes "
           "(lmee network validate)")
    errors = {}
    for q, v in values.items():
        if v is None or not math.isfinite(v):
            continue
        own_q = q == "dR_at_lambda_max" and est is not None
        errors[q] = {"value": v, "error": est if own_q else None,
                     "method": method if own_q else None, "order": None, "limit": None,
                     "uncertainty": None, "nested": False,
                     "reason": (detail or {}).get("covers") if own_q else why}
    if detail is not None:
        detail = {**detail, "validation": why}
    return errors, est, method, detail


def _tellegen_gauge(net, law, sol, rho, gamma_s, h: float = 1e-6) -> float:
    """G = d(Ω/Ω0)/dλ at λ = 1 without a curve fit: by Tellegen's theorem
    dΩ/Ω = Σₑ wₑ dΩₑ/Ωₑ, so G = Σₑ wₑ fₑ'(1), the power-weighted mean of the links' (and
    contacts') own gauge factors (central difference of the law, step h)."""
    st = link_states(net.centres, net.radii, net.links)
    g_links = (law.link_factor(st, 1 + h, rho, gamma_s)
               - law.link_factor(st, 1 - h, rho, gamma_s)) / (2 * h)
    hh, r = _contacts(net)
    g_cont = (law.contact_factor(np.abs(hh) / r, 1 + h)
              - law.contact_factor(np.abs(hh) / r, 1 - h)) / (2 * h)
    return float(np.dot(sol.link_share, g_links) + np.dot(sol.contact_share, g_cont))


def _error_estimate(net, law, lams, sols, rho, gamma_s):
    if not lams:
        return None, None, {"reason": "no load step"}
    lam = lams[-1]
    dR = sols[-1].omega / sols[0].omega - 1.0
    if isinstance(law, AffineLaw):
        # both laws have f = 1 at λ = 1 and the same contacts: one more solve, at λ_max
        esh = solve_curve(net, _EshelbyLaw(), [lam], rho, gamma_s, reference=False)
        dR_e = esh[0].omega / sols[0].omega - 1.0
        return abs(dR - dR_e), "affine_vs_eshelby", {
            "quantity": "dR_at_lambda_max", "affine": dR, "eshelby": dR_e,
            "covers": "the spread of two idealised link laws (no calibration to propagate); "
                      "not the model error of affine centres (docs/network.md, validation)"}
    e = law.relative_error(lam)
    w = np.concatenate([sols[-1].link_share, sols[-1].contact_share])
    indep = e["rms"] * math.sqrt(float(np.sum(w * w)))
    return (1.0 + dR) * e["rms"], "law_fit_propagation", {
        "quantity": "dR_at_lambda_max", "law_rms": e["rms"], "law_max": e["max"],
        "correlated": (1.0 + dR) * e["rms"], "worst": (1.0 + dR) * e["max"],
        "independent": (1.0 + dR) * indep, "law_id": law.law_id,
        "covers": "the link law's fit to its calibration runs only; not the model error of "
                  "affine centres and isolated-pair calibration (docs/network.md, validation)"}


def _options(spec, law, method):
    return {"model": "network", "link_law": law.law_id, "kirchhoff": method,
            "centres": "affine (λ, λ^-1/2, λ^-1/2)"}


def _versions():
    import scipy
    out = {"lmee_hpc": __version__, "numpy": np.__version__, "scipy": scipy.__version__}
    try:
        import pyamg
        out["pyamg"] = pyamg.__version__
    except ImportError:  # pragma: no cover
        pass
    return out


def _memory() -> float:
    return peak_mb()
