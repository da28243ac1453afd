"""union_volume against closed forms (1e-6, required; achieved ~1e-13) and Monte Carlo.

The method is exact up to a Gauss–Legendre rule on analytic integrands, so closed-form oracles are
checked at 1e-10 relative (well inside the 1e-6 the mesher needs; round-off of a few hundred
terms is ~1e-14). Monte Carlo estimates have standard error σ = V_box·√(f(1 − f)/N); they are
checked at 4σ (false-failure probability ≈ 6e-5 per check, seeds fixed so the test is
deterministic anyway).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lmee_hpc.geometry import build_scene
from lmee_hpc.geometry.volume import (cylinder_volume, lens_volume, scene_lm_volume,
                                      sphere_cap_volume, union_area_2d, union_volume)
from lmee_hpc.spec.scene import CylinderGeometry, LinearGeometry

BIG_LO, BIG_HI = [-10.0] * 3, [10.0] * 3
SPHERE = 4.0 / 3.0 * math.pi
REL = 1e-10


def test_single_sphere():
    assert union_volume([[0.3, -0.2, 0.1]], [1.3], BIG_LO, BIG_HI) == pytest.approx(
        SPHERE * 1.3 ** 3, rel=REL)


@pytest.mark.parametrize("lo,fraction", [([0, -5, -5], 1 / 2), ([0, 0, -5], 1 / 4),
                                         ([0, 0, 0], 1 / 8)])
def test_sphere_cut_by_planes_through_centre(lo, fraction):
    assert union_volume([[0, 0, 0]], [1.0], lo, [5, 5, 5]) == pytest.approx(SPHERE * fraction,
                                                                             rel=REL)


@pytest.mark.parametrize("h", [-0.7, -0.2, 0.35, 0.9])
def test_sphere_cut_by_one_plane(h):
    # Plane x = h·R through a unit sphere at the origin; keep x ≤ h (box_hi face).
    v = union_volume([[0, 0, 0]], [1.0], [-5, -5, -5], [h, 5, 5])
    assert v == pytest.approx(SPHERE - sphere_cap_volume(1.0, h), rel=REL)
    # The same cut seen from the box_lo face.
    v = union_volume([[0, 0, 0]], [1.0], [h, -5, -5], [5, 5, 5])
    assert v == pytest.approx(sphere_cap_volume(1.0, h), rel=REL)


@pytest.mark.parametrize("d", [0.0, 0.2, 0.5, 1.0, 1.7, 1.99, 2.5])
@pytest.mark.parametrize("r2", [1.0, 0.6])
def test_two_sphere_lens(d, r2):
    u = np.array([1.0, 0.3, -0.5]) / math.sqrt(1.34)
    v = union_volume([[0, 0, 0], d * u], [1.0, r2], BIG_LO, BIG_HI)
    exact = SPHERE * (1 + r2 ** 3) - lens_volume(1.0, r2, d)
    assert v == pytest.approx(exact, rel=REL)


def test_identical_spheres_count_once():
    assert union_volume([[0, 0, 0]] * 3, [1.0] * 3, BIG_LO, BIG_HI) == pytest.approx(SPHERE,
                                                                                    rel=REL)


@pytest.mark.parametrize("k,n", [(1.7, 6), (1.2, 4), (1.99, 3)])
def test_linear_chain_closed_form(k, n):
    # k ≥ 1: only neighbours overlap and no lens is cut by the end faces.
    s = build_scene(LinearGeometry(k=k, n=n))
    exact = (n + 1) * SPHERE - n * lens_volume(1, 1, k) - 2 * SPHERE / 2
    assert scene_lm_volume(s) == pytest.approx(exact, rel=REL)


def test_translation_and_scale_invariance():
    rng = np.random.default_rng(7)
    c, r = rng.uniform(0, 4, (40, 3)), rng.uniform(0.4, 1.0, 40)
    v = union_volume(c, r, [0, 0, 0], [4, 4, 4])
    shift = np.array([3.1, -2.0, 0.7])
    assert union_volume(c + shift, r, shift, shift + 4) == pytest.approx(v, rel=1e-12)
    assert union_volume(2.5 * c, 2.5 * r, [0, 0, 0], [10, 10, 10]) == pytest.approx(
        2.5 ** 3 * v, rel=1e-12)


def _monte_carlo(c, r, lo, hi, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pts = lo + (hi - lo) * rng.random((n, 3))
    # Every sphere within reach of a point is among its len(c) nearest centres.
    dist, idx = cKDTree(c).query(pts, k=len(c))
    inside = np.any(dist < r[idx], axis=1)
    f = inside.mean()
    box = float(np.prod(hi - lo))
    return f * box, box * math.sqrt(f * (1 - f) / n)


@pytest.mark.parametrize("seed", [1, 2])
def test_random_sets_against_monte_carlo(seed):
    # 60 polydisperse spheres crossing all six faces of a 5³ box.
    rng = np.random.default_rng(seed)
    c, r = rng.uniform(-0.5, 5.5, (60, 3)), rng.uniform(0.4, 1.3, 60)
    v = union_volume(c, r, [0, 0, 0], [5, 5, 5])
    mc, sigma = _monte_carlo(c, r, [0, 0, 0], [5, 5, 5], 200_000, seed + 100)
    assert abs(v - mc) < 4 * sigma


def test_union_area_2d():
    # One disc in a large rectangle, a disc cut through its centre, two overlapping discs.
    assert union_area_2d([[0, 0]], [1.0], [-5, -5], [5, 5]) == pytest.approx(math.pi, rel=REL)
    assert union_area_2d([[0, 0]], [1.0], [0, 0], [5, 5]) == pytest.approx(math.pi / 4, rel=REL)
    d = 1.2
    lens2d = 2 * math.acos(d / 2) - d / 2 * math.sqrt(4 - d * d)
    assert union_area_2d([[0, 0], [d, 0]], [1, 1], [-5, -5], [5, 5]) == pytest.approx(
        2 * math.pi - lens2d, rel=REL)


def test_cylinder_volume():
    s = build_scene(CylinderGeometry(r=0.5, length=6.0))
    assert scene_lm_volume(s) == pytest.approx(math.pi * 0.25 * 6.0, rel=REL)
    # A cylinder wider than the box keeps only the box's cross-section.
    assert cylinder_volume(3.0, [0, -1, -1], [2, 1, 1]) == pytest.approx(8.0, rel=REL)


def test_300_spheres_fast():
    rng = np.random.default_rng(3)
    c, r = rng.uniform(0, 9, (300, 3)), np.ones(300)
    t0 = time.perf_counter()
    union_volume(c, r, [0, 0, 0], [9, 9, 9])
    # A guard against an algorithm of the wrong order (inclusion–exclusion over 300 spheres
    # would not finish), not a timing: 0.64 s measured on a quiet core, 10 s allowed for load.
    assert time.perf_counter() - t0 < 10.0


@pytest.mark.parametrize("theta", [10.0, 20.0, 25.0, 30.0, 34.0])
def test_mirror_plane_through_a_neck(theta):
    """Two mirror-image balls cut by their own mirror plane (y = 0, the plane of their neck) and
    by z = 0, as the reduced box of a diamond with overlapping branches does (centres
    (ℓcos θ, ±ℓ sin θ, 0), ℓ = 1.7): one quarter of the union, 2·(4π/3) − lens. The cap circles
    of the other ball and of the face coincide there; whether round-off put one inside the other
    decided whether they were counted twice (θ = 20°: 2.0385 instead of 1.8576)."""
    x, y = 1.7 * math.cos(math.radians(theta)), 1.7 * math.sin(math.radians(theta))
    d = float(np.linalg.norm([0.0, 2.0 * y, 0.0]))
    c = [[x, y, 0.0], [x, -y, 0.0]]
    exact = (2 * SPHERE - lens_volume(1.0, 1.0, d)) / 4.0
    assert union_volume(c, [1.0, 1.0], [0.0, 0.0, 0.0], [6.0, 4.0, 4.0]) == pytest.approx(
        exact, rel=REL)
    # the same union clipped only by z = 0: half of it, with no coincident circles
    half = union_volume(c, [1.0, 1.0], [0.0, -4.0, 0.0], [6.0, 4.0, 4.0])
    assert half == pytest.approx(2.0 * exact, rel=REL)


@pytest.mark.parametrize("theta", [20.0, 30.0])
def test_diamond_with_overlapping_branches_meshes(theta):
    """The diamond below θ = arcsin(1/k) (36° at k = 1.7): its mirror-image branch droplets
    overlap, their neck lies in the mirror plane y = 0, and the CAD volume check must pass."""
    from mpi4py import MPI

    from lmee_hpc.mesh import build_mesh
    from lmee_hpc.spec import SceneSpec

    spec = SceneSpec.model_validate({"geometry": {"family": "diamond", "k": 1.7,
                                                  "theta": theta, "n": 1},
                                     "mesh": {"h": 0.6}})
    ms = build_mesh(build_scene(spec.geometry), spec.mesh, MPI.COMM_WORLD)
    assert len(ms.lm_clusters) == 1
