"""Deterministic families: droplet counts, intended links, box, mirror planes, family γ.

Tolerances: positions and γ are closed-form trigonometry, so comparisons are to 1e-12 (round-off
of a few dozen floating-point operations); the paper's horseshoe γ values are quoted to two
decimals, hence 0.01 (half a unit in the last quoted place would be 0.005; they round to ours).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.geometry import build_scene
from lmee_hpc.geometry.families import family_layout, horseshoe_gamma
from lmee_hpc.spec.scene import (CustomGeometry, CylinderGeometry, DiamondGeometry,
                                 HorseshoeGeometry, LinearGeometry, PentahedralGeometry,
                                 RectangularGeometry, SawtoothGeometry, TetrahedralGeometry)


def _pairs(a) -> set[tuple[int, int]]:
    return {(int(i), int(j)) for i, j in np.asarray(a).reshape(-1, 2)}


def _scene_links_match(scene, geometry):
    """Scene links = intended links ∪ accidental overlaps, and every intended link is present."""
    intended = _pairs(family_layout(geometry).links)
    links = _pairs(scene.links)
    assert intended <= links
    c, r = scene.centres, scene.radii
    for i, j in links - intended:  # accidental links really overlap
        assert np.linalg.norm(c[i] - c[j]) < r[i] + r[j]
    return intended, links


def _check_box(scene, margin=3.0):
    c, r = scene.centres, scene.radii
    assert scene.box_lo[0] == 0.0
    assert scene.box_hi[0] == pytest.approx(c[:, 0].max(), abs=1e-12)
    assert c[:, 0].min() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(scene.box_lo[1:], (c - r[:, None]).min(axis=0)[1:] - margin,
                               atol=1e-12)
    np.testing.assert_allclose(scene.box_hi[1:], (c + r[:, None]).max(axis=0)[1:] + margin,
                               atol=1e-12)
    # The lateral box is always centred on the axis, so y = 0 / z = 0 are the candidate planes.
    np.testing.assert_allclose(scene.box_lo[1:], -scene.box_hi[1:], atol=1e-12)


def test_cylinder():
    s = build_scene(CylinderGeometry(r=0.5, length=6.0, margin=3.0))
    assert s.centres.shape == (0, 3) and s.n_droplets == 0 and s.links.shape == (0, 2)
    assert s.cylinder_radius == 0.5 and s.length == 6.0
    np.testing.assert_allclose(s.box_lo, [0, -3.5, -3.5])
    np.testing.assert_allclose(s.box_hi, [6, 3.5, 3.5])
    assert s.mirror == ("y", "z") and s.family_gamma == math.inf and s.path is None


@pytest.mark.parametrize("n", [1, 4, 9])
def test_linear(n):
    g = LinearGeometry(k=1.7, n=n)
    s = build_scene(g)
    assert s.n_droplets == n + 1
    np.testing.assert_allclose(s.centres[:, 0], 1.7 * np.arange(n + 1), atol=1e-12)
    np.testing.assert_allclose(s.centres[:, 1:], 0.0, atol=0)
    assert s.length == pytest.approx(1.7 * n)
    intended, links = _scene_links_match(s, g)
    assert links == intended == {(i, i + 1) for i in range(n)}
    assert s.family_gamma == math.inf and s.mirror == ("y", "z")
    assert s.path.gamma_path == math.inf
    assert s.path.tortuosity == pytest.approx(1.0, abs=1e-12)
    assert s.path.nodes == tuple(range(n + 1)) and s.path.n_necks == n
    np.testing.assert_allclose(s.path.neck_radii, math.sqrt(1 - 1.7 ** 2 / 4), atol=1e-12)
    assert s.path.backbone == tuple(range(n + 1))
    _check_box(s)


@pytest.mark.parametrize("theta", [20.0, 40.0, 50.0])
def test_sawtooth_gamma_path_is_cot_theta(theta):
    g = SawtoothGeometry(k=1.7, theta=theta, n=6)
    s = build_scene(g)
    assert s.n_droplets == 7
    intended, links = _scene_links_match(s, g)
    assert links == intended
    cot = 1.0 / math.tan(math.radians(theta))
    assert s.family_gamma == pytest.approx(cot, rel=1e-12)
    assert s.path.gamma_path == pytest.approx(cot, rel=1e-12)
    assert s.path.tortuosity == pytest.approx(1.0 / math.cos(math.radians(theta)), rel=1e-12)
    assert s.mirror == ("z",)  # a zig-zag is not invariant under y → −y
    _check_box(s)


def test_sawtooth_accidental_links():
    # θ = 60°: droplets i and i + 2 are 2ℓcosθ = ℓ apart, so they overlap too (computed, not
    # assumed).
    g = SawtoothGeometry(k=1.7, theta=60.0, n=6)
    s = build_scene(g)
    intended, links = _scene_links_match(s, g)
    assert links - intended == {(i, i + 2) for i in range(5)}


def test_sawtooth_85_degrees_is_valid():
    s = build_scene(SawtoothGeometry(k=1.7, theta=85.0, n=4))
    assert s.n_droplets == 5 and s.path is not None
    # i and i + 2 are only 2ℓcos85° ≈ 0.30R apart: deep, accidental, but not degenerate.
    assert (0, 2) in _pairs(s.links)


@pytest.mark.parametrize("k1,k2,t1,t2,paper", [(1.7, 1.7, 90, 80, 0.68), (1.7, 1.9, 60, 40, 1.47),
                                               (1.7, 1.9, 50, 25, 2.02)])
def test_horseshoe_gamma_paper_cases(k1, k2, t1, t2, paper):
    assert horseshoe_gamma(k1, k2, t1, t2) == pytest.approx(paper, abs=0.01)
    s = build_scene(HorseshoeGeometry(k1=k1, k2=k2, theta1=t1, theta2=t2, periods=1))
    assert s.family_gamma == pytest.approx(paper, abs=0.01)


def test_horseshoe_linear_limit():
    assert horseshoe_gamma(1.7, 1.7, 180.0, 0.0) == math.inf


@pytest.mark.parametrize("periods", [1, 2, 3])
def test_horseshoe_layout(periods):
    g = HorseshoeGeometry(k1=1.7, k2=1.9, theta1=60, theta2=40, periods=periods)
    s = build_scene(g)
    assert s.n_droplets == 8 * periods + 1
    intended, links = _scene_links_match(s, g)
    assert intended == {(i, i + 1) for i in range(8 * periods)}
    # Half-period links: (ℓ₂, θ₂), (ℓ₁, 180° − θ₁), (ℓ₂, 0°), (ℓ₂, −θ₂), then mirrored in y.
    lay = family_layout(g).centres
    steps = np.diff(lay, axis=0)
    ang = np.degrees(np.arctan2(steps[:, 1], steps[:, 0]))
    np.testing.assert_allclose(ang[:8], [40, 120, 0, -40, -40, -120, 0, 40], atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(steps[:8], axis=1),
                               [1.9, 1.7, 1.9, 1.9, 1.9, 1.7, 1.9, 1.9], atol=1e-12)
    assert s.mirror == ("z",)
    assert s.centres[-1, 0] == pytest.approx(s.length)
    _check_box(s)


@pytest.mark.parametrize("m,p,periods", [(2, 2, 1), (1, 3, 2), (3, 1, 1)])
def test_rectangular(m, p, periods):
    g = RectangularGeometry(k=1.7, m=m, p=p, periods=periods)
    s = build_scene(g)
    nlinks = 2 * (m + p) * periods
    assert s.n_droplets == nlinks + 1
    assert s.family_gamma == pytest.approx(p / m)
    intended, _ = _scene_links_match(s, g)
    assert intended == {(i, i + 1) for i in range(nlinks)}
    assert s.length == pytest.approx(1.7 * 2 * p * periods)
    assert s.centres[-1, 0] == pytest.approx(s.length)
    assert s.mirror == ("z",)
    _check_box(s)


@pytest.mark.parametrize("cls,nb,mirror", [(DiamondGeometry, 2, ("y", "z")),
                                           (TetrahedralGeometry, 3, ("z",)),
                                           (PentahedralGeometry, 4, ("y", "z"))])
@pytest.mark.parametrize("n", [1, 3])
def test_branched(cls, nb, mirror, n):
    g = cls(k=1.7, theta=30.0, n=n)
    s = build_scene(g)
    assert s.n_droplets == (n + 1) + nb * n
    intended, _ = _scene_links_match(s, g)
    assert len(intended) == 2 * nb * n
    assert s.family_gamma == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert s.length == pytest.approx(2 * n * 1.7 * math.cos(math.radians(30)))
    assert s.mirror == mirror
    # Every branch is at distance ℓ from both its junctions (no adjustment at θ = 30°).
    assert s.adjusted == ()
    for i, j in intended:
        assert np.linalg.norm(s.centres[i] - s.centres[j]) == pytest.approx(1.7, abs=1e-12)
    assert len(s.path.backbone) == s.n_droplets
    _check_box(s)


def test_tetrahedral_branch_along_plus_y():
    lay = family_layout(TetrahedralGeometry(k=1.7, theta=30.0, n=1))
    br = lay.centres[2:]
    rho = 1.7 * math.sin(math.radians(30))
    np.testing.assert_allclose(br[0], [1.7 * math.cos(math.radians(30)), rho, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.hypot(br[:, 1], br[:, 2]), rho, atol=1e-12)


def test_custom_centres_shifted_and_centred():
    g = CustomGeometry(centres=[(5.0, 1.0, 0.0), (6.5, 1.0, 0.0), (8.0, 1.0, 0.0)])
    s = build_scene(g)
    np.testing.assert_allclose(s.centres, [[0, 0, 0], [1.5, 0, 0], [3, 0, 0]], atol=1e-12)
    assert s.length == pytest.approx(3.0)
    assert s.mirror == ("y", "z") and math.isnan(s.family_gamma)


def test_custom_radii_and_length():
    g = CustomGeometry(centres=[(0, 0, 0), (1.5, 0, 0), (3.2, 0, 0)], radii=[1.0, 0.8, 1.2],
                       length=3.5)
    s = build_scene(g)
    np.testing.assert_allclose(s.radii, [1.0, 0.8, 1.2])
    assert s.length == 3.5
    assert s.path.nodes == (0, 1, 2)
    # The last centre is 0.3R short of x = L: τ adds that straight run.
    assert s.path.tortuosity == pytest.approx(1.0, abs=1e-12)
