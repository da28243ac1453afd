"""Random clusters: reproducible placement (pinned hashes), rules obeyed, percolation outcomes.

Hashes are of the centres rounded to 1e-8R, so a last-bit difference in a libm function on
another platform cannot change them, while any change of the placement process does. φ is
checked exactly (the placement's running sum of exact increments against the union of all
droplets, 1e-9 relative) and against its bound: at most one droplet volume above the target.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from pydantic import ValidationError

from lmee_hpc.geometry import build_scene
from lmee_hpc.geometry.graph import neck_radius, overlap_links
from lmee_hpc.geometry.nearcontact import find_near_contacts
from lmee_hpc.geometry.random import place_droplets
from lmee_hpc.spec.random import RandomGeometry
from lmee_hpc.spec.scene import SceneSpec

SMALL = dict(Lx=8.0, Ly=8.0, Lz=8.0, phi=0.3)


def _hash(c: np.ndarray) -> str:
    return hashlib.sha256(np.round(c, 8).tobytes()).hexdigest()[:16]


@pytest.mark.parametrize("kw,digest,count", [
    (dict(seed=0), "8326276cc1561c03", 48),
    (dict(seed=1, process="cherry_pit"), "73556223c3e56cda", 47),
    (dict(seed=2, radii={"law": "lognormal", "mean": 1.0, "cv": 0.3}), "21bfca8c584073b5", 41),
])
def test_pinned_centres(kw, digest, count):
    p = place_droplets(RandomGeometry(**SMALL, **kw))
    assert len(p.centres) == count
    assert _hash(p.centres) == digest
    assert p.radii.min() >= 0.3 and p.radii.max() <= 3.0


def test_reproducible_and_seed_dependent():
    a = place_droplets(RandomGeometry(**SMALL, seed=5))
    b = place_droplets(RandomGeometry(**SMALL, seed=5))
    c = place_droplets(RandomGeometry(**SMALL, seed=6))
    np.testing.assert_array_equal(a.centres, b.centres)
    assert len(a.centres) != len(c.centres) or not np.allclose(a.centres, c.centres)


@pytest.mark.parametrize("process", ["penetrable", "cherry_pit"])
def test_phi_and_rules(process):
    g = RandomGeometry(**SMALL, seed=3, process=process, mechanics_droplets="all")
    placed = place_droplets(g)
    s = build_scene(g)
    net = s.network
    vol_d = 8.0 ** 3
    assert net.removed == 0
    assert net.phi_achieved * vol_d == pytest.approx(placed.volume, rel=1e-9)
    assert g.phi <= net.phi_achieved < g.phi + 4.0 / 3.0 * math.pi / vol_d
    c, r = net.centres, net.radii
    # Laterally inside the composite region; x within [0, Lx].
    assert np.all(np.abs(c[:, 1]) <= 4.0 - r + 1e-12) and np.all(np.abs(c[:, 2]) <= 4.0 - r + 1e-12)
    assert np.all((c[:, 0] >= 0) & (c[:, 0] <= 8.0))
    # No near-tangent pair at all (the rule applied to every pair, resolved by rejection).
    assert len(find_near_contacts(c, r, g.a_min, g.g_min)[0]) == 0
    d = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(len(r)) * 1e9
    if process == "cherry_pit":
        assert np.all(d >= g.hard_core * (r[:, None] + r[None]) - 1e-12)
    else:
        assert np.all(d >= 0.25 * np.minimum(r[:, None], r[None]) - 1e-12)
    for i, j in overlap_links(c, r):
        assert neck_radius(d[i, j], r[i], r[j]) >= g.a_min - 1e-9
    # End faces: every cut is at least a_min wide, every miss at least g_min.
    for h in np.concatenate([c[:, 0], 8.0 - c[:, 0]]):
        assert h <= math.sqrt(1 - g.a_min ** 2) + 1e-9 or h >= 1 + g.g_min - 1e-9


def test_percolating_scene_holds_backbone():
    g = RandomGeometry(Lx=8.0, Ly=8.0, Lz=8.0, phi=0.45, seed=0)
    s = build_scene(g)
    net = s.network
    assert s.percolates and s.path is not None
    assert s.n_droplets == len(net.backbone) > 0
    np.testing.assert_array_equal(s.centres, net.centres[list(net.backbone)])
    assert set(net.backbone) <= set(net.spanning)
    assert s.path.backbone == tuple(range(s.n_droplets))  # the scene is its own backbone
    assert s.box_lo[0] == 0 and s.box_hi[0] == 8.0
    np.testing.assert_allclose(s.box_hi[1:], 4.0 + g.margin)
    assert s.mirror == () and math.isnan(s.family_gamma)
    assert 0 < net.backbone_fraction <= 1 and net.coordination_number > 0
    assert s.path.tortuosity >= 1.0


def test_not_percolating_is_a_result():
    g = RandomGeometry(Lx=30.0, Ly=6.0, Lz=6.0, phi=0.08, seed=0)
    s = build_scene(g)
    assert not s.percolates and s.path is None
    assert s.n_droplets == 0 and s.network.backbone == ()
    s_all = build_scene(g.model_copy(update={"mechanics_droplets": "all"}))
    assert not s_all.percolates and s_all.n_droplets == len(s_all.network.radii) > 0


def test_random_in_scene_spec():
    spec = SceneSpec(geometry={"family": "random", "phi": 0.2, "Lx": 6, "Ly": 6, "Lz": 6})
    assert isinstance(spec.geometry, RandomGeometry)
    assert build_scene(spec.geometry).family == "random"


@pytest.mark.parametrize("bad", [dict(phi=0.7), dict(phi=0.0), dict(seed=-1), dict(hard_core=1.0),
                                 dict(radii={"law": "lognormal", "mean": 1, "cv": 0.2,
                                             "min_radius": 1.5}),
                                 dict(mechanics_droplets="some"), dict(unknown=1)])
def test_spec_rejects(bad):
    with pytest.raises(ValidationError):
        RandomGeometry(**bad)


def test_list_radii_cycle():
    g = RandomGeometry(**SMALL, radii={"law": "list", "values": [0.8, 1.2]})
    r = place_droplets(g).radii
    np.testing.assert_array_equal(r, np.resize([0.8, 1.2], len(r)))
