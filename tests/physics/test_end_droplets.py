"""Terminals in the end droplets (``geometry.electrodes: end_droplets``).

1. A linear chain of one link between end-droplet terminals is, by construction, the link-law
   calibration scene ``pair`` at θ = 0 (same centres, box, terminals and mirror planes: the pair's
   gap and the chain's margin are both 3 R). The two must give the same Ω0 and G to round-off
   (1e-9 relative; they mesh the same CAD, measured equal to every printed digit).
2. A chain whose ends are free inclusions is not a chain gripped at its ends: a liquid inclusion
   in an incompressible matrix stretches more than the matrix along the load (Eshelby's
   concentration factor is 5/3 for a sphere), and so does a short chain of droplets that no grip
   holds. Measured at h = 0.6 R, λ 1 → 1.1 in one step (Debian 12): k = 1.7, n = 2 gives
   G = 1.9941 between end faces and 2.5108 between end droplets. Pinned to ±0.02 (the demo's G
   moves by about 1e-4 between releases; the rest is room for other meshes of the rims); the
   gap between the two, 0.52, is 26 times that.
"""

from __future__ import annotations

import pytest

from lmee_hpc.pipeline import run_scene
from lmee_hpc.spec import SceneSpec

pytestmark = pytest.mark.slow


def _run(geometry):
    return run_scene(SceneSpec.model_validate({
        "geometry": geometry, "loading": {"lambda_max": 1.1, "steps": 1}, "mesh": {"h": 0.6}}))


def test_one_link_between_end_droplets_is_the_pair_scene():
    pair = _run({"family": "pair", "k": 1.7, "theta": 0.0})
    chain = _run({"family": "linear", "k": 1.7, "n": 1, "electrodes": "end_droplets"})
    assert chain.omega0_dimless == pytest.approx(pair.omega0_dimless, rel=1e-9)
    assert chain.gauge_factor == pytest.approx(pair.gauge_factor, rel=1e-9)


def test_a_chain_with_free_ends_stretches_more_than_a_gripped_one():
    faces = _run({"family": "linear", "k": 1.7, "n": 2})
    ends = _run({"family": "linear", "k": 1.7, "n": 2, "electrodes": "end_droplets"})
    assert faces.gauge_factor == pytest.approx(1.9941, abs=0.02)
    assert ends.gauge_factor == pytest.approx(2.5108, abs=0.02)
    assert ends.gauge_factor > faces.gauge_factor + 0.3
