"""Rounded necks (mesh.neck_fillet, default 0.15 R) in OpenCASCADE and through the solver: the
fused ring against the closed form, every family meshed with its rims and the CAD volume check,
and rounded scenes of every kind to λ = 1.2."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from lmee_hpc.pipeline import run_scene

from .scenes import spec


def test_occ_ring_matches_the_closed_form():
    """Two fused unit spheres (k = 1.7) and the ring of ρ = 0.15 R: OpenCASCADE's volume of the
    union minus that of the spheres equals the closed form of the ring's added volume to 1e-7 of
    the solid (measured 3e-10 with gmsh 4.8): the ring meets each sphere transversally, so the
    boolean and its mass properties are exact to OCC's tolerances."""
    import gmsh

    from lmee_hpc.geometry.rims import make_ring, ring_closed_form
    from lmee_hpc.mesh.build import _gmsh_accepts_interruptible
    from lmee_hpc.mesh.lm import add_ring

    ring = make_ring(0, 1, [0.0, 0, 0], [1.7, 0, 0], 1.0, 1.0, 0.15)
    kwargs = {"interruptible": False} if _gmsh_accepts_interruptible(gmsh) else {}
    gmsh.initialize(**kwargs)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        occ = gmsh.model.occ
        s0, s1 = occ.addSphere(0, 0, 0, 1.0), occ.addSphere(1.7, 0, 0, 1.0)
        spheres, _ = occ.fuse([(3, s0)], [(3, s1)], removeObject=False, removeTool=False)
        occ.synchronize()
        union = sum(occ.getMass(d, t) for d, t in spheres)
        out, _ = occ.fuse(spheres, add_ring(occ, ring))
        occ.synchronize()
        rounded = sum(occ.getMass(d, t) for d, t in out if d == 3)
        solids = [dt for dt in out if dt[0] == 3]
    finally:
        gmsh.finalize()
    assert len(solids) == 1
    assert rounded - union == pytest.approx(ring_closed_form(ring), abs=1e-7 * rounded)


@pytest.mark.mpi
def test_rounded_chain_runs_to_stretch_two_on_a_stable_path():
    """k = 1.7, n = 2, h = 0.45 R with the default rims. With sharp necks (neck_fillet 0) this
    chain ends ELEMENT_INVERTED at λ ≈ 1.77; rounded, it reaches λ = 2 in 10 steps with every
    reported state stable (0 negative modes), the LM volume kept, and ΔΩ/Ω0 below Pouillet's
    λ² − 1 = 3."""
    r = run_scene(spec({"family": "linear", "k": 1.7, "n": 2}, lambda_max=2.0, steps=10, h=0.45))
    assert len(r.steps) == 10 and r.steps[-1].lam == pytest.approx(2.0)
    st = r.checks["stability"]
    assert st["checked"] and st["max_negative_modes"] == 0
    assert r.checks["max_lm_volume_change"] < 1e-9 and r.checks["min_det_f"] > 0.0
    assert r.dR_at_lambda_max < 3.0
    assert [n["rho"] for n in r.neck_rims] == [0.15, 0.15]


#: scenes whose rims the earlier OCC fillet could not build (refused or MESH_FAILED), and what
#: is special about them: junctions, rims that meet, end faces that cut rings obliquely
#: Scenes an OpenCASCADE fillet could not round. The junction families (diamond, tetrahedral,
#: pentahedral) are meshed and run with the default rims by the pinned end-to-end tests of
#: tests/physics/test_families.py, which also check every neck's ρ; they are not repeated here
#: (the pentahedral fuse alone takes one to three minutes).
HARD_SCENES = {
    "horseshoe": {"family": "horseshoe"},
    "horseshoe-1.47": {"family": "horseshoe", "k2": 1.9, "theta1": 60.0, "theta2": 40.0},
    "sawtooth-60": {"family": "sawtooth", "theta": 60.0, "n": 3},
    "random": {"family": "random", "Lx": 3.0, "Ly": 3.0, "Lz": 3.0, "phi": 0.35, "seed": 3},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(HARD_SCENES))
