"""Nested refinement (lmee_hpc.mesh.refine): the new boundary nodes go onto the CAD surfaces.

Two fused unit spheres (k = 1.7) whose neck is rounded by an OCC fillet (a spline ring of radius
ρ = 0.15), clipped by a box, and the project's own scenes with their default rims (rings of
revolution, :mod:`lmee_hpc.geometry.rims`): every new node that gmsh adds on the liquid-metal
surface must lie on a sphere or on the rim, and the volume the straight cells lose to faceting
must fall about 4× per refinement (the geometry converges as h²). gmsh and the mesher's CAD
stage only (no distributed mesh).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh")

from lmee_hpc.mesh.refine import MAX_REFINE, refine  # noqa: E402
from lmee_hpc.spec.scene import NESTED_RIM_SIZE  # noqa: E402

K, RHO = 1.7, 0.15


def _model():
    occ = gmsh.model.occ
    s1, s2 = occ.addSphere(0, 0, 0, 1), occ.addSphere(K, 0, 0, 1)
    lm, _ = occ.fuse([(3, s1)], [(3, s2)])
    occ.synchronize()
    # the neck circle: the curves of the fused solid in the plane x = K/2 (seams split it)
    curves = []
    for _, c in gmsh.model.getEntities(1):
        x0, _, _, x1, _, _ = gmsh.model.getBoundingBox(1, c)
        if abs(x0 - K / 2) < 1e-4 and abs(x1 - K / 2) < 1e-4:
            curves.append(c)
    assert curves
    lm = occ.fillet([t for _, t in lm], curves, [RHO], removeVolume=True)
    lo, size = (-0.5, -1.5, -1.5), (K + 1.0, 3.0, 3.0)
    clip = occ.addBox(*lo, *size)
    lm, _ = occ.intersect(lm, [(3, clip)])
    occ.synchronize()
    return [t for _, t in lm], sum(occ.getMass(3, t) for _, t in lm)


def _ring_distance(x):
    """Distance to the fillet ring: a torus about the x axis (tube radius ρ) tangent to both
    spheres, centred in the neck plane."""
    a = math.sqrt(1 - (K / 2) ** 2)
    # tube centre circle: at x = K/2, radius c with |(K/2, c) − (0, 0)| = 1 + ρ
    c = math.sqrt((1 + RHO) ** 2 - (K / 2) ** 2)
    assert c > a
    rr = np.hypot(x[:, 1], x[:, 2])
    return np.abs(np.hypot(x[:, 0] - K / 2, rr - c) - RHO)


def _surface_deviation(lm_tags):
    """Per LM-surface node (off the box faces): distance from its CAD surface (gmsh's closest
    point) and from the exact surfaces (spheres and ring)."""
    cad, exact = [], []
    for _, s in gmsh.model.getEntities(2):
        up, _ = gmsh.model.getAdjacencies(2, s)
        if not set(up) & set(lm_tags):
            continue
        _, x, _ = gmsh.model.mesh.getNodes(2, s, includeBoundary=True)
        xmin, _, _, xmax, _, _ = gmsh.model.getBoundingBox(2, s)
        if abs(xmax - xmin) < 1e-3:  # a planar cut by the box: not a curved surface
            continue
        closest, _ = gmsh.model.getClosestPoint(2, s, x)
        cad.append(np.linalg.norm((closest - x).reshape(-1, 3), axis=1))
        x = x.reshape(-1, 3)
        exact.append(np.minimum.reduce([np.abs(np.linalg.norm(x, axis=1) - 1),
                                        np.abs(np.linalg.norm(x - [K, 0, 0], axis=1) - 1),
                                        _ring_distance(x)]))
    return np.concatenate(cad), np.concatenate(exact)


def _lm_mesh_volume(lm_tags):
    tags, xs, _ = gmsh.model.mesh.getNodes()
    pos = np.zeros((int(tags.max()) + 1, 3))
    pos[tags.astype(int)] = xs.reshape(-1, 3)
    vol = 0.0
    for v in lm_tags:
        types, _, nodes = gmsh.model.mesh.getElements(3, v)
        for t, nd in zip(types, nodes):
            npe = gmsh.model.mesh.getElementProperties(t)[3]
            X = pos[nd.astype(int).reshape(-1, npe)[:, :4]]
            vol += np.abs(np.einsum("ij,ij->i", np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]),
                                    X[:, 3] - X[:, 0])).sum() / 6
    return vol


def test_new_boundary_nodes_lie_on_spheres_and_rim_and_geometry_converges():
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        lm, exact = _model()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
        gmsh.model.mesh.generate(3)
        deficits = []
        for level in range(3):
            if level:
                stats = refine(gmsh, 1)
                # a few nodes by flat cells move part of the way (completed at the next level)
                assert stats["partly_snapped"] <= 0.01 * stats["snapped"], stats
            # on the CAD surfaces (to gmsh's projection tolerance) and so within ~1e-5 of the
            # exact ones (OCC's fillet is a spline); a straight midpoint is ~h²/8 = 0.03 off
            cad, exact_dev = _surface_deviation(lm)
            on = cad < 1e-6
            assert on.mean() > 0.99 and np.all(exact_dev[on] < 2e-5), (level, on.mean())
            deficits.append((exact - _lm_mesh_volume(lm)) / exact)
        # faceting loses volume ∝ h²: 4× less per halving (measured 3.8–4.0 on gmsh 4.8)
        assert deficits[0] > 0
        assert 3.3 < deficits[0] / deficits[1] < 4.5 and 3.3 < deficits[1] / deficits[2] < 4.5, \
            deficits
    finally:
        gmsh.finalize()


def _rim_levels(geometry, levels):
    """The project's CAD model and mesh (rims of revolution, the mesher's size field) of a
    scene, refined ``levels`` times in gmsh; per level the new refinement statistics, the
    largest distance of a rim-surface node from its exact rim and the LM volume deficit."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh.build import _build_model, plan_scene_rims
    from lmee_hpc.spec import SceneSpec

    spec = SceneSpec.model_validate({"geometry": geometry,
                                     "mesh": {"h": 0.6, "h_far": 2.0, "refine": 0,
                                              "rim_size": NESTED_RIM_SIZE}})
    scene = build_scene(spec.geometry)
    _, lo, hi = scene.reduced_box(spec.mesh.symmetry)
    rings = plan_scene_rims(scene, spec.mesh)
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        vols, lm_groups = _build_model(gmsh, scene, spec.mesh, lo, hi, rings, {}, {})
        lm = [int(t) for g in lm_groups for t in gmsh.model.getEntitiesForPhysicalGroup(3, g)]
        out = []
        for level in range(levels + 1):
            stats = refine(gmsh, 1) if level else {}
            gap = 0.0
            for _, s in gmsh.model.getEntities(2):
                if gmsh.model.getType(2, s) != "Surface of Revolution":
                    continue
                _, x, _ = gmsh.model.mesh.getNodes(2, s, includeBoundary=False)
                gap = max(gap, float(np.max(_rim_distance(rings, x.reshape(-1, 3)))))
            out.append((stats, gap, (vols["lm_exact"] - _lm_mesh_volume(lm)) / vols["lm_exact"]))
        return rings, out
    finally:
        gmsh.finalize()


