"""Stability of the accepted equilibria from the inertia of MUMPS's LDLᵀ factors."""

from __future__ import annotations

import pytest

from lmee_hpc.pipeline import run_scene

from .scenes import spec

pytestmark = pytest.mark.mpi  # the counts are global: also on 2 ranks


@pytest.mark.parametrize("lm_model", ["fluid_cavity", "soft_solid"])
def test_small_stretch_is_stable(lm_model):
    """A three-droplet chain at λ ≤ 1.2 is a stable equilibrium: the saddle-point Jacobian has
    exactly as many negative eigenvalues as active pressure constraints (elastomer and LM
    pressures, plus the cavity volume), so the excess is 0 — a miscount of either side by one
    dof would show here."""
    r = run_scene(spec({"family": "linear", "k": 1.7, "n": 2}, material={"lm_model": lm_model}))
    st = r.checks["stability"]
    assert st["checked"] is True
    assert st["max_negative_modes"] == 0
    assert st["first_unstable_lambda"] is None
    assert not any("unstable" in w for w in r.warnings)


def test_iterative_solver_does_not_claim_a_check():
    r = run_scene(spec({"family": "linear", "k": 1.7, "n": 2}, lambda_max=1.1, steps=1,
                       solver={"mechanics": "iterative"}))
    assert r.checks["stability"]["checked"] is False


def test_thin_neck_chain_loses_stability_at_its_neck_edge():
    """A k = 1.9 three-droplet chain (neck radius 0.31 R, h = 0.6 R) is unstable by λ = 1.4
    (measured on Debian 12: from λ = 1.3 on). The run stays DONE, warns, and locates the
    softest mode (inverse iteration on the factorised constrained tangent): its peak node must
    lie on one of the two neck circles (distance below 0.1 R) and most of it at the necks
    (≥ 80 % of Σ|z|² within 0.25 R of a neck circle; the two necks are alike, so the mode may
    be shared between them, as on Debian 13's mesh). A wrong constraint projection or a lost
    MPI reduction would put the peak elsewhere or spread the mode over the chain. Sharp necks
    (``neck_fillet: 0``): the instability is that of the sharp rim (with the default rims the
    same chain stays stable, tests/physics/test_rims.py)."""
    r = run_scene(spec({"family": "linear", "k": 1.9, "n": 2}, lambda_max=1.4, steps=4,
                       mesh={"neck_fillet": 0.0}))
    st = r.checks["stability"]
    assert st["first_unstable_lambda"] is not None and st["max_negative_modes"] >= 1
    mode = st["softest_mode"]
    assert mode["neck"] in ([0, 1], [1, 2])
    assert mode["neck_distance"] < 0.1
    assert mode["near_necks"] >= 0.8, mode
    assert any("neck circle" in w for w in r.warnings)


def test_mode_message_says_whether_the_neck_is_rounded():
    """The sentence that locates a softest mode names the sharp-edge mode only at a sharp neck:
    at a rounded one it gives the rim's ρ (a stub stands in for the factorised tangent)."""
    from types import SimpleNamespace

    import numpy as np

    from lmee_hpc.geometry.rims import make_ring
    from lmee_hpc.pipeline import _locate_mode

    centres = np.array([[0.0, 0.0, 0.0], [1.7, 0.0, 0.0]])
    scene = SimpleNamespace(centres=centres, radii=np.ones(2), links=np.array([[0, 1]]))
    a = np.sqrt(1.0 - 0.85 ** 2)  # a point on the neck circle
    mech = SimpleNamespace(NECK_BAND=0.25, softest_mode=lambda dist: {
        "at": np.array([0.85, a, 0.0]), "near_necks": 0.9, "r90": 0.2})
    sharp = _locate_mode(mech, scene, [make_ring(0, 1, centres[0], centres[1], 1.0, 1.0, 0.0)])
    assert "sharp neck edges" in sharp["where"] and sharp["neck"] == [0, 1]
    round_ = _locate_mode(mech, scene, [make_ring(0, 1, centres[0], centres[1], 1.0, 1.0, 0.12)])
    assert "sharp" not in round_["where"].replace("not the sharp-edge", "")
    assert "ρ = 0.12 R" in round_["where"]
    # a neck the rim plan left sharp gives the plan's reason, not the advice to round it
    why = "no rim: the crease turns by 20.0° only"
    planned = _locate_mode(mech, scene, [make_ring(0, 1, centres[0], centres[1], 1.0, 1.0, 0.0,
                                                   why)])
    assert why in planned["where"] and "neck_fillet" not in planned["where"]
