"""The checks C1–C9 every result must pass (docs/theory/checks.md), on test-sized meshes. Tests
marked ``mpi`` also run under ``mpirun -n 2``.

Tolerances are stated next to each check with the reason for them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from lmee_hpc.pipeline import run_scene

from .scenes import block_scene, spec, zigzag_voxel_scene

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.mark.mpi
def test_c1_cylinder_follows_pouillet_to_lambda_3():
    """C1: a straight LM cylinder gives ΔΩ/Ω0 = λ² − 1 to 1e-4 up to λ = 3, and G = 2.

    The homogeneous stretch is not exactly representable here only because the faceted interface
    has facets tilted against x (the traction jump σ_xx n_x then is not zero); measured
    ~2e-5 at h = 0.5 R, inside DESIGN's 1e-4.
    """
    r = run_scene(spec({"family": "cylinder", "r": 0.5, "length": 6.0}, lambda_max=3.0,
                       steps=4, h=0.5))
    for s in r.steps:
        exact = s.lam ** 2 - 1.0
        assert abs(s.dR - exact) <= 1e-4 * exact, (s.lam, s.dR)
    assert r.gauge_factor == pytest.approx(2.0, rel=1e-4)
    assert r.symmetry == ["y", "z"]
    assert r.checks["max_lm_volume_change"] < 1e-8  # fluid cavity keeps its volume exactly


@pytest.mark.mpi
def test_c2_homogeneous_block_nominal_stress():
    """C2: no LM; nominal stress μ(λ − λ⁻²) to 1e-6 (P2 reproduces the homogeneous field
    exactly; the residual is converged to 1e-9 relative)."""
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance

    ms = block_scene(MPI.COMM_WORLD)
    mech = Mechanics(ms, rtol=1e-11, atol=1e-13)
    area = float(np.prod((ms.box_hi - ms.box_lo)[1:]))
    history = [1.0]
    for lam in (1.25, 1.5, 2.0):
        advance(mech, history[-1], lam, history, min_increment=1e-4, max_cutbacks=8)
        stress = mech.reaction() / area
        assert stress == pytest.approx(lam - lam ** -2, rel=1e-6)
        assert mech.min_det_f() == pytest.approx(1.0, abs=1e-8)
    mech.destroy()


def test_c3_dilute_droplet_eshelby_strain_ratio():
    """C3: a single liquid droplet (φ = 1.6 %) at small strain strains 5/3 times the applied
    strain (Eshelby, incompressible matrix, zero-shear inclusion), within DESIGN's 3 %."""
    import ufl
    from dolfinx import fem

    from lmee_hpc.geometry.scene import Scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.physics.dofs import assemble
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance
    from lmee_hpc.spec.scene import MeshOptions

    half = 3.2
    scene = Scene(family="custom", centres=np.array([[half, 0.0, 0.0]]), radii=np.ones(1),
                  box_lo=np.array([0.0, -half, -half]), box_hi=np.array([2 * half, half, half]),
                  mirror=("y", "z"))
    ms = build_mesh(scene, MeshOptions(h=0.3, h_far=1.0), MPI.COMM_WORLD)
    mech = Mechanics(ms)
    eps = 1e-3
    advance(mech, 1.0, 1.0 + eps, [1.0], min_increment=1e-6, max_cutbacks=4)
    dx = ufl.Measure("dx", domain=ms.mesh, subdomain_data=ms.cell_tags)
    tag = ms.lm_clusters[0]
    strain = assemble(ms.mesh.comm, fem.form(mech.u[0].dx(0) * dx(tag)))
    volume = assemble(ms.mesh.comm, fem.form(fem.Constant(ms.mesh, 1.0) * dx(tag)))
    assert (strain / volume) / eps == pytest.approx(5.0 / 3.0, rel=0.03)
    mech.destroy()


def test_c5_cylinder_resistance_and_constriction():
    """C5: Ω0 of a straight cylinder is L/(σπr²) (within the 2 % the meshed polygonal section
    loses at h = 0.15 R, r = 0.5 R); as two half-spheres approach tangency (k = 1.95 → 1.99) the
    resistance grows like the Holm constriction 1/(2σa): the change in Ω matches the change in
    1/(2σa) within 5 % (the bodies' share changes little). The Holm law is that of a sharp
    contact, so these necks keep the sharp union of spheres (``neck_fillet: 0``): a rim of
    0.15 R would widen a 0.1 R neck into a different constriction."""
    r = run_scene(spec({"family": "cylinder", "r": 0.5, "length": 3.0}, lambda_max=1.0, h=0.15))
    exact = 3.0 / (math.pi * 0.25)
    assert r.omega0_dimless == pytest.approx(exact, rel=0.02)
    assert r.dofs["mechanics"] == 0  # λ_max = 1: no mechanics at all
    omegas, holm = [], []
    for k in (1.95, 1.99):
        res = run_scene(spec({"family": "linear", "n": 1, "k": k}, lambda_max=1.0, h=0.4,
                             mesh={"neck_fillet": 0.0}))
        omegas.append(res.omega0_dimless)
        holm.append(1.0 / (2.0 * math.sqrt(1.0 - k * k / 4.0)))
    assert (omegas[1] - omegas[0]) / (holm[1] - holm[0]) == pytest.approx(1.0, abs=0.05)


