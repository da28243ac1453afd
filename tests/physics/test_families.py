"""End-to-end small scenes per family with pinned numbers, the k-sweep of linear chains, and
the half (mirror) model against the full model."""

from __future__ import annotations

import pytest

from lmee_hpc.pipeline import run_scene

from .scenes import spec

#: Pinned on Debian 12 (gmsh 4.8, DOLFINx 0.5.2), default rims (ρ = 0.15 R), h = 0.6 R,
#: λ_max = 1.2 in 2 steps. Tolerance 5 %:
#: Debian 13's gmsh makes a different mesh of the same CAD, and at h = 0.6 R the discretisation
#: error of Ω0 is a few per cent (C7); ΔΩ/Ω0 is a ratio and varies less.
PINNED = {
    "linear": ({"family": "linear", "n": 2}, 1.737051, [0.19941, 0.41818]),
    "sawtooth": ({"family": "sawtooth", "n": 2}, 1.489877, [0.165158, 0.326707]),
    "rectangular": ({"family": "rectangular", "m": 1, "p": 1}, 1.393268, [0.187274, 0.390729]),
    "diamond": ({"family": "diamond", "n": 1}, 0.78387, [0.182851, 0.372859]),
    "tetrahedral": ({"family": "tetrahedral", "n": 1}, 0.598563, [0.202905, 0.421941]),
    "pentahedral": ({"family": "pentahedral", "n": 1}, 0.528849, [0.219387, 0.461601]),
    "custom": ({"family": "custom", "centres": [[0, 0, 0], [1.6, 0.5, 0], [3.2, 0, 0]]},
               1.633138, [0.187615, 0.387686]),
}


#: The horseshoe (k₁ = k₂ = 1.7, θ₁ = 90°, θ₂ = 80°, its unlinked 1.995 R pairs moved apart to
#: 2.1 R by the near-tangent rule), pinned the same way but to λ = 1.1 in one step: its second
#: step to 1.2 needs two cut-backs and ~40 Newton iterations (~5 min at h = 0.6 R).
HORSESHOE = ({"family": "horseshoe", "k1": 1.7, "k2": 1.7, "theta1": 90.0, "theta2": 80.0},
             4.21139, [0.061285])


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
    """Every family with the default rims: each neck keeps ρ = 0.15 R (none of these scenes has
    a rim that must be lowered), the CAD volume check of build_mesh passed (else MESH_FAILED),
    and Ω0 and ΔΩ/Ω0 are those pinned."""
    geometry, omega0, dR = PINNED[name]
    r = run_scene(spec(geometry))
    assert r.neck_rims and all(n["rho"] == 0.15 for n in r.neck_rims)
    assert r.omega0_dimless == pytest.approx(omega0, rel=0.05)
    assert [s.dR for s in r.steps] == pytest.approx(dR, rel=0.05)
    assert r.family == name and r.gamma_path is not None and r.tortuosity >= 1.0 - 1e-12
    assert r.checks["min_det_f"] > 0 and r.checks["max_lm_volume_change"] < 1e-6


def test_linear_chains_below_pouillet():
    """ΔΩ/Ω0 of linear chains at λ = 1.3 for k ∈ {1.2, 1.5, 1.7} lies below λ² − 1 = 0.69, the
    paths stable, with the default rims."""
    for k in (1.2, 1.5, 1.7):
        r = run_scene(spec({"family": "linear", "n": 2, "k": k}, lambda_max=1.3, steps=3, h=0.4))
        assert r.dR_at_lambda_max < 1.3 ** 2 - 1.0, k
        assert r.checks["stability"]["max_negative_modes"] == 0, k


#: Discretisation error of ΔΩ/Ω0(1.3) of these chains at h = 0.4 R, estimated by the change to
#: h = 0.3 R (measured on Debian 12, default rims ρ = 0.15 R): k = 1.2, 1.5, 1.7, 1.9 give
#: 0.67617, 0.66372, 0.65702, 0.66471 at h = 0.4 R and 0.67572, 0.66330, 0.65669, 0.66543 at
#: h = 0.3 R, so |Δ| ≤ 7.2e-4; the bound used is 1e-3.
K_TREND_ERROR = 1e-3


@pytest.fixture(scope="module")
def k_sweep():
    """ΔΩ/Ω0 at λ = 1.3 of two-link chains, k = 1.2, 1.5, 1.7, 1.9 (h = 0.4 R, default rims)."""
    out = {}
    for k in (1.2, 1.5, 1.7, 1.9):
        r = run_scene(spec({"family": "linear", "n": 2, "k": k}, lambda_max=1.3, steps=3, h=0.4))
        assert r.checks["stability"]["max_negative_modes"] == 0, k
        out[k] = r.dR_at_lambda_max
    return out


