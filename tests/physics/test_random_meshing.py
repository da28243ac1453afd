"""Meshing random clusters: oriented spheres, checked batch fuses, the full mesher on a cluster.

The ≥ 200-droplet case is in ``bench/random_scale.py --mesh-only`` (about 2 minutes); here the
pieces that made it work, and one random scene of 58 droplets through every check of the mesher.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from mpi4py import MPI

#: Five droplets of the 225-droplet backbone of L = 14 R, φ = 0.35, seed 0 (droplets 175, 109,
#: 148, 216, 11) whose OCC fuse never returned with gmsh's default sphere orientation.
HANGING = np.array([[7.153446704900303, -0.034020419128156565, -3.076063345404728],
                    [5.244497604288007, -0.32155234333717386, -3.401660391878106],
                    [6.711259750012369, 0.5889592689212066, -2.479100917196598],
                    [5.254561576815615, 0.17020017468693416, -3.186286803304316],
                    [5.009132753926983, 0.8583579687571312, -2.1375673070886942]])


def _fuse_volume(centres, radii) -> tuple[float, int]:
    import gmsh

    from lmee_hpc.geometry.graph import overlap_links
    from lmee_hpc.mesh.lm import fuse_cluster, sphere_frames

    frames = sphere_frames(centres, radii, overlap_links(centres, radii), centres.min(0) - 5,
                           centres.max(0) + 5)
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        occ = gmsh.model.occ
        out, _ = fuse_cluster(occ, centres, radii, list(range(len(radii))), frames)
        return sum(occ.getMass(*dt) for dt in out), len(out)
    finally:
        gmsh.finalize()


def test_fuse_that_hung_with_default_orientation_returns_exact():
    """In a subprocess with a time limit, so a regression fails instead of hanging the suite."""
    code = textwrap.dedent(f"""
        import numpy as np, sys
        sys.path.insert(0, {str(__import__('pathlib').Path(__file__).parent)!r})
        from test_random_meshing import HANGING, _fuse_volume
        from lmee_hpc.geometry.volume import union_volume
        v, n = _fuse_volume(HANGING, np.ones(5))
        exact = union_volume(HANGING, np.ones(5), HANGING.min(0) - 2, HANGING.max(0) + 2)
        print(n, abs(v - exact) / exact)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    n, rel = r.stdout.split()
    assert int(n) == 1 and float(rel) < 1e-6


def test_sphere_frames_rotate_only_where_needed():
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh.lm import CLEARANCE_OK, sphere_frames
    from lmee_hpc.spec import SceneSpec

    # A straight chain centred on mirror planes keeps gmsh's default orientation everywhere
    # (planes through a centre are left out), so its meshes are what they were.
    s = build_scene(SceneSpec.model_validate({"geometry": {"family": "linear"}}).geometry)
    lo, hi = np.array(s.box_lo), np.array(s.box_hi)
    lo[1:] = 0.0
    f = sphere_frames(s.centres, s.radii, s.links, lo, hi)
    assert f.rotated == 0
    # The droplet at index 3 of HANGING (216 of the big cluster) had clearance 0.14 rad.
    from lmee_hpc.geometry.graph import overlap_links

    f = sphere_frames(HANGING, np.ones(5), overlap_links(HANGING, np.ones(5)), HANGING.min(0) - 5,
                      HANGING.max(0) + 5)
    assert f.clearance[3] >= CLEARANCE_OK
    for cands in f.frames:
        for e, s_ in cands:
            assert abs(np.linalg.norm(e) - 1) < 1e-12 and abs(e @ s_) < 1e-12


def test_a_clip_through_a_rotated_pole_is_built_again_with_the_mirror_plane_in_the_frames():
    """Two nearly coincident droplets (pair, k = 0.3, θ = 30°): their neck circle is almost a
    great circle, both spheres turn, and in the frames chosen without the mirror plane z = 0
    the clipped solid came out 4.8e-5 off the analytic union (the check allows 1e-5). The
    mesher builds it again with the plane counted, and the volume is exact."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.mesh.lm import sphere_frames
    from lmee_hpc.spec import SceneSpec

    spec = SceneSpec.model_validate({"geometry": {"family": "pair", "k": 0.3, "theta": 30.0,
                                                  "gap": 1.0, "margin": 1.0},
                                     "mesh": {"h": 0.6}, "loading": {"lambda_max": 1.0}})
    scene = build_scene(spec.geometry)
    mirror, lo, hi = scene.reduced_box("auto")
    assert mirror == ("z",)
    plain = sphere_frames(scene.centres, scene.radii, scene.links, lo, hi)
    planes = sphere_frames(scene.centres, scene.radii, scene.links, lo, hi, centre_planes=True)
    assert plain.rotated == planes.rotated == 2
    for f in planes.frames:  # the chosen pole keeps clear of the plane's great circle
        assert abs(f[0][0][2]) > 0.2
    ms = build_mesh(scene, spec.mesh, MPI.COMM_WORLD)
    # gmsh 4.8 / OCCT 7.6 (Debian 12) needs the second build; another OCCT may not
    assert ms.info.get("frame_retry", 0) in (0, 1)
    v = ms.volumes
    assert abs(v["lm_cad"] - v["lm_exact"]) < 1e-6 * v["lm_exact"]


def test_a_surface_mesh_that_the_tetrahedra_refuse_is_made_again_with_another_algorithm():
    """Sawtooth k = 1.87436, θ = 62.0644°, n = 4, h = 0.4 R with rims (a point of the
    sawtooth-g1 optimisation): Frontal-Delaunay left two facets crossing where a rim meets its
    sphere ("Invalid boundary mesh (overlapping facets)"), and the scene failed MESH_FAILED.
    With gmsh 4.8 (Debian 12) Delaunay fails the same way and MeshAdapt meshes it; the model is
    built again in a fresh gmsh session each time (in the failed one gmsh meshes nothing more).
    Another gmsh may mesh it at the first try: then nothing is retried."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.mesh.build import SURFACE_ALGORITHMS
    from lmee_hpc.spec import SceneSpec

    spec = SceneSpec.model_validate({"geometry": {"family": "sawtooth", "k": 1.87436,
                                                  "theta": 62.0644, "n": 4, "a_min": 0.3},
                                     "mesh": {"h": 0.4, "neck_fillet": 0.15},
                                     "loading": {"lambda_max": 1.1, "steps": 1}})
    ms = build_mesh(build_scene(spec.geometry), spec.mesh, MPI.COMM_WORLD)
    assert ms.info.get("surface_algorithm", SURFACE_ALGORITHMS[0]) in SURFACE_ALGORITHMS
    v = ms.volumes
    assert abs(v["lm_cad"] - v["lm_exact"]) < 1e-5 * v["lm_exact"]
    assert ms.mesh.topology.index_map(3).size_global > 0


