"""Surface tension of the liquid-metal–elastomer interface (elastocapillarity).

Dimensionless like the rest of :mod:`lmee_hpc.physics` (lengths / R, stresses / μ), so the
interface tension γ_s enters as the elastocapillary number γ̂ = γ_s/(μR). The interface Γ₀ is
the set of tagged facets between liquid-metal and elastomer cells (``tags.INTERFACE``); its
deformed area element is da = J|F⁻ᵀN| dA = |cof F·N| dA (Nanson), and the interface energy

    Π_s(u) = γ̂ ∫_Γ₀ |cof F·N| dA

is added to the mechanics' potential. Its first variation is the capillary force (the Laplace
jump γ̂κ on the deformed interface, a line force γ̂ along the conormal where the interface ends
on a grip), its second variation the capillary stiffness; both come from UFL's derivative of
Π_s. cof F·N = (F t₁) × (F t₂) for tangents t₁ × t₂ = N depends only on the tangential
derivatives of the continuous displacement, so both cells of an interface facet give the same
value; the integrand is nevertheless taken from the elastomer cell, picked per facet by a cell
indicator (DOLFINx does not order the two sides of an interior facet by tag).

**Reference state** (:class:`Capillarity` ``preload``; the spec's
``material.capillary_reference``).

*Pre-loaded* (default): at λ = 1 the elastomer is stress-free in the cured shape and every LM
cluster c is at its Laplace pressure P⁰_c, the elastomer cured around droplets that were already
at their Laplace pressure. Spheres of radius r_i have 2γ̂/r_i; a cluster has one pressure, the
droplets' volume-weighted mean 2γ̂ Σ r_i²/Σ r_i³ (2γ̂ for droplets of radius R, whatever the
cluster's shape); the cylinder family has γ̂/r. On a sphere (or the cylinder) the capillary force
and P⁰ balance; elsewhere not: a sharp neck rim carries the line force of the two spheres'
tensions, a rounded neck's mean curvature differs from 2/R, unequal droplets in one cluster have
unequal Laplace pressures. What held the shape while the elastomer cured holds that imbalance;
here it is a dead *pre-load* f₀, the assembled vector of the capillary force minus the
pressures P⁰ at u = 0,

    f₀(v) = γ̂ ∫_Γ₀ (I − N⊗N) : ∇v dA − Σ_c P⁰_c ∫_{LM_c} div v dV,

kept on the displacement nodes whose interface facets do not all lie on one sphere (sharp neck
rims and the rings of rounded ones); on the nodes of a sphere i it is the continuum value
−(P⁰_c − 2γ̂/r_i) ∫ v·N dA, zero for equal droplets; elsewhere zero. Not pre-loaded, on purpose:

* the faceting of the spheres: the faceted sphere's discrete curvature differs from 2/r by
  O(h²) and it has mesh-scale tangential residues. Pre-loaded too, u = 0 would be an exact
  discrete equilibrium but not a critical point of the discrete capillary energy, whose tangent
  then has spurious negative directions (one at γ̂ = 10, 32 at γ̂ = 30 on a sphere at
  h = 0.3 R). Instead the λ = 1 equilibrium is solved for (:func:`settle`): the droplet relaxes
  by O(h²) to its discrete constant-curvature shape and P_c → P⁰_c;
* the end faces, where the interface pulls the grips (cuts through a longer composite): for
  droplets cut at right angles that pull is along x, on grip rows, and only enters the reaction,
  which is zeroed at λ = 1; a node-level pre-load there kept the cylinder's interface stress term
  4 % off under refinement.

A dead load does not turn with the surface: where the surface is not in capillary equilibrium
the tangent softens tangential motions by about γ̂|κ||κ − κ⁰|, and at strongly curved rims the
pre-loaded reference is unstable once γ̂ is not small against the rim's curvature (measured with
the default rims, ρ = 0.15 R: stable up to γ̂ = 0.3, not reached beyond γ̂ = 0.34).

*Relaxed*: no pre-load; at λ = 1 the interface tension reshapes the necks against the elastomer
(same continuation), and the LM pressures are what that equilibrium gives.

In either case the reaction of the λ = 1 state is the zero of the measured stress (a load cell
is tared): a residue of O(h²) for the pre-loaded droplets, the grips' capillary pull when
relaxed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import ufl
import dolfinx.fem.petsc  # noqa: F401  (registers fem.petsc)
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from .. import compat
from ..errors import ElementInverted, LinearSolverFailed, NewtonDiverged
from ..mesh import tags as T

#: LM cells per cluster and rank sampled to find the cluster's droplets (polydisperse scenes).
SAMPLE_CELLS = 32
#: a mesh node lies on a sphere (or the cylinder) if its distance misses the radius by less
#: than this, in R (gmsh puts surface nodes on the CAD surface to round-off)
ON_SURFACE_TOL = 1e-6


@dataclass(frozen=True)
class Capillarity:
    """Interface tension of one run, dimensionless (lengths in R).

    Attributes:
        tension: γ̂ = γ_s/(μR).
        pressures: reference (Laplace) pressure P⁰_c/μ of each LM cluster, in the order of the
            meshed scene's ``lm_clusters``.
        centres, radii: the droplets (spheres) whose facets carry no pre-load, (n, 3) and (n,).
        cylinder_radius: radius of the cylinder family's LM, else None.
        droplet_pressures: P⁰_c − 2γ̂/r_i per droplet: its cluster's pressure minus its own
            Laplace pressure (zeros for equal droplets), (n,).
        preload: apply the reference pre-load f₀ (the pre-loaded reference); False: relaxed.
    """

    tension: float
    pressures: tuple[float, ...]
    centres: np.ndarray
    radii: np.ndarray
    cylinder_radius: float | None = None
    droplet_pressures: np.ndarray | None = None
    preload: bool = True


def for_scene(scene, ms, tension: float, preload: bool = True) -> Capillarity:
    """The :class:`Capillarity` of a meshed scene (collective where droplet radii differ).

    P⁰_c = 2γ̂ Σ r_i²/Σ r_i³ over the cluster's droplets (radii in R); γ̂/r for the cylinder.
    """
    n = len(ms.lm_clusters)
    centres = np.asarray(scene.centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(scene.radii, dtype=float)
    if scene.cylinder_radius is not None:
        r = float(scene.cylinder_radius)
        return Capillarity(tension, (tension / r,) * n, centres, radii, r, preload=preload)
    if np.ptp(radii) <= 1e-12 * radii.max():
        return Capillarity(tension, (2.0 * tension / float(radii[0]),) * n, centres, radii,
                           droplet_pressures=np.zeros(len(radii)), preload=preload)
    members = cluster_droplets(ms, scene)
    pressures = tuple(2.0 * tension * float(np.sum(radii[m] ** 2) / np.sum(radii[m] ** 3))
                      for m in members)
    own = np.zeros(len(radii))
    for P0, m in zip(pressures, members):
        own[m] = P0 - 2.0 * tension / radii[m]
    return Capillarity(tension, pressures, centres, radii, droplet_pressures=own,
                       preload=preload)


def cluster_droplets(ms, scene) -> list[np.ndarray]:
    """Droplet indices of each LM cluster of ``ms`` (collective).

    The droplets form clusters through their overlap links; each LM cell tag is matched to the
    cluster whose droplets are nearest (signed distance |x − c_i| − r_i) to a sample of its
    cells' midpoints, by majority over ranks (cells in the rim ring of a rounded neck lie just
    outside the spheres, but nearest to the two droplets of their neck).
    """
    from dolfinx.mesh import compute_midpoints
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    centres = np.asarray(scene.centres, dtype=float)
    radii = np.asarray(scene.radii, dtype=float)
    n = len(radii)
    links = np.asarray(scene.links, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    ncomp, label = connected_components(graph, directed=False)
    mesh, tdim = ms.mesh, ms.mesh.topology.dim
    n_owned = mesh.topology.index_map(tdim).size_local
    votes = np.zeros((len(ms.lm_clusters), ncomp), dtype=np.int64)
    for k, tag in enumerate(ms.lm_clusters):
        cells = ms.cell_tags.find(tag)
        cells = cells[cells < n_owned][:SAMPLE_CELLS].astype(np.int32)
        if len(cells) == 0:
            continue
        mid = compute_midpoints(mesh, tdim, cells)
        gap = np.linalg.norm(mid[:, None, :] - centres[None, :, :], axis=2) - radii[None, :]
        np.add.at(votes[k], label[np.argmin(gap, axis=1)], 1)
    votes = ms.mesh.comm.allreduce(votes, op=MPI.SUM)
    return [np.flatnonzero(label == int(np.argmax(v))) for v in votes]


# ------------------------------------------------------------------------------------ forms

def _elastomer_indicator(ms) -> fem.Function:
    """DG0 function: 1 on elastomer cells, 0 on liquid metal (owners' values on ghosts)."""
    mesh = ms.mesh
    Q = compat.function_space(mesh, compat.element(mesh, "DG", 0))
    chi = fem.Function(Q)
    dof = compat.dofmap_array(Q.dofmap)[:, 0]
    chi.x.array[dof[ms.cell_tags.find(T.ELASTOMER)]] = 1.0
    chi.x.scatter_forward()
    return chi


def _elastomer_side(chi, expr):
    """An interface-facet integrand evaluated in the facet's elastomer cell."""
    return chi("+") * expr("+") + chi("-") * expr("-")


def area_density(u, N):
    """|cof F·N|: deformed area per reference area of a surface with unit normal N."""
    F = ufl.Identity(len(u)) + ufl.grad(u)
    a = ufl.cofac(F) * N
    return ufl.sqrt(ufl.inner(a, a))


def interface_measure(ms, metadata: dict | None = None):
    """The interior-facet measure of the LM–elastomer interface."""
    return ufl.Measure("dS", domain=ms.mesh, subdomain_data=ms.facet_tags,
                       metadata=metadata or {})(T.INTERFACE)


def interface_area(ms, u, metadata: dict | None = None):
    """UFL form of the deformed interface area ∫_Γ₀ |cof F·N| dA (reduced model, R²)."""
    chi = _elastomer_indicator(ms)
    N = ufl.FacetNormal(ms.mesh)
    return _elastomer_side(chi, area_density(u, N)) * interface_measure(ms, metadata)


class InterfaceTension:
    """The capillary terms of a :class:`~lmee_hpc.physics.mechanics.Mechanics` (collective).

    Attributes:
        residual: UFL form δΠ_s(u)[v], linear in the mixed test function.
        preload: the reference pre-load f₀ in the mechanics' dof layout (owned entries), or
            None without one; the residual is ``residual − preload``.
    """

    def __init__(self, cap: Capillarity, ms, W, w, test, lm_measures,
                 metadata: dict | None = None):
        self.cap = cap
        mesh = ms.mesh
        u = ufl.split(w)[0]
        v = ufl.split(test)[0]
        self._chi = _elastomer_indicator(ms)
        N = ufl.FacetNormal(mesh)
        dS = interface_measure(ms, metadata)
        self.fraction = 1.0  # of the tension currently applied (see scale)
        self._gamma = gamma = fem.Constant(mesh, compat.ScalarType(cap.tension))
        energy = gamma * _elastomer_side(self._chi, area_density(u, N)) * dS
        self.residual = ufl.derivative(energy, w, test)
        self.preload = None
        if not cap.preload:
            return
        gamma = fem.Constant(mesh, compat.ScalarType(cap.tension))  # the pre-load's own
        surface_div = ufl.div(v) - ufl.dot(N, ufl.dot(ufl.grad(v), N))
        f0 = gamma * _elastomer_side(self._chi, surface_div) * dS
        for P0, dx_c in zip(cap.pressures, lm_measures):
            f0 = f0 - fem.Constant(mesh, compat.ScalarType(P0)) * ufl.div(v) * dx_c
        force = _assembled(f0)
        nodes = interface_nodes(cap, ms, W)
        sphere = nodes.sphere >= 0
        if cap.droplet_pressures is not None and np.any(cap.droplet_pressures):
            flux = _assembled(sum((ufl.div(v) * dx_c for dx_c in lm_measures[1:]),
                                  ufl.div(v) * lm_measures[0]))
            on = nodes.rows[sphere]
            force.array[on] = -cap.droplet_pressures[nodes.sphere[sphere], None] * flux.array[on]
            flux.destroy()
        else:
            force.array[nodes.rows[sphere]] = 0.0
        force.array[nodes.rows[nodes.end_face]] = 0.0
        on_interface = force.array[nodes.rows].copy()
        force.array[:] = 0.0  # off the interface: grip faces' pressure (tared) and round-off
        force.array[nodes.rows] = on_interface
        self.preload = force

    def scale(self, fraction: float) -> None:
        """Apply ``fraction`` of the tension (and of the pre-load, which is proportional to it):
        the continuation of :func:`settle`."""
        self._gamma.value = fraction * self.cap.tension
        if self.preload is not None:
            self.preload.scale(fraction / self.fraction)
        self.fraction = fraction

    def destroy(self):
        if self.preload is not None:
            self.preload.destroy()


def _assembled(form) -> PETSc.Vec:
    vec = fem.petsc.assemble_vector(fem.form(form))
    vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    return vec


@dataclass
class InterfaceNodes:
    """Owned displacement nodes on the interface.

    Attributes:
        rows: (n, 3) rows of the node's x, y, z components in the mechanics' dof layout.
        sphere: (n,) the sphere all the node's interface facets lie on (the cylinder counts as
            sphere 0), or −1 (facets on several surfaces or none: sharp rims and rim rings).
        end_face: (n,) the node lies on x = 0 or x = L (where the interface meets a grip).
    """

    rows: np.ndarray
    sphere: np.ndarray
    end_face: np.ndarray


def interface_nodes(cap: Capillarity, ms, W) -> InterfaceNodes:
    """The interface's displacement nodes and what they lie on (collective).

    A node's facets are the interface facets in whose closure its dof lies (the support of
    its basis function on the interface); facets of other ranks are added through the dof
    scatter.
    """
    mesh = ms.mesh
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    mesh.topology.create_connectivity(tdim, tdim - 1)
    f2c = mesh.topology.connectivity(tdim - 1, tdim)
    c2f = mesh.topology.connectivity(tdim, tdim - 1)
    facets = ms.facet_tags.find(T.INTERFACE)
    facets = facets[facets < mesh.topology.index_map(tdim - 1).size_local]
    cells = f2c.array[f2c.offsets[facets]]
    local = np.argmax(c2f.array.reshape(-1, 4)[cells] == facets[:, None], axis=1)
    # a tet's facet i omits its vertex i (the first four geometry nodes are the vertices)
    corners = mesh.geometry.x[compat.geometry_nodes(mesh)[cells][:, :4]]
    keep = np.arange(4)[None, :] != local[:, None]
    surface = _surface_of(cap, corners[keep].reshape(-1, 3, 3))

    V, _ = W.sub(0).sub(0).collapse()
    layout = V.dofmap.dof_layout
    closure = np.array([layout.entity_closure_dofs(tdim - 1, i) for i in range(4)])
    dofs = compat.dofmap_array(V.dofmap)[cells[:, None], closure[local]]  # (facets, 6)
    on = np.repeat(surface >= 0, dofs.shape[1])
    ids = np.where(on, np.repeat(surface + 1.0, dofs.shape[1]), 0.0)
    # per dof: its facets, those on one sphere, Σ sphere id, Σ id² (all alike iff n·Σid² = (Σid)²)
    sums = np.zeros((len(V.tabulate_dof_coordinates()), 4))
    for k, value in enumerate((np.ones(len(on)), on.astype(float), ids, ids ** 2)):
        np.add.at(sums[:, k], dofs.ravel(), value)
    f = fem.Function(V)
    vec = compat.petsc_vec(f)
    for k in range(sums.shape[1]):
        f.x.array[:] = sums[:, k]
        vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        sums[:, k] = f.x.array
    owned = V.dofmap.index_map.size_local
    sel = np.flatnonzero(sums[:owned, 0] > 0)
    n_all, n_on, s1, s2 = sums[sel].T
    pure = (n_all == n_on) & (np.abs(s2 * n_on - s1 * s1) < 0.5)
    sphere = np.where(pure, np.rint(s1 / np.maximum(n_on, 1.0)) - 1, -1).astype(np.int64)
    xd = V.tabulate_dof_coordinates()[sel, 0]
    lo, hi = ms.box_lo[0], ms.box_hi[0]
    tol = 1e-8 * max(1.0, hi - lo)
    end_face = (np.abs(xd - lo) <= tol) | (np.abs(xd - hi) <= tol)
    rows = np.stack([np.asarray(W.sub(0).sub(i).collapse()[1])[sel] for i in range(3)], axis=1)
    return InterfaceNodes(rows=rows.astype(np.int32), sphere=sphere, end_face=end_face)


def _surface_of(cap: Capillarity, x: np.ndarray) -> np.ndarray:
    """Per facet (x: (facets, 3 nodes, 3)): the one sphere all its nodes lie on, else −1; the
    cylinder is sphere 0."""
    if len(x) == 0:
        return np.zeros(0, dtype=np.int64)
    if cap.cylinder_radius is not None:
        rho = np.linalg.norm(x[:, :, 1:], axis=2)
        on = np.all(np.abs(rho - cap.cylinder_radius) < ON_SURFACE_TOL, axis=1)
        return np.where(on, 0, -1)
    from scipy.spatial import cKDTree

    centres, radii = cap.centres, cap.radii
    k = min(8, len(radii))
    _, near = cKDTree(centres).query(x.mean(axis=1), k=k)
    near = np.asarray(near).reshape(len(x), k)
    d = np.linalg.norm(x[:, None, :, :] - centres[near][:, :, None, :], axis=3)
    on = np.all(np.abs(d - radii[near][:, :, None]) < ON_SURFACE_TOL, axis=2)
    one = on.sum(axis=1) == 1
    return np.where(one, near[np.arange(len(x)), np.argmax(on, axis=1)], -1)


# ------------------------------------------------------------------------- reference state

#: the continuation of :func:`settle` starts with γ̂ ≤ this
SETTLE_START = 0.1
#: growth of the tension per converged continuation step, and the smallest growth (or,
#: before any step converged, the smallest start) before :func:`settle` gives up
SETTLE_GROWTH, SETTLE_MIN_GROWTH, SETTLE_MIN_START = 4.0, 1.1, 1e-3


def settle(mech, check=None) -> dict:
    """Solve the λ = 1 equilibrium under surface tension and accept it as the reference
    (collective). Returns the Newton iterations, the LM pressures (/μ) and the reference's
    reaction (μR², reduced model): the discretisation residue the measured stress is zeroed by.

    The unrelaxed faceted interface is not a critical point of the capillary energy, and
    from γ̂ ≈ 10 on its tangent is indefinite, so Newton started there at full tension can
    step into inverted cells (measured at γ̂ = 100, h = 0.3 R). The tension is therefore
    applied by continuation: γ̂ ≤ :data:`SETTLE_START` first, then ×:data:`SETTLE_GROWTH` per
    converged step (the relaxed shape hardly depends on γ̂ once capillarity dominates), the
    growth cut to its square root after a failure.

    ``check``, if given, is called before every continuation step (see
    :func:`lmee_hpc.physics.stepping.advance`).

    Raises:
        NewtonDiverged, LinearSolverFailed, ElementInverted: classified, at λ = 1.
    """
    t0 = time.perf_counter()
    cap = mech.capillarity
    mech.set_stretch(1.0)
    done = 0.0
    fraction = min(1.0, SETTLE_START / cap.cap.tension)
    growth = SETTLE_GROWTH
    iterations = 0
    try:
        while True:
            if check is not None:
                check()
            mech.restore()  # the last accepted (relaxed) state
            mech.set_lm_pressures([fraction * P0 for P0 in cap.cap.pressures])
            cap.scale(fraction)
            out = mech.newton()
            iterations += out.iterations
            if out.converged and mech.min_det_f() > 0.0:
                mech.accept()
                done = fraction
                if fraction == 1.0:
                    break
                fraction = min(1.0, fraction * growth)
                continue
            if done == 0.0:  # not even the first step: start lower
                fraction *= 0.25
                if fraction * cap.cap.tension < SETTLE_MIN_START:
                    _settle_failed(out, 0.0)
                continue
            growth = growth ** 0.5
            if growth < SETTLE_MIN_GROWTH:
                mech.restore()  # the last converged state: where is it squeezed most?
                _settle_failed(out, done * cap.cap.tension, mech.fold_site())
            fraction = min(1.0, done * growth)
    finally:
        mech.timings["settle"] = mech.timings.get("settle", 0.0) + time.perf_counter() - t0
    return {"newton_iterations": iterations, "reaction": mech.reaction(),
            "lm_pressure": [c["pressure"] for c in mech.lm_state()]}


def _settle_failed(out, reached: float, site: dict | None = None):
    """Raise the classified failure of the reference state. ``site``: the most compressed
    cell of the last converged state of the continuation (:meth:`Mechanics.fold_site`), said
    in the message and kept as ``fold_site`` (the pipeline adds the nearest neck)."""
    where = (f"λ = 1, surface tension γ_s/(μR) = {reached:.3g} reached" if reached > 0
             else "λ = 1")
    extra, context = "", {}
    if site is not None and site.get("at") is not None:
        at = ", ".join(f"{c + 0.0:.3f}" for c in site["at"])
        extra = (f"; in the last converged state the most compressed cell, det F = "
                 f"{site['det_f']:.3g}, is in the {site['phase']} at ({at}) R of the reference")
        context["fold_site"] = site
    if out.reason == "linear_solver":
        raise LinearSolverFailed(f"the linear solver failed on the reference state under "
                                 f"surface tension ({where}){extra}", lam=1.0, **context)
    if out.converged:
        raise ElementInverted(f"det F ≤ 0 in the reference state under surface tension "
                              f"({where}){extra}", lam=1.0, **context)
    last = ("a non-finite residual" if out.reason == "nan"
            else f"{out.reason}, residual {out.residual:.3g}")
    raise NewtonDiverged(f"the reference state under surface tension did not converge "
                         f"({where}; last step: {last}){extra}", lam=1.0, reason=out.reason,
                         **context)
