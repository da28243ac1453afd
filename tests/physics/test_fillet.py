"""Rounded necks (mesh.neck_fillet): OCC's filleted solid against the closed-form volume, and a
chain that runs to λ = 2 on a stable path once its neck edges are rounded."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from lmee_hpc.errors import MeshFailed
from lmee_hpc.pipeline import run_scene

from .scenes import spec


def test_occ_fillet_matches_the_closed_form():
    """Two fused unit spheres (k = 1.7) filleted by OCC with ρ = 0.15 R: the added volume
    (OCC mass of the filleted solid minus that of the union) equals the closed form to 1e-4 of
    itself: measured 5.1e-5 with gmsh 4.8 (4e-7 of the solid; OCC approximates the fillet
    surface), against a change of 3 % for ρ = 0.15 → 0.1525 (the volume goes as ρ²)."""
    import gmsh

    from lmee_hpc.geometry.fillet import neck_fillet
    from lmee_hpc.mesh.build import _gmsh_accepts_interruptible
    from lmee_hpc.mesh.lm import fillet_necks

    kwargs = {"interruptible": False} if _gmsh_accepts_interruptible(gmsh) else {}
    gmsh.initialize(**kwargs)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        occ = gmsh.model.occ
        s0, s1 = occ.addSphere(0, 0, 0, 1.0), occ.addSphere(1.7, 0, 0, 1.0)
        fused, _ = occ.fuse([(3, s0)], [(3, s1)])
        occ.synchronize()
        union = sum(occ.getMass(d, t) for d, t in fused)
        out = fillet_necks(occ, fused, np.array([[0.0, 0, 0], [1.7, 0, 0]]), np.ones(2),
                           np.array([[0, 1]]), 0.15)
        filleted = sum(occ.getMass(d, t) for d, t in out)
    finally:
        gmsh.finalize()
    assert filleted - union == pytest.approx(neck_fillet(1.7, 1.0, 1.0, 0.15).volume, rel=1e-4)


@pytest.mark.mpi
def test_rounded_chain_runs_to_stretch_two_on_a_stable_path():
    """k = 1.7, n = 2, h = 0.45 R. With sharp necks this chain ends ELEMENT_INVERTED at
    λ ≈ 1.77 (Debian 12); with ρ = 0.15 R it reaches λ = 2 in 10 steps with every reported
    state stable (0 negative modes), the LM volume kept, and ΔΩ/Ω0 below Pouillet's λ² − 1 = 3
    (measured 2.918)."""
    r = run_scene(spec({"family": "linear", "k": 1.7, "n": 2}, lambda_max=2.0, steps=10, h=0.45,
                       mesh={"neck_fillet": 0.15}))
    assert len(r.steps) == 10 and r.steps[-1].lam == pytest.approx(2.0)
    st = r.checks["stability"]
    assert st["checked"] and st["max_negative_modes"] == 0
    assert r.checks["max_lm_volume_change"] < 1e-9 and r.checks["min_det_f"] > 0.0
    assert r.dR_at_lambda_max < 3.0


def test_fillet_cut_by_an_end_face_off_its_symmetry_planes_is_refused():
    """A steep sawtooth (θ = 85°) has a neck whose ring the end face x = 0 cuts obliquely: that
    clipped volume has no closed form here, so meshing fails naming the link and the face."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh

    s = spec({"family": "sawtooth", "n": 2, "theta": 85.0}, mesh={"neck_fillet": 0.1})
    with pytest.raises(MeshFailed, match=r"neck_fillet = 0.1 R: the fillet of the neck of "
                                         r"droplets 0 and 1 crosses the box face x = 0"):
        build_mesh(build_scene(s.geometry), s.mesh, MPI.COMM_SELF)


def test_rectangular_lattice_necks_in_the_end_faces_are_halved():
    """The rectangular lattice has links inside the end faces; a face through a link's axis
    cuts its ring in half, which the CAD check confirms (the mesher raises otherwise)."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh

    s = spec({"family": "rectangular", "m": 1, "p": 1}, mesh={"neck_fillet": 0.1})
    ms = build_mesh(build_scene(s.geometry), s.mesh, MPI.COMM_SELF)
    v = ms.volumes
    assert v["lm_cad"] == pytest.approx(v["lm_exact"], rel=1e-6)
