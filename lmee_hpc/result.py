"""Typed result of one run: every per-run output (Ω(λ), ΔΩ/Ω0, G, stress, checks, costs, versions).

Units: resistances Ω in ohm, stresses in Pa, lengths in m; every dimensional quantity also has a
dimensionless twin (lengths / R, stresses / μ, Ω·σ·R), so scaled scenes compare directly.

The finite-element Ω_h comes from the electrostatic energy, Ω_h = V²/∫σ∇φ_h·∇φ_h. A conforming
discretisation over-estimates the conductance, so Ω_h ≤ Ω (a lower bound on the exact resistance).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class StepRecord:
    """One accepted load step (all dimensionless except where named).

    Attributes:
        lam: applied stretch λ.
        omega: resistance Ω(λ), ohm.
        dR: ΔΩ/Ω0 = Ω(λ)/Ω0 − 1.
        stress: nominal stress P_xx = reaction force / reference cross-section, Pa.
        stress_dimless: P_xx / μ.
        lm_pressure: mean LM pressure per LM cluster / μ.
        lm_pressure_spread: (max − min)/μ of the LM pressure per cluster (uniformity check).
        min_det_f: smallest det F at quadrature points (> 0: no inversion).
        lm_volume_change: (v − V)/V of the liquid metal (≈ 0 for an incompressible fluid).
        newton_iterations: Newton iterations of this step (summed over cut-back attempts).
        cutbacks: Δλ halvings needed for this step.
        electro_iterations: CG iterations of the electrostatic solve.
        krylov_iterations: FGMRES iterations of the mechanics linear solves of this step
            (0 with the direct solver).
        omega_upper: upper bound of Ω(λ) from the dual (flux) solve, ohm (None unless
            ``outputs.resistance_bounds``): Ω_h = ``omega`` ≤ Ω ≤ ``omega_upper`` for the
            electrostatics of the meshed, deformed liquid metal.
    """

    lam: float
    omega: float
    dR: float
    stress: float
    stress_dimless: float
    lm_pressure: list[float] = field(default_factory=list)
    lm_pressure_spread: list[float] = field(default_factory=list)
    min_det_f: float = 1.0
    lm_volume_change: float = 0.0
    newton_iterations: int = 0
    cutbacks: int = 0
    electro_iterations: int = 0
    krylov_iterations: int = 0
    omega_upper: float | None = None


@dataclass
class RunResult:
    """Everything one run produced. ``to_dict()`` is JSON-safe (inf/nan become strings)."""

    family: str
    params: dict[str, Any]
    radius: float                      # R, m
    mu: float                          # μ, Pa
    sigma: float                       # S/m
    length: float                      # L, m
    omega0: float                      # Ω at λ = 1, ohm
    omega0_dimless: float              # Ω0·σ·R
    gauge_factor: float | None         # G = d(ΔΩ/Ω0)/dλ at λ = 1 (fit: see pipeline docs)
    gauge_fit: str
    lambda_max: float
    dR_at_lambda_max: float | None
    secant_at_lambda_max: float | None  # (ΔΩ/Ω0)/(λ_max − 1)
    gamma: float                       # the family's own γ
    gamma_path: float | None
    tortuosity: float | None
    n_necks: int | None
    neck_radii: list[float]
    n_droplets: int
    adjusted_pairs: list[dict[str, Any]]
    steps: list[StepRecord]
    dofs: dict[str, int]
    cells: int
    h: float                           # characteristic element size at LM surfaces, in R
    symmetry: list[str]                # mirror planes used ("y", "z"); [] = full model
    timings: dict[str, float]          # seconds per stage
    wall_time_s: float
    versions: dict[str, str]
    solver_options: dict[str, Any]
    ranks: int
    memory_peak_mb: float              # max over ranks of the peak resident set size of this run
    checks: dict[str, Any]             # quality checks and their outcome
    error_estimate: float | None = None  # |f_h − f∞| of the quantity in error_detail
    error_method: str | None = None    # how: see lmee_hpc.errorest ("richardson", …); None: none
    error_detail: dict[str, Any] = field(default_factory=dict)  # quantity, levels, order, reason
    percolates: bool = True
    cpu_time_s: float | None = None    # CPU seconds of the run, summed over its ranks
    warnings: list[str] = field(default_factory=list)
    #: the rim of every neck: droplets i, j, rim radius rho (R; 0 = sharp), the sharp neck
    #: radius a and the waist r_f − ρ of the rounded neck (R), and why ρ is lower than asked
    neck_rims: list[dict[str, Any]] = field(default_factory=list)
    #: guaranteed intervals of the electrostatic part (see pipeline.resistance_bounds): Ω0 and
    #: per step Ω (ohm) and ΔΩ/Ω0, G; empty unless ``outputs.resistance_bounds``
    resistance_bounds: dict[str, Any] = field(default_factory=dict)
    #: error estimate per quantity (omega0, dR_at_lambda_max, gauge_factor): value, error,
    #: method, order, uncertainty, reason; see lmee_hpc.errorest
    errors: dict[str, Any] = field(default_factory=dict)
    surface_tension: float = 0.0         # γ_s of the LM–elastomer interface, N/m
    elastocapillary_number: float = 0.0  # γ_s/(μR)
    fields: dict[str, Any] = field(default_factory=dict, repr=False)  # arrays for HDF5, if asked

    def curve(self) -> list[dict[str, float]]:
        """Curve points as plain dicts (keys: lambda, dR, omega, stress, stress_dimless)."""
        return [{"lambda": s.lam, "dR": s.dR, "omega": s.omega, "stress": s.stress,
                 "stress_dimless": s.stress_dimless} for s in self.steps]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("fields")
        return _json_safe(d)


def _json_safe(v):
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v