def _rim_distance(rings, x):
    """Distance of points from the nearest rim: the arc of radius ρ about (s_f, r_f) in the
    meridional plane of its link axis."""
    best = np.full(len(x), np.inf)
    for r in rings:
        if r.rho <= 0.0:
            continue
        e = np.asarray(r.axis)
        d = x - np.asarray(r.origin)
        s = d @ e
        rad = np.linalg.norm(d - np.outer(s, e), axis=1)
        best = np.minimum(best, np.abs(np.hypot(s - r.centre[0], rad - r.centre[1]) - r.rho))
    return best


@pytest.mark.parametrize("geometry", [
    {"family": "linear", "k": 1.7, "n": 1},
    {"family": "custom", "centres": [[0.0, 0.0, 0.0], [1.6, 0.4, 0.0], [3.2, 0.0, 0.0]]},
], ids=["linear", "custom-oblique-necks"])
def test_refined_nodes_reach_the_rims_of_revolution(geometry):
    """The default rims (ρ = 0.15 R, rings of revolution fused with the spheres) of a chain and
    of three droplets with oblique necks at h = 0.6 R with the rim cap of refined meshes (cells ≤ ρ on the rim): every new node of
    two refinements reaches its CAD surface, and the rim nodes lie on the exact rim arc (the
    revolved arc is exact in OCC; measured ≤ 4e-16 R). The faceting deficit of the LM volume
    falls 4× per level, as h² (measured 3.92, 3.98 linear; 3.92, 3.98 custom; Debian 12)."""
    rings, levels = _rim_levels(geometry, 2)
    assert all(r.rho == pytest.approx(0.15) for r in rings)
    for stats, gap, _ in levels[1:]:
        assert stats["partly_snapped"] == 0 and stats["snapped"] > 0, stats
        assert gap < 1e-9, gap
    deficits = [d for _, _, d in levels]
    assert deficits[0] > 0
    assert 3.5 < deficits[0] / deficits[1] < 4.5 and 3.5 < deficits[1] / deficits[2] < 4.5, \
        deficits


def test_a_rim_coarser_than_its_radius_does_not_take_its_nodes():
    """Why refined meshes cap the rim cells: with the neck size alone (0.29 R ≈ 2ρ at h = 0.6 R)
    moving the refined rim nodes onto the rim would fold cells, so some stop part of the way."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.mesh.build import _build_model, plan_scene_rims
    from lmee_hpc.spec import SceneSpec

    spec = SceneSpec.model_validate({"geometry": {"family": "linear", "k": 1.7, "n": 1},
                                     "mesh": {"h": 0.6, "h_far": 2.0}})
    assert spec.mesh.rim_cap is None
    scene = build_scene(spec.geometry)
    _, lo, hi = scene.reduced_box(spec.mesh.symmetry)
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        _build_model(gmsh, scene, spec.mesh, lo, hi, plan_scene_rims(scene, spec.mesh), {}, {})
        stats = refine(gmsh, 1)
        assert stats["partly_snapped"] > 0 and stats["max_gap"] > 1e-3, stats
    finally:
        gmsh.finalize()



def test_second_order_after_refinement_and_bad_levels():
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        lm, _ = _model()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.6)
        gmsh.model.mesh.generate(3)
        n0 = sum(len(t) for t in gmsh.model.mesh.getElements(3)[1])
        refine(gmsh, 1, order=2)
        types, tags, _ = gmsh.model.mesh.getElements(3)
        assert [gmsh.model.mesh.getElementProperties(t)[0] for t in types] == ["Tetrahedron 10"]
        assert sum(len(t) for t in tags) == 8 * n0
        cad, exact_dev = _surface_deviation(lm)  # the edge nodes are on the CAD surfaces too
        on = cad < 1e-6
        assert on.mean() > 0.99 and np.all(exact_dev[on] < 2e-5) and cad.max() < 0.05
        with pytest.raises(ValueError):
            refine(gmsh, MAX_REFINE + 1)
    finally:
        gmsh.finalize()