def test_the_retries_of_the_mesher_and_what_they_record(monkeypatch):
    """The retry sequence itself, with the CAD step replaced: a refused surface mesh moves on
    through :data:`SURFACE_ALGORITHMS` in a fresh session each time and records the one that
    worked; any other failure, or the last algorithm's, is MESH_FAILED at once."""
    import lmee_hpc.mesh.build as build
    from lmee_hpc.errors import MeshFailed

    calls, restarts = [], []

    def fake(fail_with):
        def model(gmsh, scene, opts, lo, hi, rings, stages, info, centre_planes=False,
                  surface_algorithm=6):
            calls.append((surface_algorithm, centre_planes))
            info["seen"] = len(calls)
            if fail_with:
                raise MeshFailed(fail_with.pop(0), check="generate")
            return {"ok": 1}, [100]
        return model

    refused = "gmsh could not mesh the scene: Invalid boundary mesh (overlapping facets)"
    monkeypatch.setattr(build, "_build_model", fake([refused, refused]))
    info = {}
    out = build._build_with_retries(None, None, None, None, None, [], {}, info, (),
                                    lambda: restarts.append(1))
    assert out == ({"ok": 1}, [100])
    assert calls == [(6, False), (5, False), (1, False)] and len(restarts) == 2
    assert info == {"seen": 3, "surface_algorithm": 1}

    calls.clear()
    monkeypatch.setattr(build, "_build_model", fake([refused] * 3))
    with pytest.raises(MeshFailed, match="overlapping facets"):
        build._build_with_retries(None, None, None, None, None, [], {}, {}, (), lambda: None)
    assert [c[0] for c in calls] == list(build.SURFACE_ALGORITHMS)

    calls.clear()
    monkeypatch.setattr(build, "_build_model", fake(["gmsh could not mesh the scene: other"]))
    with pytest.raises(MeshFailed, match="other"):
        build._build_with_retries(None, None, None, None, None, [], {}, {}, (), lambda: None)
    assert len(calls) == 1


def test_fuse_with_a_separate_droplet_in_the_batch_counts_it_once():
    """gmsh 4.8 returns a solid the fuse leaves unchanged twice; the fuser keeps one."""
    from lmee_hpc.geometry.volume import union_volume

    c = np.array([[0.0, 0, 0], [1.5, 0, 0], [5.0, 0, 0], [6.2, 0.3, 0]])
    r = np.ones(4)
    v, n = _fuse_volume(c, r)
    assert n == 2
    assert v == pytest.approx(union_volume(c, r, c.min(0) - 2, c.max(0) + 2), rel=1e-8)


@pytest.mark.slow
@pytest.mark.mpi
def test_random_cluster_meshes_with_every_check():
    """L = 9 R, φ = 0.35, seed 0 (a_min = 0.3 R): 66 backbone droplets in one cluster, sharp
    necks (the union of spheres has an exact volume, so the CAD check is tight; the rounded
    random cluster is meshed in tests/physics/test_rims.py). build_mesh raises on any failed
    check (CAD fragments fill the box; LM CAD volume = analytic union to 1e-5; one LM volume per
    cluster; meshed volumes fill the box; meshed LM within h² of the union); here the figures
    are checked once more."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.mesh.build import _clusters
    from lmee_hpc.spec.random import RandomGeometry
    from lmee_hpc.spec.scene import MeshOptions

    scene = build_scene(RandomGeometry(Lx=9, Ly=9, Lz=9, phi=0.35, seed=0, margin=1.0))
    assert scene.n_droplets == 66
    opts = MeshOptions(h=0.6, h_far=1.5, neck_fillet=0.0)
    ms = build_mesh(scene, opts, MPI.COMM_WORLD)
    v = ms.volumes
    assert abs(v["lm_cad"] - v["lm_exact"]) <= 1e-7 * v["lm_exact"]
    assert len(ms.lm_clusters) == len(_clusters(scene)) == 1
    assert v["lm_mesh_rel_error"] <= opts.h ** 2
    assert ms.info["fuse_retries"] == 0 and ms.info["rotated_spheres"] > 0
    assert set(ms.stages) >= {"fuse", "clip_fragment", "generate", "distribute"}