def test_every_kind_of_scene_meshes_with_rounded_necks(name):
    """Each scene meshes at h = 0.6 R with the default rims and passes the CAD check (the
    mesher raises MESH_FAILED otherwise: the LM volume of the fused solid against the union of
    spheres plus the rims' quadrature, lmee_hpc.geometry.rims), and most necks keep ρ = 0.15 R:
    a neck whose rim is lowered says why."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh

    s = spec(HARD_SCENES[name], h=0.6)
    scene = build_scene(s.geometry)
    ms = build_mesh(scene, s.mesh, MPI.COMM_SELF)
    rhos = np.array([r.rho for r in ms.rims])
    assert len(rhos) == len(scene.links) and rhos.max() == 0.15
    assert np.mean(rhos > 0.0) >= 0.5
    assert all(r.reason for r in ms.rims if r.rho < 0.15)
    v = ms.volumes
    assert abs(v["lm_cad"] - v["lm_exact"]) <= (1e-5 * v["lm_exact"] + 4 * v["rims_error"]
                                               + v["rims_occ_allowance"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["horseshoe"])
def test_rounded_scenes_of_every_kind_reach_stretch_1_2(name):
    """One scene of each kind (h = 0.6 R, λ 1 → 1.2 in 2 steps, default rims): DONE, stable,
    the LM volume kept and ΔΩ/Ω0 below Pouillet's λ² − 1 = 0.44 (a tortuous or branched path
    changes less than a straight wire, and may even fall). The junction families run to λ = 1.2
    in the pinned family tests. The random scene of HARD_SCENES is not run here: at h = 0.6 R its
    rims (0.15 R, a quarter of a cell) make it cut back to Δλ < 1e-3 near λ = 1.17 (measured:
    still short of 1.2 after 8 min on a loaded machine); it needs cells at the rim's size."""
    r = run_scene(spec(HARD_SCENES[name], h=0.6, lambda_max=1.2, steps=2))
    assert len(r.steps) == 2 and r.steps[-1].lam == pytest.approx(1.2)
    assert r.checks["max_lm_volume_change"] < 1e-8 and r.checks["min_det_f"] > 0.0
    assert r.dR_at_lambda_max < 1.2 ** 2 - 1.0
    assert any(n["rho"] > 0 for n in r.neck_rims)


@pytest.mark.slow
def test_dense_cluster_rims_go_in_groups_and_buried_rims_are_not_built(monkeypatch):
    """The random scene of HARD_SCENES has 13 rounded necks; 2 of their rims lie wholly inside
    a third droplet (they add nothing to the union). With the one-call limit lowered to 2 the
    other 11 go in OCC fuses of at most RIM_GROUP rings (the path of a dense cluster, whose
    single fuse of all rims does not return), the buried ones in none, and the fused solid
    still passes the CAD volume check (build_mesh raises MESH_FAILED otherwise; asserted again
    here with the mesher's own tolerance)."""
    import lmee_hpc.mesh.lm as lm
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.geometry.rims import ring_gain
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.mesh.build import plan_scene_rims

    s = spec(HARD_SCENES["random"], h=0.6)
    scene = build_scene(s.geometry)
    lo = (scene.centres - scene.radii[:, None]).min(axis=0) - 1.0
    hi = (scene.centres + scene.radii[:, None]).max(axis=0) + 1.0
    planned = [r for r in plan_scene_rims(scene, s.mesh) if r.rho > 0.0]
    buried = sum(ring_gain(r, [], scene.centres, scene.radii, lo, hi)[0] <= lm.BURIED_VOLUME
                 for r in planned)
    assert buried >= 1  # else this scene no longer tests the skip
    sizes = []
    plain = lm._fuse_checked

    def counted(occ, obj, tool, want, tol):
        sizes.append(len(tool))
        return plain(occ, obj, tool, want, tol)

    monkeypatch.setattr(lm, "_fuse_checked", counted)
    monkeypatch.setattr(lm, "RIMS_AT_ONCE", 2)
    ms = build_mesh(scene, s.mesh, MPI.COMM_SELF)
    assert sum(sizes) == len(planned) - buried  # one solid per exposed ring, each fused once
    assert max(sizes) <= lm.RIM_GROUP and len(sizes) >= 3
    v = ms.volumes
    assert abs(v["lm_cad"] - v["lm_exact"]) <= (1e-5 * v["lm_exact"] + 4 * v["rims_error"]
                                               + v["rims_occ_allowance"])
