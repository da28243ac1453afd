"""Stiff and extreme cases (LM stiffness ratios, thin and heavy necks, large stretch, absolute
scales): each converges with its quality checks passing (named in the assertions) or fails with
the expected class."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from lmee_hpc.errors import LmeeError
from lmee_hpc.pipeline import run_scene

from .scenes import spec


def _quality_ok(r):
    """The quality checks of a converged run: Newton converged (implied: a step is only
    recorded when it converged), min det F > 0, LM volume kept, LM pressure uniform, no NaN."""
    assert r.checks["min_det_f"] > 0.0
    assert r.checks["max_lm_volume_change"] < 1e-6
    assert r.checks["max_lm_pressure_spread"] < 1e-3
    for s in r.steps:
        assert all(map(lambda v: v == v, (s.omega, s.dR, s.stress)))  # no NaN


def test_scaling_leaves_the_dimensionless_answer_unchanged():
    """R × 1e-6 and μ × 1e4 (and R = 1 m, μ = 1 kPa vs R = 1 µm, μ = 10 MPa): ΔΩ/Ω0 equal to
    1e-8; Ω0 scales as 1/(σR) and the stress as μ."""
    geo = {"family": "linear", "n": 1, "k": 1.7}
    base = run_scene(spec({**geo, "radius": 1.0}, material={"mu": 1e3}))
    small = run_scene(spec({**geo, "radius": 1e-6}, material={"mu": 1e7}))
    for a, b in zip(base.steps, small.steps):
        assert b.dR == pytest.approx(a.dR, rel=1e-8, abs=1e-12)
        assert b.stress / 1e7 == pytest.approx(a.stress / 1e3, rel=1e-8)
    assert small.omega0 * 1e-6 == pytest.approx(base.omega0 * 1.0, rel=1e-8)
    _quality_ok(small)


@pytest.mark.parametrize("k, lam", [(1.95, 1.1), (1.99, 1.05)])
def test_thin_necks_converge(k, lam):
    """Necks of radius 0.22 R and 0.10 R. At k = 1.99 the stretch is kept to 5 %: beyond ~10 %
    Newton fails (NaN from an inverted neck element) on some meshes — reported, not hidden."""
    r = run_scene(spec({"family": "linear", "n": 1, "k": k}, lambda_max=lam, steps=2, h=0.4))
    _quality_ok(r)
    assert r.neck_radii and min(r.neck_radii) < 0.25


def test_heavy_overlap_k_half():
    r = run_scene(spec({"family": "linear", "n": 2, "k": 0.5}, lambda_max=1.2, steps=2, h=0.5))
    _quality_ok(r)
    assert 0.0 < r.dR_at_lambda_max < 1.2 ** 2 - 1 + 0.05


def test_steep_sawtooth_theta_85():
    r = run_scene(spec({"family": "sawtooth", "n": 2, "k": 1.7, "theta": 85.0},
                       lambda_max=1.1, steps=2, h=0.5))
    _quality_ok(r)


def test_large_stretch_lambda_3_cylinder():
    r = run_scene(spec({"family": "cylinder", "length": 4.0}, lambda_max=3.0, steps=4, h=0.5))
    _quality_ok(r)
    assert r.dR_at_lambda_max == pytest.approx(8.0, rel=1e-4)


def test_coarse_mesh_h_equals_R():
    r = run_scene(spec({"family": "linear", "n": 1, "k": 1.5}, lambda_max=1.2, steps=2, h=1.0,
                       mesh={"h_far": 2.0}))
    _quality_ok(r)


@pytest.mark.parametrize("ratio", [1e-3, 1e-6])
def test_soft_solid_stiffness_contrast(ratio):
    """μ_LM/μ from 1e-3 down to 1e-6 (soft-solid model)."""
    r = run_scene(spec({"family": "linear", "n": 1, "k": 1.7}, lambda_max=1.2, steps=2, h=0.6,
                       material={"lm_model": "soft_solid", "lm_ratio": ratio}))
    assert r.checks["min_det_f"] > 0.0
    assert r.checks["max_lm_volume_change"] < 1e-6


def test_non_touching_droplets_rejected_naming_the_field():
    with pytest.raises(ValidationError) as err:
        spec({"family": "linear", "n": 2, "k": 2.0})
    assert "k" in str(err.value) and "touch" in str(err.value)


def test_too_large_stretch_fails_classified_not_nan():
    """λ = 10 on a thin-neck chain with few cut-backs allowed: it must end in a classified
    failure (never a NaN stored, never a hang)."""
    s = spec({"family": "linear", "n": 1, "k": 1.9}, lambda_max=10.0, steps=1, h=0.6,
             loading={"lambda_max": 10.0, "steps": 1, "max_cutbacks": 3})
    try:
        r = run_scene(s)
    except LmeeError as exc:
        assert exc.failure_class in {"NEWTON_DIVERGED", "ELEMENT_INVERTED",
                                     "LINEAR_SOLVER_FAILED", "QUALITY_CHECK_FAILED"}
        assert "λ" in exc.message
    else:
        _quality_ok(r)


def test_folding_advice_names_what_is_left_to_change():
    """A fold with every neck rounded does not advise rounding them; with a sharp neck it does."""
    from types import SimpleNamespace

    from lmee_hpc.physics.stepping import _remedies

    def mech(*rhos):
        return SimpleNamespace(ms=SimpleNamespace(rims=[SimpleNamespace(rho=r) for r in rhos]))

    rounded = _remedies(mech(0.15, 0.12))
    assert "neck_fillet" not in rounded and "mesh.neck_refinement" in rounded
    assert "rounded already" in rounded
    assert "mesh.neck_fillet" in _remedies(mech(0.15, 0.0))
    assert "mesh.neck_fillet" in _remedies(SimpleNamespace())  # no mesh information: both
    # a neck the rim plan left sharp (a shallow crease here) is not one to round
    planned = SimpleNamespace(ms=SimpleNamespace(rims=[
        SimpleNamespace(rho=0.15, reason=""),
        SimpleNamespace(rho=0.0, reason="no rim: the crease turns by 20.0° only")]))
    text = _remedies(planned)
    assert "neck_fillet" not in text and "1 cannot" in text and "rounded already" in text


def test_a_fold_says_where_it_is():
    """A converged state with det F ≤ 0 at every try: the failure names the most folded cell
    (det F, phase, reference position) and, from the scene, the nearest neck circle."""
    from types import SimpleNamespace

    import numpy as np

    from lmee_hpc.errors import ElementInverted
    from lmee_hpc.physics.mechanics import NewtonOutcome
    from lmee_hpc.physics.stepping import advance
    from lmee_hpc.pipeline import _locate_fold

    site = {"det_f": -0.02, "at": [1.0, 0.52, 0.0], "phase": "elastomer"}
    mech = SimpleNamespace(
        initial_guess=lambda *a: None, set_stretch=lambda lam: None, restore=lambda: None,
        accept=lambda: None, newton=lambda: NewtonOutcome(True, 3, 1e-12, "converged"),
        min_det_f=lambda: -0.02, fold_site=lambda: dict(site),
        ms=SimpleNamespace(rims=[SimpleNamespace(rho=0.15)]))
    with pytest.raises(ElementInverted) as info:
        advance(mech, 1.0, 1.1, [1.0], min_increment=1e-3, max_cutbacks=3)
    exc = info.value
    assert "det F = -0.02, is in the elastomer at (1.000, 0.520, 0.000) R" in exc.message
    # two droplets 1.7 R apart along x: neck circle of radius 0.527 R in the plane x = 1
    scene = SimpleNamespace(centres=np.array([[0.15, 0.0, 0.0], [1.85, 0.0, 0.0]]),
                            radii=np.ones(2), links=np.array([[0, 1]]))
    _locate_fold(exc, scene)
    assert exc.context["fold_site"]["neck"] == [0, 1]
    assert exc.context["fold_site"]["neck_distance"] == pytest.approx(0.527 - 0.52, abs=2e-3)
    assert "from the neck circle of droplets 0 and 1" in exc.message


@pytest.mark.mpi
def test_fold_site_of_a_block_is_an_elastomer_cell():
    """The locator on a real mesh (serial and on 2 ranks): at rest det F = 1 everywhere, and the
    cell it names lies inside the box."""
    from mpi4py import MPI

    from lmee_hpc.physics.mechanics import Mechanics

    from .scenes import block_scene

    ms = block_scene(MPI.COMM_WORLD)
    mech = Mechanics(ms)
    site = mech.fold_site()
    assert site["det_f"] == pytest.approx(1.0, abs=1e-12)
    assert site["phase"] == "elastomer"
    assert all(lo <= x <= hi for x, lo, hi in zip(site["at"], ms.box_lo, ms.box_hi))
    mech.destroy()