@pytest.mark.slow
def test_linear_chains_change_less_as_k_grows_to_1_7(k_sweep):
    """The paper's trend holds from k = 1.2 to 1.7: each step in k lowers ΔΩ/Ω0(1.3) by more
    than the discretisation error K_TREND_ERROR (measured drops 0.0125 and 0.0067)."""
    v = [k_sweep[k] for k in (1.2, 1.5, 1.7)]
    assert all(a - b > K_TREND_ERROR for a, b in zip(v, v[1:])), v


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured with the default rims (ρ = 0.15 R), h = 0.4 R: "
                   "ΔΩ/Ω0(1.3) = 0.6570 at k = 1.7 and 0.6647 at k = 1.9 (0.6567 and 0.6654 at "
                   "h = 0.3 R), a rise of 8e-3, eight times the discretisation error: the thin "
                   "rounded neck of k = 1.9 (waist 0.49 R) pinches under the lateral contraction "
                   "more than the one of k = 1.7 (0.62 R); G 1.894 against 1.908")
def test_linear_chains_change_less_as_k_grows_to_1_9(k_sweep):
    """The paper's statement at its thinnest neck: ΔΩ/Ω0(1.3) does not increase from k = 1.7 to
    1.9 beyond the discretisation error K_TREND_ERROR. Kept as a strict expected failure so that
    a change of the model that makes it pass is noticed."""
    assert k_sweep[1.9] <= k_sweep[1.7] + K_TREND_ERROR


def test_thin_neck_with_rounded_rim_is_mesh_converged():
    """k = 1.9 (sharp neck radius 0.31 R) with the default rim: halving the neck cells
    (neck_refinement 0.5 → 0.25) moves ΔΩ/Ω0(1.1) by < 0.5 %, and it stays below λ² − 1. The
    tolerance, 0.5 %, is a third of what the same refinement does to the sharp rim (0.2293 →
    0.2326, 1.4 %), so the test tells a converged rim from an unconverged one."""
    values = []
    for refinement in (0.5, 0.25):
        r = run_scene(spec({"family": "linear", "n": 2, "k": 1.9}, lambda_max=1.1, steps=2,
                           h=0.4, mesh={"neck_refinement": refinement}))
        assert r.checks["stability"]["max_negative_modes"] == 0
        assert not any("sharp rims" in w for w in r.warnings)
        values.append(r.dR_at_lambda_max)
    assert values[1] == pytest.approx(values[0], rel=5e-3)
    assert max(values) < 1.1 ** 2 - 1.0


def test_thin_sharp_necks_are_flagged():
    """A sharp k = 1.9 neck (neck_fillet 0; 0.31 R < THIN_NECK) gets the rim warning; a k = 1.7
    one does not, nor does a rounded k = 1.9 neck (the default)."""
    thin = run_scene(spec({"family": "linear", "n": 2, "k": 1.9}, lambda_max=1.05, steps=1,
                          mesh={"neck_fillet": 0.0}))
    assert any("sharp rims" in w and "0.312 R" in w for w in thin.warnings), thin.warnings
    thick = run_scene(spec({"family": "linear", "n": 2, "k": 1.7}, lambda_max=1.05, steps=1,
                           mesh={"neck_fillet": 0.0}))
    assert not any("sharp rims" in w for w in thick.warnings)
    rounded = run_scene(spec({"family": "linear", "n": 2, "k": 1.9}, lambda_max=1.05, steps=1))
    assert not any("sharp rims" in w for w in rounded.warnings)
    assert all(n["rho"] == 0.15 and n["waist"] > n["a"] for n in rounded.neck_rims)


def test_half_and_full_models_agree():
    """A planar scene (sawtooth: mirror plane z = 0) solved on the half model and on the full
    model: same Ω0 and ΔΩ/Ω0 within the discretisation error (2 %: the two meshes differ).

    The half model carries half the volume plus the unknowns on its mirror plane, which at this
    coarse mesh and with the rims' finer cells there are many: measured 0.596 of the full
    model's mechanics unknowns on Debian 12 (gmsh 4.11) and 0.613 on Debian 13 (gmsh 4.13);
    a model that ignored the mirror would be near 1."""
    geo = {"family": "sawtooth", "n": 2}
    half = run_scene(spec(geo, h=0.6))
    full = run_scene(spec(geo, h=0.6, mesh={"symmetry": "none"}))
    assert half.symmetry == ["z"] and full.symmetry == []
    assert half.dofs["mechanics"] < 0.65 * full.dofs["mechanics"]
    assert half.omega0_dimless == pytest.approx(full.omega0_dimless, rel=0.02)
    assert [s.dR for s in half.steps] == pytest.approx([s.dR for s in full.steps], rel=0.02)
