"""GeometryInvalid cases (each names its parameter) and the near-tangent rule.

Distances are compared to 1e-6R: the rule settles to within 1e-9R of its limit (its slack TOL),
and the horseshoe's 1.995R figure is quoted to three decimals in the docs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.errors import GeometryInvalid
from lmee_hpc.geometry import build_scene
from lmee_hpc.geometry.families import family_layout
from lmee_hpc.geometry.graph import neck_radius
from lmee_hpc.geometry.nearcontact import find_near_contacts, resolve_near_contacts
from lmee_hpc.spec.scene import (CustomGeometry, DiamondGeometry, HorseshoeGeometry,
                                 LinearGeometry, SawtoothGeometry, TetrahedralGeometry)


def _raises(geometry, parameter):
    with pytest.raises(GeometryInvalid) as err:
        build_scene(geometry)
    assert err.value.context["parameter"] == parameter
    assert parameter in err.value.message
    return err.value


@pytest.mark.parametrize("k", [2.0, 2.3])
def test_linked_neighbours_that_do_not_touch(k):
    # The spec rejects k ≥ 2 too; model_construct bypasses it to reach the geometry check.
    _raises(LinearGeometry.model_construct(k=k, n=3), "k")


def test_horseshoe_k1_not_touching():
    _raises(HorseshoeGeometry.model_construct(k1=2.05, k2=1.7, theta1=90.0, theta2=80.0,
                                              periods=1), "k1")


@pytest.mark.parametrize("k", [0.1, 0.2])
def test_degenerate_overlap_names_k(k):
    _raises(LinearGeometry(k=k, n=3), "k")


def test_heavy_overlap_k_half_is_valid():
    s = build_scene(LinearGeometry(k=0.5, n=6))
    assert s.path is not None and s.path.tortuosity == pytest.approx(1.0)
    assert s.adjusted == ()


def test_custom_without_path_names_centres():
    err = _raises(CustomGeometry(centres=[(0, 0, 0), (1.5, 0, 0), (4.0, 0, 0), (5.5, 0, 0)]),
                  "centres")
    assert "x = 0" in err.message or "joins" in err.message


def test_custom_coincident_centres_names_centres():
    _raises(CustomGeometry(centres=[(0, 0, 0), (0.1, 0, 0), (1.5, 0, 0)]), "centres")


def test_custom_droplet_inside_another():
    _raises(CustomGeometry(centres=[(0, 0, 0), (0.6, 0, 0), (1.5, 0, 0)],
                           radii=[1.0, 0.3, 1.0]), "centres")


def test_custom_droplet_covered_by_union_of_others():
    # Droplet 6 at the origin of an octahedron of six droplets 0.7R away is covered entirely.
    c = [(0.7, 0, 0), (-0.7, 0, 0), (0, 0.7, 0), (0, -0.7, 0), (0, 0, 0.7), (0, 0, -0.7),
         (0, 0, 0)]
    with pytest.raises(GeometryInvalid) as err:
        build_scene(CustomGeometry(centres=c, radii=[1.0] * 6 + [0.6]))
    assert err.value.context["parameter"] == "centres"


def test_custom_length_excludes_droplets():
    _raises(CustomGeometry(centres=[(0, 0, 0), (1.5, 0, 0), (3.0, 0, 0)], length=1.5),
            "length")


def test_sawtooth_degenerate_accidental_pair_names_theta():
    # k = 0.5, θ = 88°: droplets i and i + 2 are 2ℓcosθ ≈ 0.035R apart.
    _raises(SawtoothGeometry(k=0.5, theta=88.0, n=4), "theta")


def test_horseshoe_path_behind_face_names_theta1():
    # θ₁ = 30°, θ₂ = 60°: the second link runs 1.47R back in x, 0.62R behind the start face.
    _raises(HorseshoeGeometry(k1=1.7, k2=1.7, theta1=30.0, theta2=60.0, periods=1), "theta1")


def test_horseshoe_near_tangent_pairs_adjusted_and_listed():
    g = HorseshoeGeometry(k1=1.7, k2=1.7, theta1=90.0, theta2=80.0, periods=2)
    raw = family_layout(g).centres
    assert np.linalg.norm(raw[4] - raw[1]) == pytest.approx(1.995, abs=5e-4)
    assert neck_radius(np.linalg.norm(raw[4] - raw[1]), 1, 1) == pytest.approx(0.07, abs=0.005)
    s = build_scene(g)
    pairs = {(a.i, a.j) for a in s.adjusted}
    # Droplets 1 and 4 of each of the four half-periods.
    assert pairs == {(4 * h + 1, 4 * h + 4) for h in range(4)}
    for a in s.adjusted:
        assert a.reason == "neck below a_min"
        assert a.distance_before == pytest.approx(1.99537, abs=1e-5)
        # The horseshoe links its path on purpose, so the unlinked pair is moved apart to gap
        # g_min (0.105R) although joining it to a neck a_min would be the smaller move (0.005R).
        assert a.distance_after == pytest.approx(2.0 + 0.1, abs=1e-6)
        assert (a.i, a.j) not in {tuple(p) for p in s.links.tolist()}
    # No short circuit between the arms: the links are the family's, every droplet conducts.
    assert len(s.links) == len(family_layout(g).links)
    assert s.path is not None and len(s.path.backbone) == len(s.centres)
    # The end droplets stay centred on the faces.
    assert s.centres[0, 0] == 0.0 and s.centres[-1, 0] == pytest.approx(s.length, abs=1e-12)


def test_unlinked_pairs_of_custom_scenes_take_the_smaller_move():
    """Custom scenes have no intended links: a 0.07R neck is joined to a_min (0.3 R by
    default), not separated."""
    d = 2 * math.sqrt(1 - 0.07 ** 2)
    s = build_scene(CustomGeometry(centres=[[0, 0, 0], [1.6, 0, 0], [1.6 + d, 0, 0]]))
    (a,) = s.adjusted
    assert a.distance_after == pytest.approx(2 * math.sqrt(1 - 0.3 ** 2), abs=1e-6)


def test_thin_intended_necks_are_not_adjusted():
    s = build_scene(LinearGeometry(k=1.99, n=4))
    assert s.adjusted == ()
    np.testing.assert_allclose(s.path.neck_radii, math.sqrt(1 - 1.99 ** 2 / 4), atol=1e-12)
    assert s.path.neck_radii[0] < 0.1


def test_custom_thin_neck_is_adjusted():
    s = build_scene(CustomGeometry(centres=[(0, 0, 0), (1.99, 0, 0), (3.98, 0, 0)]))
    assert len(s.adjusted) == 2
    assert all(a.reason == "neck below a_min" for a in s.adjusted)
    np.testing.assert_allclose(s.path.neck_radii, 0.3, atol=1e-6)


def test_tetrahedral_gap_adjusted_and_symmetric():
    # θ = 45°, k = 1.7: branch droplets √3·ℓ sinθ = 2.082R apart, a gap of 0.082R < g_min.
    s = build_scene(TetrahedralGeometry(k=1.7, theta=45.0, n=1))
    assert len(s.adjusted) == 3
    for a in s.adjusted:
        assert a.reason == "gap below g_min"
        assert a.distance_after == pytest.approx(2.1, abs=1e-6)
    assert s.mirror == ("z",)


def test_near_tangent_gap_filled_by_third_droplet_is_ignored():
    # Droplets 0 and 2 are 2.05R apart (gap 0.05R) but droplet 1 fills the gap.
    c = np.array([[0, 0, 0], [1.025, 0, 0], [2.05, 0, 0]], float)
    pairs, _, _ = find_near_contacts(c, np.ones(3), 0.1, 0.1)
    assert len(pairs) == 0


def test_near_tangent_rule_disabled_and_one_sided():
    c = np.array([[0, 0, 0], [2.05, 0, 0]], float)
    assert len(find_near_contacts(c, np.ones(2), 0.0, 0.0)[0]) == 0
    # a_min = 0: the only cure on offer is apart, to gap g_min.
    new, adj = resolve_near_contacts(c, np.ones(2), 0.0, 0.1)
    assert np.linalg.norm(new[1] - new[0]) == pytest.approx(2.1, abs=1e-6)
    assert adj[0].reason == "gap below g_min"
    # g_min = 0 and a touching pair: tangency is a zero neck, pulled together to a_min.
    c = np.array([[0, 0, 0], [2.0, 0, 0]], float)
    new, adj = resolve_near_contacts(c, np.ones(2), 0.1, 0.0)
    assert np.linalg.norm(new[1] - new[0]) == pytest.approx(2 * math.sqrt(0.99), abs=1e-6)


def test_near_tangent_pinned_droplet_keeps_x():
    c = np.array([[0, 0, 0], [2.05, 0.1, 0]], float)
    new, _ = resolve_near_contacts(c, np.ones(2), 0.1, 0.1, pinned_x=np.array([True, False]))
    assert new[0, 0] == 0.0
    assert np.linalg.norm(new[1] - new[0]) >= 2.1 - 1e-9


def test_diamond_small_angle_overlapping_branches_are_links():
    # θ = 20°: the two branches are 2ℓ sin20° = 1.16R apart, an accidental but sound link.
    s = build_scene(DiamondGeometry(k=1.7, theta=20.0, n=2))
    assert (3, 4) in {tuple(p) for p in s.links.tolist()}
    assert s.adjusted == ()


@pytest.mark.parametrize("geometry", [
    DiamondGeometry(k=1.99, theta=60.0, n=3),      # junctions 2ℓcos60° = 1.99R apart: neck 0.0999R
    TetrahedralGeometry(k=1.7, theta=45.0, n=3),   # branch gaps 0.082R in every cell
    HorseshoeGeometry(k1=1.9, k2=1.0, theta1=120.0, theta2=89.0, periods=2),
    HorseshoeGeometry(k1=0.5, k2=1.99, theta1=90.0, theta2=20.0, periods=2),
])
def test_rule_settles_without_thinning_family_necks(geometry):
    s = build_scene(geometry)
    assert s.adjusted
    lay = family_layout(geometry)
    c, r = s.centres, s.radii
    for (i, j), p in zip(lay.links, lay.link_params):
        k = getattr(geometry, p)
        a = neck_radius(np.linalg.norm(c[i] - c[j]), r[i], r[j])
        # Never below a_min, nor below the user's own neck if k makes it thinner than a_min.
        assert a >= min(0.1, math.sqrt(1 - k * k / 4)) - 1e-6
    pairs, _, _ = find_near_contacts(c, r, 0.1, 0.1, {tuple(map(int, p)) for p in lay.links})
    assert len(pairs) == 0
    assert s.centres[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert s.centres[lay.ends[1], 0] == pytest.approx(s.length, abs=1e-12)


def test_horseshoe_links_are_the_intended_ones():
    g = HorseshoeGeometry(k1=1.7, k2=1.7, theta1=90.0, theta2=80.0, periods=1)
    s = build_scene(g)
    intended = {tuple(map(int, p)) for p in family_layout(g).links}
    # The adjusted pairs were moved apart, so the scene's links are the intended ones only.
    assert s.adjusted and {tuple(p) for p in s.links.tolist()} == intended
