"""Conversion of a :class:`~lmee_hpc.result.RunResult` into SQL rows (scalars, curve points)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ..result import RunResult

_SCALARS = ("omega0", "omega0_dimless", "gauge_factor", "gauge_fit", "gamma", "gamma_path",
            "tortuosity", "n_necks", "n_droplets", "lambda_max", "dR_at_lambda_max",
            "secant_at_lambda_max", "error_estimate", "error_method", "cells", "h", "radius",
            "mu", "length", "ranks", "memory_peak_mb", "percolates", "wall_time_s")
_RECORD_DROP = set(_SCALARS) | {"steps", "fields", "timings"}


def _num(v: Any) -> Any:
    """NaN never reaches the database: it becomes NULL (±inf is kept; γ = ∞ is meaningful)."""
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def result_row(result: "RunResult", arrays_path: str | None) -> dict[str, Any]:
    """Scalar columns of the ``results`` table (see :class:`~lmee_hpc.store.models.Result`)."""
    row = {name: _num(getattr(result, name)) for name in _SCALARS}
    row["dofs"] = int(sum(result.dofs.values())) if result.dofs else None
    row["timings"] = {k: float(v) for k, v in result.timings.items()}
    d = result.to_dict()
    row["record"] = {k: v for k, v in d.items() if k not in _RECORD_DROP}
    row["arrays_path"] = arrays_path
    return row


def curve_rows(result: "RunResult") -> list[dict[str, Any]]:
    """One row per accepted load step; step 0 is always the reference state λ = 1.

    When the pipeline's first record is not at λ = 1, the reference point is added from Ω0
    (ΔΩ/Ω0 = 0, unloaded: stress 0), which is exact by definition.
    """
    rows = []
    steps = list(result.steps)
    if not steps or abs(steps[0].lam - 1.0) > 1e-12:
        rows.append(dict(step=0, lam=1.0, omega=_num(result.omega0), dR=0.0, stress=0.0,
                         stress_dimless=0.0, min_det_f=1.0, lm_volume_change=0.0,
                         newton_iterations=0, cutbacks=0, electro_iterations=None))
    for s in steps:
        rows.append(dict(step=len(rows), lam=s.lam, omega=_num(s.omega), dR=_num(s.dR),
                         stress=_num(s.stress), stress_dimless=_num(s.stress_dimless),
                         min_det_f=_num(s.min_det_f), lm_volume_change=_num(s.lm_volume_change),
                         newton_iterations=s.newton_iterations, cutbacks=s.cutbacks,
                         electro_iterations=s.electro_iterations))
    return rows
