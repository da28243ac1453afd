"""End-to-end small scenes per family with pinned numbers, the k-sweep of linear chains, and
the half (mirror) model against the full model."""

from __future__ import annotations

import pytest

from lmee_hpc.pipeline import run_scene

from .scenes import spec

#: Pinned on Debian 12 (gmsh 4.8, DOLFINx 0.5.2), h = 0.6 R, λ_max = 1.2 in 2 steps. Tolerance 5 %:
#: Debian 13's gmsh makes a different mesh of the same CAD, and at h = 0.6 R the discretisation
#: error of Ω0 is a few per cent (C7); ΔΩ/Ω0 is a ratio and varies less.
PINNED = {
    "linear": ({"family": "linear", "n": 2}, 1.924372, [0.20176, 0.42358]),
    "sawtooth": ({"family": "sawtooth", "n": 2}, 1.690023, [0.160323, 0.311217]),
    "rectangular": ({"family": "rectangular", "m": 1, "p": 1}, 1.554788, [0.190854, 0.398986]),
    "diamond": ({"family": "diamond", "n": 1}, 0.881847, [0.176037, 0.35483]),
    "tetrahedral": ({"family": "tetrahedral", "n": 1}, 0.672171, [0.198728, 0.411432]),
    "pentahedral": ({"family": "pentahedral", "n": 1}, 0.580529, [0.222597, 0.46893]),
    "custom": ({"family": "custom", "centres": [[0, 0, 0], [1.6, 0.5, 0], [3.2, 0, 0]]},
               1.793418, [0.187234, 0.383993]),
}


#: The horseshoe (k₁ = k₂ = 1.7, θ₁ = 90°, θ₂ = 80°, its unlinked 1.995 R pairs moved apart to
#: 2.1 R by the near-tangent rule), pinned the same way but to λ = 1.1 in one step: its second
#: step to 1.2 needs two cut-backs and ~40 Newton iterations (~5 min at h = 0.6 R).
HORSESHOE = ({"family": "horseshoe", "k1": 1.7, "k2": 1.7, "theta1": 90.0, "theta2": 80.0},
             4.693794, [0.061655])


@pytest.mark.slow
def test_horseshoe_end_to_end_pinned():
    geometry, omega0, dR = HORSESHOE
    r = run_scene(spec(geometry, lambda_max=1.1, steps=1))
    assert r.omega0_dimless == pytest.approx(omega0, rel=0.05)
    assert [s.dR for s in r.steps] == pytest.approx(dR, rel=0.05)
    assert len(r.adjusted_pairs) == 2 and r.gamma_path is not None
    assert r.checks["min_det_f"] > 0 and r.checks["max_lm_volume_change"] < 1e-6


@pytest.mark.parametrize("name", sorted(PINNED))
def test_family_end_to_end_pinned(name):
    geometry, omega0, dR = PINNED[name]
    r = run_scene(spec(geometry))
    assert r.omega0_dimless == pytest.approx(omega0, rel=0.05)
    assert [s.dR for s in r.steps] == pytest.approx(dR, rel=0.05)
    assert r.family == name and r.gamma_path is not None and r.tortuosity >= 1.0 - 1e-12
    assert r.checks["min_det_f"] > 0 and r.checks["max_lm_volume_change"] < 1e-6


def test_linear_chains_below_pouillet():
    """ΔΩ/Ω0 of linear chains at λ = 1.3 for k ∈ {1.2, 1.5, 1.7} lies below λ² − 1 = 0.69."""
    for k in (1.2, 1.5, 1.7):
        r = run_scene(spec({"family": "linear", "n": 2, "k": k}, lambda_max=1.3, steps=3, h=0.4))
        assert r.dR_at_lambda_max < 1.3 ** 2 - 1.0, k


def test_rounded_chains_below_pouillet_for_every_k():
    """With the neck edges rounded (mesh.neck_fillet = 0.1 R) all four spacings of the issue
    lie below λ² − 1 = 0.69 at λ = 1.3 (h = 0.4 R), on stable paths. Measured (Debian 12):
    0.6757, 0.6632, 0.6579, 0.6777 for k = 1.2, 1.5, 1.7, 1.9 — decreasing up to k = 1.7, not
    at 1.9 (see the xfail below for sharp necks)."""
    for k in (1.2, 1.5, 1.7, 1.9):
        r = run_scene(spec({"family": "linear", "n": 2, "k": k}, lambda_max=1.3, steps=3, h=0.4,
                           mesh={"neck_fillet": 0.1}))
        assert r.dR_at_lambda_max < 1.3 ** 2 - 1.0, k
        assert r.checks["stability"]["max_negative_modes"] == 0, k


