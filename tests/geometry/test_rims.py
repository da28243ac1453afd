"""Rounded neck rims (lmee_hpc.geometry.rims): the profile, its volume against closed forms and
Monte Carlo, and the rule that lowers a rim that cannot exist."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.geometry.rims import (RIM_CROSSING, make_ring, plan_rims, ring_closed_form,
                                    ring_gain, rims_volume)

BIG_LO, BIG_HI = np.full(3, -20.0), np.full(3, 20.0)


def _two(k: float, rj: float = 1.0, direction=(1.0, 0.0, 0.0)):
    e = np.asarray(direction, float) / np.linalg.norm(direction)
    return np.array([[0.0, 0.0, 0.0], k * e]), np.array([1.0, rj])


def _monte_carlo(rings, centres, radii, lo, hi, n: int, seed: int = 0):
    """Volume of (∪ rings' added regions) ∩ box, outside every droplet, and its 1σ error."""
    rng = np.random.default_rng(seed)
    balls = [r.extent for r in rings]
    blo = np.max([np.min([c - rad for c, rad in balls], axis=0), lo], axis=0)
    bhi = np.min([np.max([c + rad for c, rad in balls], axis=0), hi], axis=0)
    vol, hits, total = float(np.prod(bhi - blo)), 0, 0
    for _ in range(n // 1_000_000):
        p = blo + (bhi - blo) * rng.random((1_000_000, 3))
        inside = np.zeros(len(p), dtype=bool)
        for ring in rings:
            inside |= ring.added(p)
        for c, r in zip(centres, radii):
            inside &= np.sum((p - c) ** 2, axis=1) >= r * r
        hits += int(inside.sum())
        total += len(p)
    return vol * hits / total, vol * math.sqrt(hits) / total


def test_rim_crosses_each_sphere_at_the_rim_angle():
    """Where the rim arc leaves a sphere, the outward normals of the liquid metal on the sphere
    (x/|x|) and on the rim (towards the rim centre) differ by RIM_CROSSING; the waist of the
    rounded neck r_f − ρ is wider than the sharp neck a, and the profile is ordered."""
    for k, rj in ((1.7, 1.0), (1.3, 0.6), (0.5, 1.0), (1.99, 1.0)):
        c, r = _two(k, rj)
        ring = make_ring(0, 1, c[0], c[1], r[0], r[1], 0.15)
        sf, rf = ring.centre
        for s_x, centre, radius in ((ring.s_i, 0.0, 1.0), (ring.s_j, k, rj)):
            x = np.array([s_x, float(ring.r_arc(s_x))])
            n_sphere = (x - [centre, 0.0]) / radius
            n_rim = (np.array([sf, rf]) - x) / ring.rho
            assert np.linalg.norm(x - [centre, 0.0]) == pytest.approx(radius, abs=1e-12)
            assert math.acos(np.clip(n_sphere @ n_rim, -1, 1)) == pytest.approx(RIM_CROSSING,
                                                                                  abs=1e-9)
        assert ring.s_i < ring.x_i < ring.s_j
        assert rf - ring.rho > ring.a


@pytest.mark.parametrize("k, rj", [(0.5, 1.0), (1.2, 1.0), (1.7, 1.0), (1.9, 1.0), (1.99, 1.0),
                                   (1.3, 0.6)])
def test_quadrature_reproduces_the_closed_form(k, rj):
    """One ring alone (no other droplet, no box face): the Gauss rule of rims_volume against the
    closed form π∫(r_arc² − r_union²) ds, to 1e-11 relative (the integrand is smooth on each half
    of the added region; measured ≤ 1e-14); the stated error (the rule at two orders) covers the
    true one and is below 1e-8 relative (measured ≤ 1.3e-9, at k = 1.99); and the same from either
    end of the link."""
    c, r = _two(k, rj, direction=(0.3, -0.5, 0.8))
    ring = make_ring(0, 1, c[0], c[1], r[0], r[1], 0.15)
    gains, err = rims_volume([ring], c, r, BIG_LO, BIG_HI)
    exact = ring_closed_form(ring)
    assert exact > 0.0
    assert gains[0] == pytest.approx(exact, rel=1e-11)
    assert abs(gains[0] - exact) <= err + 1e-12 * exact  # round-off of tiny rings
    assert err < 1e-8 * exact
    back = make_ring(1, 0, c[1], c[0], r[1], r[0], 0.15)
    assert ring_closed_form(back) == pytest.approx(exact, rel=1e-11)


def test_rims_that_meet_at_a_junction_are_counted_once():
    """Three mutually overlapping droplets (the junction of a pentahedral scene, θ = 40°): the
    three rims meet near the triple points. The sum of the ring gains (each ring counts what the
    earlier ones do not) against Monte Carlo with 1.2·10⁷ points: within 4σ (σ ≈ 1.3e-4 R³) plus
    the rule's own error estimate. The overlap is 3 % of the rims' volume (9e-4 R³, about 7σ),
    so a rule that counted it twice would fail."""
    ell = 1.7
    branch = ell * np.array([math.cos(math.radians(40)), math.sin(math.radians(40)), 0.0])
    other = ell * np.array([math.cos(math.radians(40)), 0.0, math.sin(math.radians(40))])
    c = np.array([[0.0, 0.0, 0.0], branch, other])
    r = np.ones(3)
    rings = [make_ring(0, 1, c[0], c[1], 1, 1, 0.1), make_ring(0, 2, c[0], c[2], 1, 1, 0.1),
             make_ring(1, 2, c[1], c[2], 1, 1, 0.1)]
    gains, err = rims_volume(rings, c, r, BIG_LO, BIG_HI)
    alone = sum(rims_volume([g], c, r, BIG_LO, BIG_HI)[0][0] for g in rings)
    mc, sigma = _monte_carlo(rings, c, r, BIG_LO, BIG_HI, 12_000_000)
    assert abs(alone - mc) > 4 * sigma  # the rims do overlap: counting it twice is seen
    assert gains.sum() == pytest.approx(mc, abs=4 * sigma + err)


def test_a_box_face_clips_a_ring_exactly():
    """A ring cut obliquely by a box face (the end faces of a steep path do this) and by a
    mirror plane through its axis: the exact arcs of the azimuth rule against Monte Carlo, and
    the mirror plane halves it exactly."""
    c, r = _two(1.7, direction=(1.0, 1.0, 0.0))
    ring = make_ring(0, 1, c[0], c[1], 1, 1, 0.15)
    lo, hi = np.array([0.55, -5.0, 0.0]), np.array([5.0, 5.0, 5.0])  # x = 0.55 cuts the ring
    gains, err = rims_volume([ring], c, r, lo, hi)
    mc, sigma = _monte_carlo([ring], c, r, lo, hi, 4_000_000)
    assert gains[0] == pytest.approx(mc, abs=4 * sigma + err)
    half, _ = rims_volume([ring], c, r, np.array([-5.0, -5.0, 0.0]), hi)
    assert half[0] == pytest.approx(0.5 * ring_closed_form(ring), rel=1e-10)


def test_ring_gain_after_nothing_is_the_ring_alone():
    c, r = _two(1.7)
    ring = make_ring(0, 1, c[0], c[1], 1, 1, 0.15)
    g, e = ring_gain(ring, [], c, r, BIG_LO, BIG_HI)
    assert g == pytest.approx(ring_closed_form(ring), rel=1e-11) and e < 1e-12


def test_plan_keeps_the_asked_rim_on_a_chain_and_sharp_when_asked():
    c = np.array([[i * 1.7, 0.0, 0.0] for i in range(5)])
    links = np.array([[i, i + 1] for i in range(4)])
    rings = plan_rims(c, np.ones(5), links, 0.15, g_min=0.1)
    assert [x.rho for x in rings] == [0.15] * 4
    assert not any(x.meets or x.reason for x in rings)
    sharp = plan_rims(c, np.ones(5), links, 0.0, g_min=0.1)
    assert [x.rho for x in sharp] == [0.0] * 4


def test_plan_lowers_a_rim_that_would_bridge_a_gap():
    """A small droplet (radius 0.25 R) over the groove of a neck, 0.1 R clear of both spheres,
    planned with g_min = 0.22 R: the rim of ρ = 0.15 R would come within 0.18 R of it, so that
    neck's rim is lowered until it keeps g_min, and the reason names the droplet; moved away, the
    droplet changes nothing."""
    k = 1.7
    y = math.sqrt((1.0 + 0.25 + 0.1) ** 2 - (k / 2) ** 2)
    c = np.array([[0, 0, 0], [k, 0, 0], [k / 2, y, 0]], float)
    r = np.array([1.0, 1.0, 0.25])
    links = np.array([[0, 1]])
    (ring,) = plan_rims(c, r, links, 0.15, g_min=0.22)
    assert 0.0 < ring.rho < 0.15 and "droplet 2" in ring.reason
    pts = ring.arc_points()
    assert np.min(np.linalg.norm(pts - c[2], axis=1) - 0.25) >= 0.22 - 1e-9
    far = c.copy()
    far[2, 1] += 3.0
    (same,) = plan_rims(far, r, links, 0.15, g_min=0.22)
    assert same.rho == 0.15


def test_mirror_image_necks_get_the_same_rim():
    """A scene symmetric in y (a chain that branches into two mirror arms, one arm crowded by an
    extra droplet and its mirror image): both arms get the same ρ."""
    k = 1.7
    arm = k * np.array([math.cos(math.radians(50)), math.sin(math.radians(50)), 0.0])
    crowd = arm + np.array([0.0, 2.15, 0.0])
    pts = [[0, 0, 0], arm, arm * [1, -1, 1], crowd, crowd * [1, -1, 1]]
    c = np.array(pts, float)
    links = np.array([[0, 1], [0, 2]])
    rings = plan_rims(c, np.ones(5), links, 0.15, g_min=0.1, mirror=("y",))
    assert rings[0].rho == rings[1].rho


def test_a_shallow_crease_gets_no_rim():
    """Equal droplets turn their surface by δ = 2 asin(d/2) at the neck: 30° at d = 0.5176 R.
    Deeper overlaps (d = 0.4 R: δ = 23°) stay as they are, with the reason; a neck just past the
    limit (d = 0.6 R: δ = 34.9°) keeps the asked ρ."""
    from lmee_hpc.geometry.rims import SHALLOW_CREASE, crease_angle

    assert math.degrees(crease_angle(2 * math.sin(math.radians(15)), 1.0, 1.0)) == \
        pytest.approx(30.0, abs=1e-9)
    assert SHALLOW_CREASE == pytest.approx(3 * RIM_CROSSING)
    for d, rho in ((0.4, 0.0), (0.6, 0.15)):
        c = np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0]])
        (ring,) = plan_rims(c, np.ones(2), np.array([[0, 1]]), 0.15, 0.1)
        assert ring.rho == rho
        assert ("crease" in ring.reason) == (rho == 0.0)
