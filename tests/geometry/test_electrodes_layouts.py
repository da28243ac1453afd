"""Terminals in the end droplets (``electrodes: end_droplets``) and the horseshoe's link orders and
repeated halves.

Positions, normals and γ are closed-form trigonometry: compared to 1e-12 (round-off of a few
dozen floating-point operations).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from lmee_hpc.errors import GeometryInvalid
from lmee_hpc.geometry import build_scene
from lmee_hpc.geometry.families import family_layout, horseshoe_gamma
from lmee_hpc.spec.scene import (DiamondGeometry, HorseshoeGeometry, LinearGeometry,
                                 SawtoothGeometry)

GAMMA_147 = dict(k1=1.7, k2=1.9, theta1=60.0, theta2=40.0)


def _no_droplet_reaches_a_face(s, margin=3.0):
    x, r = s.centres[:, 0], s.radii
    assert (x - r).min() == pytest.approx(margin, abs=1e-12)
    assert s.length - (x + r).max() == pytest.approx(margin, abs=1e-12)


def test_linear_chain_between_end_droplets():
    faces = build_scene(LinearGeometry(k=1.7, n=3))
    ends = build_scene(LinearGeometry(k=1.7, n=3, electrodes="end_droplets"))
    assert faces.terminals == ()
    assert ends.length == pytest.approx(3 * 1.7 + 2.0 + 6.0, abs=1e-12)
    _no_droplet_reaches_a_face(ends)
    (c0, r0, n0), (c1, r1, n1) = ends.terminals
    np.testing.assert_allclose(c0, ends.centres[0], atol=1e-12)
    np.testing.assert_allclose(c1, ends.centres[-1], atol=1e-12)
    assert (r0, r1) == (1.0, 1.0)
    assert n0 == (-1.0, 0.0, 0.0) and n1 == (1.0, 0.0, 0.0)
    assert ends.mirror == ("y", "z")  # both terminals are their own mirror images
    assert ends.path.nodes == (0, 1, 2, 3)
    assert ends.path.tortuosity == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(ends.centres[:, 1:], faces.centres[:, 1:], atol=1e-12)
    np.testing.assert_allclose(np.diff(ends.centres[:, 0]), np.diff(faces.centres[:, 0]),
                               atol=1e-12)


def test_sawtooth_terminal_faces_away_from_its_link():
    s = build_scene(SawtoothGeometry(k=1.7, theta=40.0, n=4, electrodes="end_droplets"))
    _no_droplet_reaches_a_face(s)
    t = math.radians(40.0)
    np.testing.assert_allclose(s.terminals[0][2], (-math.cos(t), -math.sin(t), 0.0), atol=1e-12)
    np.testing.assert_allclose(s.terminals[1][2], (math.cos(t), -math.sin(t), 0.0), atol=1e-12)
    assert s.mirror == ("z",)


def test_diamond_junction_terminal_is_the_mean_of_its_branches():
    s = build_scene(DiamondGeometry(k=1.7, theta=40.0, n=2, electrodes="end_droplets"))
    assert s.terminals[0][2] == (-1.0, 0.0, 0.0)
    assert s.terminals[1][2] == (1.0, 0.0, 0.0)
    assert s.mirror == ("y", "z")


def test_horseshoe_end_droplets_keep_the_whole_meander():
    """Between end faces the γ = 1.47 path skips droplet 1 (x = 0 cuts droplets 0 and 2); between
    terminals in droplets 0 and 8 it runs from 0 to 8 through 1 (and skips droplets 2 and 6 by
    the accidental links 1–3 and 5–7 of that layout)."""
    faces = build_scene(HorseshoeGeometry(**GAMMA_147))
    ends = build_scene(HorseshoeGeometry(**GAMMA_147, electrodes="end_droplets"))
    assert 1 not in faces.path.nodes
    assert ends.path.nodes == (0, 1, 3, 4, 5, 7, 8)
    assert {(1, 3), (5, 7)} <= {tuple(map(int, p)) for p in ends.links}
    _no_droplet_reaches_a_face(ends)
    t2 = math.radians(40.0)
    np.testing.assert_allclose(ends.terminals[0][2], (-math.cos(t2), -math.sin(t2), 0.0),
                               atol=1e-12)
    assert ends.mirror == ("z",)


def _valid_orders(halves):
    for perm in itertools.permutations("ABCD"):
        g = HorseshoeGeometry(**GAMMA_147, link_order="".join(perm), halves=halves, periods=2)
        try:
            yield g, build_scene(g)
        except GeometryInvalid:
            continue


def test_every_link_order_is_the_same_family():
    """Reordering the links of a half-period changes neither the links' set nor the net advance
    per half-period, so the family γ is the same for every order."""
    gamma = horseshoe_gamma(1.7, 1.9, 60.0, 40.0)
    seen = 0
    for g, s in _valid_orders("mirrored"):
        c = family_layout(g).centres
        assert s.family_gamma == pytest.approx(gamma, abs=1e-12)
        steps = np.diff(c, axis=0)
        lengths = sorted(np.round(np.linalg.norm(steps[:4], axis=1), 12))
        assert lengths == [1.7, 1.9, 1.9, 1.9]
        advance = 2 * 1.9 * math.cos(math.radians(40.0)) + 1.9 - 1.7 * math.cos(math.radians(60))
        assert c[4, 0] - c[0, 0] == pytest.approx(advance, abs=1e-12)
        assert c[8, 1] == pytest.approx(c[0, 1], abs=1e-12)  # mirrored halves come back
        seen += 1
    assert seen >= 5


def test_repeated_halves_climb_by_the_steep_link():
    g = HorseshoeGeometry(**GAMMA_147, halves="repeated", periods=2)
    c = family_layout(g).centres
    rise = 1.7 * math.sin(math.radians(60.0))
    np.testing.assert_allclose(c[[4, 8, 12, 16], 1] - c[0, 1], rise * np.arange(1, 5),
                               atol=1e-12)
    np.testing.assert_allclose(np.diff(c[0:5], axis=0), np.diff(c[4:9], axis=0), atol=1e-12)
    build_scene(g)  # a valid scene


def test_an_order_that_runs_behind_the_face_names_the_geometry():
    # B first: the steep link goes back in x (θ₁ = 60°), behind the face x = 0.
    with pytest.raises(GeometryInvalid, match="end face"):
        build_scene(HorseshoeGeometry(**GAMMA_147, link_order="BACD"))
