"""Overlap graph, necks, path of least resistance, backbone on hand-made graphs.

Graph answers are exact (sets of integers); neck radii are closed forms, checked to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.geometry.graph import (backbone, backbone_fraction, coordination_number,
                                     least_resistance_path, neck_radius, overlap_links,
                                     path_stats, spanning_cluster)


def _mask(n, idx):
    m = np.zeros(n, dtype=bool)
    m[list(idx)] = True
    return m


def test_neck_radius_closed_forms():
    assert neck_radius(1.7, 1, 1) == pytest.approx(math.sqrt(1 - 1.7 ** 2 / 4), abs=1e-12)
    assert neck_radius(2.0, 1, 1) == 0.0 and neck_radius(2.5, 1, 1) == 0.0
    assert neck_radius(0.2, 1, 0.5) == 0.0  # one inside the other: no circle
    # Unequal radii: a² = r₁² − x₁², x₁ = (d² + r₁² − r₂²)/(2d).
    d, r1, r2 = 1.3, 1.0, 0.6
    x1 = (d * d + r1 * r1 - r2 * r2) / (2 * d)
    assert neck_radius(d, r1, r2) == pytest.approx(math.sqrt(r1 * r1 - x1 * x1), abs=1e-12)
    assert neck_radius(d, r2, r1) == pytest.approx(neck_radius(d, r1, r2), abs=1e-12)


def test_overlap_links_against_brute_force():
    rng = np.random.default_rng(0)
    c, r = rng.uniform(0, 10, (400, 3)), rng.uniform(0.3, 1.2, 400)
    links = overlap_links(c, r)
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    i, j = np.nonzero(np.triu(d < r[:, None] + r[None], 1))
    assert {tuple(p) for p in links.tolist()} == set(zip(i.tolist(), j.tolist()))
    assert np.all(links[:, 0] < links[:, 1])


# Hand-made graphs. Electrode contacts: lo = touching x = 0, hi = touching x = L.

def test_backbone_dead_end():
    # 0-1-2-3 spans; 1-4-5 is a dead end.
    links = np.array([[0, 1], [1, 2], [2, 3], [1, 4], [4, 5]])
    bb = backbone(6, links, _mask(6, [0]), _mask(6, [3]))
    assert bb.tolist() == [0, 1, 2, 3]


def test_backbone_loop_stays():
    # 0-1-2-3 spans; 1-5-2 is a parallel branch: a loop between the electrodes carries current.
    links = np.array([[0, 1], [1, 2], [2, 3], [1, 5], [2, 5]])
    assert backbone(6, links, _mask(6, [0]), _mask(6, [3])).tolist() == [0, 1, 2, 3, 5]


def test_backbone_side_cluster_removed():
    # A triangle 6-7-8 hanging from droplet 1 by the single link 1-6 is a dangling side cluster.
    links = np.array([[0, 1], [1, 2], [2, 3], [1, 6], [6, 7], [7, 8], [6, 8]])
    assert backbone(9, links, _mask(9, [0]), _mask(9, [3])).tolist() == [0, 1, 2, 3]


def test_backbone_bridge_between_loops_kept():
    # Loop 0-1-3-2, bridge 3-4, loop 4-5-7-6: the bridge is on every path, so everything stays.
    links = np.array([[0, 1], [0, 2], [1, 3], [2, 3], [3, 4], [4, 5], [4, 6], [5, 7], [6, 7]])
    assert backbone(8, links, _mask(8, [0]), _mask(8, [7])).tolist() == list(range(8))


def test_backbone_dead_end_on_electrode_is_kept_and_one_face_cluster_dropped():
    # Droplet 4 hangs off 1 but also touches x = 0: s-4-1-2-3-t is a simple path.
    # Cluster 5-6 touches x = 0 only.
    links = np.array([[0, 1], [1, 2], [2, 3], [1, 4], [5, 6]])
    bb = backbone(7, links, _mask(7, [0, 4, 5]), _mask(7, [3]))
    assert bb.tolist() == [0, 1, 2, 3, 4]
    assert spanning_cluster(7, links, _mask(7, [0, 4, 5]), _mask(7, [3])).tolist() == [0, 1, 2,
                                                                                        3, 4]


def test_backbone_not_spanning():
    links = np.array([[0, 1], [2, 3]])
    assert backbone(4, links, _mask(4, [0]), _mask(4, [3])).tolist() == []
    assert spanning_cluster(4, links, _mask(4, [0]), _mask(4, [3])).tolist() == []


def test_coordination_and_backbone_fraction():
    links = np.array([[0, 1], [1, 2], [2, 3], [1, 4], [4, 5]])
    assert coordination_number(6, links) == pytest.approx(10 / 6)
    assert coordination_number(6, links, nodes=[0, 1, 2, 3]) == pytest.approx(6 / 4)
    assert backbone_fraction(np.array([0, 1, 2, 3]), 6) == pytest.approx(4 / 6)


def test_path_prefers_thick_necks():
    # Two routes from (0,0,0) to (3.4,0,0): through droplet 1 on the axis (necks of k = 1.7) or
    # through droplet 3 off the axis (necks of k = 1.98, thin).
    c = np.array([[0, 0, 0], [1.7, 0.0, 0.0], [3.4, 0, 0],
                  [1.7, -math.sqrt(1.98 ** 2 - 1.7 ** 2), 0.0]])
    r = np.ones(4)
    links = overlap_links(c, r)
    assert least_resistance_path(c, r, links, 3.4) == [0, 1, 2]
    st = path_stats(c, r, links, 3.4)
    assert st.gamma_path == math.inf and st.n_necks == 2
    assert st.backbone == (0, 1, 2, 3)


def test_path_none_without_contact():
    c = np.array([[0, 0, 0], [1.5, 0, 0]])
    assert path_stats(c, np.ones(2), overlap_links(c, np.ones(2)), 5.0) is None


def test_nearest_neck_distance_to_the_circle():
    """Spheres of radius 1 at x = 0 and 1.7 (k = 1.7): neck circle of radius a = √(1 − 0.85²)
    in the plane x = 0.85. A point on it is at distance 0, the neck centre at distance a, a
    point 0.3 out of the plane above the circle at 0.3; a third droplet with no neck is ignored."""
    from lmee_hpc.geometry.graph import nearest_neck

    centres = np.array([[0.0, 0.0, 0.0], [1.7, 0.0, 0.0], [9.0, 0.0, 0.0]])
    radii = np.ones(3)
    links = np.array([[0, 1], [1, 2]])
    a = np.sqrt(1.0 - 0.85 ** 2)
    on = [0.85, a * np.cos(0.4), a * np.sin(0.4)]
    assert nearest_neck(on, centres, radii, links) == ((0, 1), pytest.approx(0.0, abs=1e-12))
    assert nearest_neck([0.85, 0.0, 0.0], centres, radii, links)[1] == pytest.approx(a)
    assert nearest_neck([1.15, 0.0, a], centres, radii, links)[1] == pytest.approx(0.3)
    assert nearest_neck([0.0, 0.0, 0.0], centres, radii, links[1:]) is None


def test_neck_distance_matches_nearest_neck():
    from lmee_hpc.geometry.graph import nearest_neck, neck_distance

    rng = np.random.default_rng(3)
    centres = np.array([[0.0, 0.0, 0.0], [1.7, 0.0, 0.0], [2.6, 1.2, 0.3]])
    radii = np.array([1.0, 1.0, 0.8])
    links = np.array([[0, 1], [1, 2]])
    pts = rng.uniform(-1.0, 3.0, size=(50, 3))
    dist = neck_distance(pts, centres, radii, links)
    assert dist == pytest.approx([nearest_neck(p, centres, radii, links)[1] for p in pts],
                                 abs=1e-12)