def test_thin_neck_with_rounded_rim_is_mesh_converged():
    """k = 1.9 (neck radius 0.31 R) with the rim rounded (ρ = 0.1 R): halving the neck cells
    (neck_refinement 0.5 → 0.25) moves ΔΩ/Ω0(1.1) by < 0.5 %, and it stays below λ² − 1.
    Measured (Debian 12): 0.20426 and 0.20434 (4e-4). The tolerance, 0.5 %, is a third of what
    the same refinement does to the sharp rim (0.2293 → 0.2326, 1.4 %; see the xfail below),
    so the test tells a converged rim from an unconverged one."""
    values = []
    for refinement in (0.5, 0.25):
        r = run_scene(spec({"family": "linear", "n": 2, "k": 1.9}, lambda_max=1.1, steps=2,
                           h=0.4, mesh={"neck_fillet": 0.1, "neck_refinement": refinement}))
        assert r.checks["stability"]["max_negative_modes"] == 0
        assert not any("sharp rims" in w for w in r.warnings)
        values.append(r.dR_at_lambda_max)
    assert values[1] == pytest.approx(values[0], rel=5e-3)
    assert max(values) < 1.1 ** 2 - 1.0


def test_thin_sharp_necks_are_flagged():
    """A sharp k = 1.9 neck (0.31 R < THIN_NECK) gets the rim warning, a k = 1.7 one does not."""
    thin = run_scene(spec({"family": "linear", "n": 2, "k": 1.9}, lambda_max=1.05, steps=1))
    assert any("sharp rims" in w and "0.312 R" in w for w in thin.warnings), thin.warnings
    thick = run_scene(spec({"family": "linear", "n": 2, "k": 1.7}, lambda_max=1.05, steps=1))
    assert not any("sharp rims" in w for w in thick.warnings)


def test_thin_neck_warning_says_when_rims_cannot_be_rounded():
    """A random cluster's thin necks get the warning without advice it could not follow (its
    fillet rings reach other droplets, which the submit check refuses)."""
    from lmee_hpc.geometry import build_scene
    from lmee_hpc.pipeline import _thin_neck_warning
    s = spec({"family": "random", "Lx": 6.0, "Ly": 6.0, "Lz": 6.0, "phi": 0.35, "seed": 0})
    (warning,) = _thin_neck_warning(s, build_scene(s.geometry))
    assert "cannot have them here" in warning and "would reach droplet" in warning


@pytest.mark.xfail(strict=True, reason="measured: k = 1.9 gives ΔΩ/Ω0 = 0.780 > λ² − 1 at "
                   "λ = 1.3 (h = 0.4 R; k = 1.2, 1.5, 1.7: 0.674, 0.662, 0.661), and already "
                   "0.229 > 0.21 at λ = 1.1 on a stable state, growing under neck refinement; "
                   "open question on the solver issue")
def test_linear_chains_decrease_with_k():
    """The issue's expectation. Measured at λ = 1.3, h = 0.4 R (2026-12-14, Debian 12):
    k = 1.2, 1.5, 1.7, 1.9 give 0.6739, 0.6619, 0.6610, 0.7797 (λ² − 1 = 0.69). The first three
    are stable equilibria at every step; the k = 1.9 chain is unstable from λ = 1.3 (6 negative
    modes, the softest on a neck circle). Its excess over Pouillet is not that instability: at
    λ = 1.1, on stable states, it gives 0.2293, 0.2326, 0.2370 with neck cells of 0.16, 0.10,
    0.05 R (neck radius 0.31 R; λ² − 1 = 0.21), Ω0·σR rising 3.443 → 3.468 → 3.481 as the
    energy bound says it must: the constriction-dominated chain thins at its neck faster than a
    wire. The excess is the sharp rim of the neck (the soft-solid model gives it too: 0.2275):
    rounding the rim by ρ = 0.05, 0.1, 0.15, 0.2 R gives 0.2131, 0.2043, 0.2012, 0.1991 (at
    ρ = 0.1 R converged under neck refinement, test above). With ρ = 0.1 R all four lie below λ² − 1 (test above) but k = 1.9 stays above
    k = 1.7; with ρ = 0.2 R the two are equal within the discretisation error (±1e-3 at
    λ = 1.3; bench/RESULTS.md). Kept as a strict xfail so that a change that makes it pass is
    noticed."""
    values = []
    for k in (1.2, 1.5, 1.7, 1.9):
        r = run_scene(spec({"family": "linear", "n": 2, "k": k}, lambda_max=1.3, steps=3, h=0.4))
        values.append(r.dR_at_lambda_max)
    assert all(v < 1.3 ** 2 - 1.0 for v in values)
    assert all(a > b for a, b in zip(values, values[1:]))


def test_half_and_full_models_agree():
    """A planar scene (sawtooth: mirror plane z = 0) solved on the half model and on the full
    model: same Ω0 and ΔΩ/Ω0 within the discretisation error (2 %: the two meshes differ)."""
    geo = {"family": "sawtooth", "n": 2}
    half = run_scene(spec(geo, h=0.6))
    full = run_scene(spec(geo, h=0.6, mesh={"symmetry": "none"}))
    assert half.symmetry == ["z"] and full.symmetry == []
    assert half.dofs["mechanics"] < 0.6 * full.dofs["mechanics"]
    assert half.omega0_dimless == pytest.approx(full.omega0_dimless, rel=0.02)
    assert [s.dR for s in half.steps] == pytest.approx([s.dR for s in full.steps], rel=0.02)
