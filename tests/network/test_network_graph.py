"""Boolean placement and the network graph at sizes the finite elements never see."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.network.graph import boolean_placement, build_network, coverage
from lmee_hpc.spec.random import RandomGeometry


def _g(**kw):
    base = dict(Lx=30.0, Ly=30.0, Lz=30.0, phi=0.35, seed=3, placement="boolean",
                max_droplets=10**7)
    return RandomGeometry(**{**base, **kw})


def test_boolean_placement_is_reproducible_and_has_the_boolean_density():
    c1, r1 = boolean_placement(_g())
    c2, r2 = boolean_placement(_g())
    assert np.array_equal(c1, c2) and np.array_equal(r1, r2)
    eta = -math.log(1 - 0.35)
    assert len(r1) == round(eta * 30 ** 3 / (4 / 3 * math.pi))
    # away from the faces (≥ 1 R) the covered fraction is the Boolean 1 − e^−η = φ; tolerance
    # 4 Monte Carlo standard errors plus 1/√N for the fixed count of centres
    phi, se = coverage(c1, r1, [2, -13, -13], [28, 13, 13], samples=100_000, seed=1)
    assert phi == pytest.approx(0.35, abs=4 * se + 1 / math.sqrt(len(r1)))


def test_lognormal_coverage_matches_a_brute_force_count():
    c, r = boolean_placement(_g(Lx=12.0, Ly=12.0, Lz=12.0,
                                radii={"law": "lognormal", "cv": 0.4}))
    lo, hi = np.array([0.0, -6, -6]), np.array([12.0, 6, 6])
    phi, _ = coverage(c, r, lo, hi, samples=4000, seed=2)
    pts = lo + (hi - lo) * np.random.Generator(np.random.PCG64(2)).random((4000, 3))
    brute = np.mean([np.any(np.linalg.norm(c - p, axis=1) < r) for p in pts])
    assert phi == brute  # the same points: exact agreement


def test_network_keeps_only_components_joining_the_electrodes():
    # a chain joining the faces, a cluster touching only x = 0, and an isolated pair
    c = np.array([[0, 0, 0], [1.5, 0, 0], [3, 0, 0], [4.5, 0, 0],
                  [0.5, 5, 0], [2, 5, 0], [2, 9, 0], [3.5, 9, 0]], dtype=float)
    net = build_network(c, np.ones(len(c)), 4.5)
    assert net.percolates and net.n == 4 and len(net.links) == 3
    assert list(net.lo) == [0] and list(net.hi) == [3]
    assert (net.n_placed, net.n_links_placed) == (8, 5)
    apart = build_network(c[[0, 1, 6, 7]], np.ones(4), 4.5)
    assert not apart.percolates and apart.n == 0
