"""Surface tension of the liquid-metal–elastomer interface against known answers.

Elastocapillary number γ̂ = γ_s/(μR); lengths in R, stresses in μ. The exact answers used:

* a droplet of radius R at rest: LM pressure 2γ̂ (Laplace), no displacement;
* a straight LM cylinder of radius r under uniaxial stretch λ: the homogeneous field stays exact
  (ΔΩ/Ω0 = λ² − 1), the LM pressure is γ̂√λ/r (Laplace, radius r/√λ), and the capillary part of
  the nominal stress is −γ̂πr(1 − λ^(−1/2))/A₀ (the cut through the composite carries
  2πργ̂ − πρ²P = πργ̂, ρ = r/√λ, measured from λ = 1);
* a dilute droplet at small strain ε in an incompressible matrix (the Style et al. 2015
  elastocapillary Eshelby problem in its ν = 1/2 limit, derived in docs/surface-tension.md):
  pole displacement ζ/ε = (5/3)/(1 + 5γ̂/6) and composite modulus
  E_c/E = 1 − φ·(5/3)(1 − γ̂/2)/(1 + 5γ̂/6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import ufl
from mpi4py import MPI

from lmee_hpc.errors import LmeeError
from lmee_hpc.pipeline import run_scene

from .scenes import spec

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def droplet_scene(half: float, centres=((0.0, 0.0, 0.0),), radii=(1.0,)):
    """Droplets inside a box [0, 2·half] × [−half, half]² (centres relative to its middle),
    quarter-meshed; none touches a face."""
    from lmee_hpc.geometry.scene import Scene

    c = np.asarray(centres, dtype=float) + np.array([half, 0.0, 0.0])
    mirror = ("y", "z") if np.all(c[:, 1:] == 0.0) else ()
    return Scene(family="custom", centres=c, radii=np.asarray(radii, dtype=float),
                 box_lo=np.array([0.0, -half, -half]), box_hi=np.array([2 * half, half, half]),
                 mirror=mirror)


def mesh_of(scene, h, comm=MPI.COMM_WORLD):
    """The scene meshed with the default neck rims (ρ = 0.15 R where a neck can have it)."""
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.spec.scene import MeshOptions

    return build_mesh(scene, MeshOptions(h=h, h_far=1.0), comm)


def settled(ms, scene, tension, lm_model="fluid_cavity"):
    from lmee_hpc.physics import capillarity as cap
    from lmee_hpc.physics.mechanics import Mechanics

    mech = Mechanics(ms, lm_model=lm_model, capillarity=cap.for_scene(scene, ms, tension))
    ref = cap.settle(mech)
    return mech, ref


def max_displacement(mech) -> float:
    _, to_W = mech.W.sub(0).collapse()
    u = mech.w.x.array[np.asarray(to_W)]
    return mech.comm.allreduce(float(np.max(np.abs(u))) if len(u) else 0.0, op=MPI.MAX)


def order(errors, hs) -> float:
    return math.log(errors[-2] / errors[-1]) / math.log(hs[-2] / hs[-1])


def test_droplet_at_rest_has_the_laplace_pressure_under_refinement():
    """λ = 1, γ̂ = 1: the pre-load of a lone droplet is zero (its facets all lie on its
    sphere), so its rest state is solved for. The faceted sphere's discrete curvature exceeds
    2/R by O(h²): P → 2γ̂ and u → 0 at second order. Measured (h = 0.4, 0.3, 0.2 R):
    P/2γ̂ − 1 = 1.66e-2, 1.00e-2, 5.0e-3 (order 1.7); max|u| = 1.6e-2, 1.0e-2, 5.2e-3 R;
    interface area 4π(1 − 3.5 %, 2.1 %, 1.05 %). Asserted: order ≥ 1.5 for both, and the finest
    within 0.6 % / 0.006 R. The reaction of the rest state on the grips is a discretisation
    residue (1.4e-3, 8.3e-4, 1.5e-4 μR² on Debian 12's meshes, against the 1.57 μR² the interface
    carries across a quarter equator): asserted below 1e-3 on the finest mesh and falling.
    """
    from dolfinx import fem

    from lmee_hpc.physics.capillarity import interface_area
    from lmee_hpc.physics.dofs import assemble

    scene = droplet_scene(2.0)
    hs, dp, du, react = (0.4, 0.3, 0.2), [], [], []
    for h in hs:
        ms = mesh_of(scene, h)
        mech, ref = settled(ms, scene, 1.0)
        assert mech.capillarity.preload.norm() == 0.0
        dp.append(abs(ref["lm_pressure"][0] / 2.0 - 1.0))
        du.append(max_displacement(mech))
        area = 4 * assemble(ms.mesh.comm, fem.form(interface_area(ms, mech.u)))
        assert abs(area / (4 * math.pi) - 1.0) < 0.05
        react.append(abs(ref["reaction"]))
        mech.destroy()
    assert order(dp, hs) >= 1.5 and order(du, hs) >= 1.5, (dp, du)
    assert dp[-1] < 6e-3 and du[-1] < 6e-3, (dp, du)
    assert react[-1] < 1e-3 and react[-1] < react[0], react


@pytest.mark.mpi
def test_interface_term_is_the_same_on_one_and_all_ranks():
    """The interior-facet integrals and the dof classification of the pre-load are partition
    independent: the rest state of a droplet (γ̂ = 1) and of a k = 1.7 pair with its pre-loaded
    neck, on COMM_WORLD and on each rank alone (same gmsh mesh), agree to 1e-9."""
    pair = droplet_scene(2.5, centres=((-0.85, 0.0, 0.0), (0.85, 0.0, 0.0)), radii=(1.0, 1.0))
    from lmee_hpc.geometry.graph import overlap_links
    pair = type(pair)(**{**vars(pair), "links": overlap_links(pair.centres, pair.radii)})
    for scene in (droplet_scene(2.0), pair):
        values = []
        for comm in (MPI.COMM_WORLD, MPI.COMM_SELF):
            ms = mesh_of(scene, 0.5, comm)
            if scene is pair:
                assert [r.rho for r in ms.rims] == [0.15]
            mech, ref = settled(ms, scene, 1.0 if scene is not pair else 0.1)
            values.append((ref["lm_pressure"][0], ref["reaction"], mech.capillarity.preload.norm(),
                           max_displacement(mech)))
            mech.destroy()
        np.testing.assert_allclose(values[0], values[1], rtol=1e-9, atol=1e-12)


def test_cylinder_stays_homogeneous_and_its_stress_picks_up_the_interface_term():
    """r = 0.5 R, L = 1.5 R, γ̂ = 0.2 (γ̂/ρ ≤ 0.6: far from the long-wave capillary
    instability of a liquid thread in an incompressible matrix, γ_s/(μρ) = 2), λ = 1.5, 2.

    ΔΩ/Ω0 = λ² − 1 to 1e-4 (C1's tolerance); the capillary stress term (same mesh, γ̂ = 0.2
    minus 0) and the LM pressure converge to their exact values (the polygonal section's
    perimeter and area are O(h²) short of the circle's): measured worst errors over λ of the
    stress term 1.57 %, 0.52 % and of the pressure 1.01 %, 0.35 % at h = 0.25, 0.125 R
    (order 1.6). Asserted: the error shrinks by more than 2 per halving of h, and is below
    1 % (stress) and 0.5 % (pressure) at h = 0.125 R.
    """
    r, L, g = 0.5, 1.5, 0.2
    A0 = (2 * (r + 3.0)) ** 2
    err_S, err_P = [], []
    for h in (0.25, 0.125):
        runs = {}
        for tension in (0.0, g):
            runs[tension] = run_scene(spec(
                {"family": "cylinder", "r": r, "length": L, "radius": 1.0}, lambda_max=2.0,
                steps=2, h=h, material={"mu": 1.0, "surface_tension": tension}))
        assert runs[g].elastocapillary_number == pytest.approx(g)
        assert runs[g].checks["capillary_reference"]["negative_modes"] == 0
        es, ep = [], []
        for s0, s1 in zip(runs[0.0].steps, runs[g].steps):
            for s in (s0, s1):
                assert abs(s.dR - (s.lam ** 2 - 1)) <= 1e-4 * (s.lam ** 2 - 1), (h, s.lam, s.dR)
            exact = -g * math.pi * r * (1 - s0.lam ** -0.5) / A0
            es.append(abs((s1.stress_dimless - s0.stress_dimless) / exact - 1))
            ep.append(abs(s1.lm_pressure[0] / (g * math.sqrt(s1.lam) / r) - 1))
        err_S.append(max(es))
        err_P.append(max(ep))
    assert err_S[1] < 0.5 * err_S[0] and err_S[1] < 1e-2, (err_S, err_P)
    assert err_P[1] < 0.5 * err_P[0] and err_P[1] < 5e-3, (err_S, err_P)


def _strain_a_droplet(ms, scene, tension, lm_model="fluid_cavity", eps=1e-3):
    """(ζ/ε, composite modulus E_c/E) of a droplet at axial strain ε from its rest state."""
    from dolfinx import fem

    from lmee_hpc.physics.dofs import assemble
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance

    if tension > 0:
        mech, ref = settled(ms, scene, tension, lm_model)
    else:
        mech, ref = Mechanics(ms, lm_model=lm_model), {"reaction": 0.0}
    comm, tag = ms.mesh.comm, ms.lm_clusters[0]
    dx = ufl.Measure("dx", domain=ms.mesh, subdomain_data=ms.cell_tags)
    X = ufl.SpatialCoordinate(ms.mesh)

    def moment():
        """∫ (x₁² − (x₂² + x₃²)/2) dv over the deformed droplet about its centroid, and v."""
        x = X + mech.u
        J = ufl.det(ufl.Identity(3) + ufl.grad(mech.u))
        v = assemble(comm, fem.form(J * dx(tag)))
        c = assemble(comm, fem.form(x[0] * J * dx(tag))) / v
        q = (x[0] - c) ** 2 - 0.5 * (x[1] ** 2 + x[2] ** 2)
        return assemble(comm, fem.form(q * J * dx(tag))), v

    q0, _ = moment()
    advance(mech, 1.0, 1.0 + eps, [1.0], min_increment=1e-6, max_cutbacks=4)
    q1, v = moment()
    # a spheroid r = R(1 + (ζ/R)P₂(cos θ)) has ∫ r²P₂ dv = (4π/5)ζ R⁴ = (3/5)ζ v R to first order
    zeta = 5.0 * (q1 - q0) / (3.0 * v)
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))
    modulus = (mech.reaction() - ref["reaction"]) / area / (3.0 * eps)
    mech.destroy()
    return zeta / eps, modulus


def test_dilute_droplet_against_the_elastocapillary_eshelby_solution():
    """φ = 1.5 % droplet in a box of 6.4 R, h = 0.3 R, ε = 1e-3, γ̂ = 0, 0.1, 1, 10.

    Shape: ζ/ε against (5/3)/(1 + 5γ̂/6) within 3 % (C3's tolerance; measured 0.971–0.975 of
    it for every γ̂, the same finite-box/mesh bias as γ̂ = 0). Stiffness: c = (1 − E_c/E)/φ
    against (5/3)(1 − γ̂/2)/(1 + 5γ̂/6): measured c − c_theory = +0.042, +0.044, +0.050,
    +0.049 (a common bias of the finite box); asserted |c − c_th| < 0.1, and the change from
    γ̂ = 0, c(γ̂) − c(0), within 0.02 of theory (measured within 0.008): the droplets turn from
    softening to stiffening at γ̂ = 2 (Style et al.'s R = 3L/2 with L = γ_s/E, E = 3μ).
    """
    scene = droplet_scene(3.2)
    ms = mesh_of(scene, 0.3)
    from lmee_hpc.mesh.build import cell_volumes
    vols = cell_volumes(ms)
    phi = vols[ms.lm_clusters[0]] / sum(vols.values())
    c = {}
    for g in (0.0, 0.1, 1.0, 10.0):
        ratio, modulus = _strain_a_droplet(ms, scene, g)
        D = 1.0 + 5.0 * g / 6.0
        assert ratio == pytest.approx((5 / 3) / D, rel=0.03), g
        c[g] = (1.0 - modulus) / phi
        assert abs(c[g] - (5 / 3) * (1 - g / 2) / D) < 0.1, (g, c[g])
    for g in (0.1, 1.0, 10.0):
        theory = (5 / 3) * ((1 - g / 2) / (1 + 5 * g / 6) - 1)
        assert abs((c[g] - c[0.0]) - theory) < 0.02, (g, c)


def test_soft_solid_model_gives_the_same_capillary_droplet():
    """Both LM models carry the interface term: at γ̂ = 10 the soft solid (ε = 1e-4) and the
    fluid cavity give the same rest pressure, shape and stiffness (measured to 4 digits;
    asserted 1e-3)."""
    scene = droplet_scene(3.2)
    ms = mesh_of(scene, 0.4)
    out = {}
    for model in ("fluid_cavity", "soft_solid"):
        mech, ref = settled(ms, scene, 10.0, model)
        p0 = ref["lm_pressure"][0]
        mech.destroy()
        out[model] = (p0, *_strain_a_droplet(ms, scene, 10.0, model))
    np.testing.assert_allclose(out["soft_solid"], out["fluid_cavity"], rtol=1e-3)


def test_extreme_tensions_converge_or_fail_classified():
    """γ̂ = 1e-3 is γ̂ = 0 to first order (shape and stiffness within 1e-3 relative); γ̂ = 1e3
    makes the droplet a slip sphere that stays round (ζ/ε = 0.002; measured 0.960 of theory
    against the mesh's 0.956 at γ̂ = 0, asserted within 2 % of it): the continuation of the rest
    state copes. A neck pre-loaded at γ̂ = 1e3 (default rim, ρ = 0.15 R) cannot hold: the run
    ends with a classified failure, never a NaN (measured: NEWTON_DIVERGED once the
    continuation has reached γ̂ = 0.34), and the message points to the relaxed reference."""
    scene = droplet_scene(3.2)
    ms = mesh_of(scene, 0.4)
    base = _strain_a_droplet(ms, scene, 0.0)
    small = _strain_a_droplet(ms, scene, 1e-3)
    np.testing.assert_allclose(small, base, rtol=1e-3)
    ratio, _ = _strain_a_droplet(ms, scene, 1e3)
    # against theory, relative to this mesh's own bias at γ̂ = 0 (0.96 of 5/3 at h = 0.4 R)
    assert ratio / ((5 / 3) / (1 + 5e3 / 6)) == pytest.approx(base[0] / (5 / 3), rel=0.02)
    pair = spec({"family": "linear", "n": 1, "k": 1.7, "radius": 1.0}, lambda_max=1.1, steps=1,
                h=0.5, material={"mu": 1.0, "surface_tension": 1e3})
    with pytest.raises(LmeeError) as failed:
        run_scene(pair)
    assert failed.value.failure_class in ("NEWTON_DIVERGED", "ELEMENT_INVERTED",
                                          "LINEAR_SOLVER_FAILED"), failed.value
    assert "capillary_reference: relaxed" in failed.value.message


def test_cluster_pressures_follow_their_droplets():
    """Two separate droplets of radius 1 and 0.6 R are two clusters with Laplace pressures 2γ̂
    and 2γ̂/0.6; a pair of radii 1 and 0.8 R is one cluster at 2γ̂ Σr²/Σr³ (the droplets'
    volume-weighted mean)."""
    from lmee_hpc.geometry.graph import overlap_links
    from lmee_hpc.physics import capillarity as cap

    two = droplet_scene(3.0, centres=((-1.5, 0.0, 0.0), (1.5, 0.0, 0.0)), radii=(1.0, 0.6))
    ms = mesh_of(two, 0.5)
    got = cap.for_scene(two, ms, 0.5).pressures
    members = cap.cluster_droplets(ms, two)
    expected = [1.0 / two.radii[m[0]] for m in members]
    assert sorted(len(m) for m in members) == [1, 1]
    np.testing.assert_allclose(got, expected, rtol=1e-12)

    pair = droplet_scene(3.0, centres=((-0.8, 0.0, 0.0), (0.75, 0.0, 0.0)), radii=(1.0, 0.8))
    pair = type(pair)(**{**vars(pair), "links": overlap_links(pair.centres, pair.radii)})
    ms = mesh_of(pair, 0.5)
    r = pair.radii
    assert cap.for_scene(pair, ms, 0.5).pressures == pytest.approx(
        (float(np.sum(r ** 2) / np.sum(r ** 3)),), rel=1e-12)


def test_relaxed_reference_lets_a_neck_fill_in():
    """``capillary_reference: relaxed``: no pre-load, so at λ = 1 the tension reshapes the
    rounded neck of a k = 1.7 pair (default rim ρ = 0.15 R, γ̂ = 0.1) against the elastomer. The
    tension does work: the interface shrinks by 1.79 % from the cured shape, against 0.31 % for
    the pre-loaded reference, where only the spheres' faceting relaxes (h = 0.4 R); the strained
    elastomer carries part of the Laplace pressure (P = 0.79·2γ̂, pre-loaded 1.001·2γ̂); both
    states are stable. Asserted: more than 3× the pre-loaded area change, P within (0.5, 0.95)
    of 2γ̂ (pre-loaded within 2 % of it), no negative modes."""
    from dolfinx import fem

    from lmee_hpc.geometry.graph import overlap_links
    from lmee_hpc.physics import capillarity as cap
    from lmee_hpc.physics.dofs import assemble
    from lmee_hpc.physics.mechanics import Mechanics

    pair = droplet_scene(2.5, centres=((-0.85, 0.0, 0.0), (0.85, 0.0, 0.0)), radii=(1.0, 1.0))
    pair = type(pair)(**{**vars(pair), "links": overlap_links(pair.centres, pair.radii)})
    ms = mesh_of(pair, 0.4)
    assert [r.rho for r in ms.rims] == [0.15]
    out = {}
    for preload in (True, False):
        mech = Mechanics(ms, capillarity=cap.for_scene(pair, ms, 0.1, preload=preload))
        area = fem.form(cap.interface_area(ms, mech.u))
        cured = assemble(ms.mesh.comm, area)
        ref = cap.settle(mech)
        out[preload] = (assemble(ms.mesh.comm, area) / cured - 1.0, ref["lm_pressure"][0] / 0.2,
                        mech.negative_modes())
        mech.destroy()
    (a_pre, p_pre, n_pre), (a_rel, p_rel, n_rel) = out[True], out[False]
    assert a_rel < 3.0 * a_pre < 0.0, out
    assert 0.5 < p_rel < 0.95 and abs(p_pre - 1.0) < 0.02, out
    assert n_pre == 0 and n_rel == 0, out


def test_sharp_rims_under_tension_are_a_warning():
    """A sharp neck (``neck_fillet: 0``) under surface tension carries the line force of the two
    spheres' tensions, whose elastic displacement grows like the log of the rim cells' size:
    the run says so. Pre-loaded at γ̂ = 0.1 its reference is also unstable (measured: 6
    negative modes at h = 0.4 R), which is a warning too, not a failure."""
    r = run_scene(spec({"family": "linear", "n": 1, "k": 1.7, "radius": 1.0}, lambda_max=1.05,
                       steps=1, h=0.5, material={"mu": 1.0, "surface_tension": 0.1},
                       mesh={"neck_fillet": 0.0}))
    assert [n["rho"] for n in r.neck_rims] == [0.0]
    assert any("sharp neck rim" in w and "mesh.neck_fillet" in w for w in r.warnings), r.warnings
    assert all(math.isfinite(s.dR) for s in r.steps)


def test_a_reference_that_does_not_settle_says_where_it_is_squeezed():
    """The failure of the reference state under surface tension names the most compressed cell
    of the last converged state of the continuation (measured on the paper's γ = 0.68 horseshoe
    at γ_s/(μR) = 10, relaxed: det F = 0.125 in the elastomer 0.11 R from the neck circle of
    droplets 0 and 1, where the continuation stopped at 1.13) and keeps it as ``fold_site``."""
    from types import SimpleNamespace

    from lmee_hpc.errors import NewtonDiverged
    from lmee_hpc.physics.capillarity import _settle_failed

    out = SimpleNamespace(reason="nan", converged=False, residual=float("nan"))
    site = {"det_f": 0.125, "at": [0.569, -0.079, 0.453], "phase": "elastomer"}
    with pytest.raises(NewtonDiverged) as err:
        _settle_failed(out, 1.13, site)
    msg = err.value.message
    assert "γ_s/(μR) = 1.13 reached" in msg and "a non-finite residual" in msg
    assert "det F = 0.125, is in the elastomer at (0.569, -0.079, 0.453) R" in msg
    assert err.value.context["fold_site"] is site