def test_c6_soft_solid_converges_in_epsilon_to_the_fluid():
    """C6: soft-solid LM, ΔΩ/Ω0 changes < 0.5 % from ε = 1e-3 to 1e-5; and the soft solid at
    ε = 1e-5 agrees with the independent fluid-cavity discretisation within 1 %. Stretch λ = 1.3
    (not DESIGN's 2: the soft solid's near-zero shear lets the LM mesh distort beyond ~1.6)."""
    geo = {"family": "linear", "n": 1, "k": 1.7}
    dR = {}
    for eps in (1e-3, 1e-5):
        r = run_scene(spec(geo, lambda_max=1.3, steps=3, h=0.5,
                           material={"lm_model": "soft_solid", "lm_ratio": eps}))
        dR[eps] = r.dR_at_lambda_max
    cavity = run_scene(spec(geo, lambda_max=1.3, steps=3, h=0.5)).dR_at_lambda_max
    assert abs(dR[1e-5] - dR[1e-3]) <= 0.005 * abs(dR[1e-5])
    assert dR[1e-5] == pytest.approx(cavity, rel=0.01)


@pytest.mark.mpi
def test_c8_same_numbers_on_one_and_all_ranks():
    """C8: the same mesh solved on COMM_SELF (rank 0) and on COMM_WORLD gives Ω0 and ΔΩ/Ω0
    equal to 1e-6 (only the partition and the order of sums differ)."""
    s = spec({"family": "linear", "n": 1, "k": 1.7}, lambda_max=1.2, steps=2, h=0.6)
    world = run_scene(s, MPI.COMM_WORLD)
    comm = MPI.COMM_WORLD
    ref = None
    if comm.rank == 0:
        r = run_scene(s, MPI.COMM_SELF)
        ref = (r.omega0_dimless, [st.dR for st in r.steps])
    ref = comm.bcast(ref, root=0)
    assert world.omega0_dimless == pytest.approx(ref[0], rel=1e-6)
    assert [st.dR for st in world.steps] == pytest.approx(ref[1], rel=1e-6)
    assert world.ranks == comm.size


#: C9 reference, measured on Debian 12 (DOLFINx 0.5.2, PETSc 3.18, MUMPS 5.5) on the gmsh-free
#: zig-zag scene: Ω̂0, then (Ω̂, reaction, LM pressure) at λ = 1.15 and 1.3, dimensionless.
C9_REFERENCE = {"omega0": 6.952601641897123,
                1.15: (8.88661604353742, 3.091375668806613, -0.008637816383401211),
                1.3: (11.059988906006122, 5.566948433246834, -0.013166528264287412)}


@pytest.mark.mpi
def test_c9_release_invariance_on_a_mesher_free_scene():
    """C9 (and C8 on the same mesh): the zig-zag LM bar meshed by DOLFINx alone gives the
    numbers pinned on Debian 12 on every release and rank count, to 1e-6 relative. The mesh is
    identical, so only floating-point summation order and the PETSc/MUMPS/hypre versions differ;
    Newton (rtol 1e-9) and CG (rtol 1e-10) tolerances put the expected spread near 1e-9, and 1e-6
    is DESIGN's bar for C8. The LM pressure is small (≈ −0.01 μ), so it gets an absolute
    tolerance of 1e-8 μ."""
    from lmee_hpc.physics.electrostatics import Electrostatics
    from lmee_hpc.physics.mechanics import Mechanics
    from lmee_hpc.physics.stepping import advance

    ms = zigzag_voxel_scene(MPI.COMM_WORLD)
    mech = Mechanics(ms)
    es = Electrostatics(ms, mech)
    assert es.resistance() == pytest.approx(C9_REFERENCE["omega0"], rel=1e-6)
    history = [1.0]
    for lam in (1.15, 1.3):
        advance(mech, history[-1], lam, history, min_increment=1e-4, max_cutbacks=8)
        omega, force, pressure = C9_REFERENCE[lam]
        assert es.resistance() == pytest.approx(omega, rel=1e-6)
        assert mech.reaction() == pytest.approx(force, rel=1e-6)
        assert mech.lm_state()[0]["pressure"] == pytest.approx(pressure, abs=1e-8)
        assert mech.min_det_f() > 0
    mech.destroy()
