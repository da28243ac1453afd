"""A stand-in pipeline whose numbers depend on the mesh size, for convergence-study tests.

``run_scene`` is :func:`standin.run_scene` with ΔΩ/Ω0 at λ_max (and Ω0, for λ_max = 1 scenes)
replaced by a manufactured sequence in h = ``mesh.h``:

* default: f(h) = F_INF + C·h², so Richardson recovers p = 2 and f∞ = F_INF exactly;
* ``LMEE_STANDIN_LEVELS=wiggle``: a non-monotone sequence (the estimator refuses);
* ``LMEE_STANDIN_LEVELS=steep``: f(h) = F_INF + C·h⁸ (observed order 8, out of range).

Ω0 (λ_max = 1) is OMEGA_INF·(1 + C·h²).
"""

from __future__ import annotations

import dataclasses
import math
import os

import standin

F_INF, C, OMEGA_INF = 0.3, 0.05, 2.0


def value(h: float, kind: str = "smooth") -> float:
    if kind == "wiggle":  # differences alternate in sign between levels
        return F_INF + 0.01 * math.cos(math.log2(0.3 / h) * math.pi) * h
    if kind == "steep":
        return F_INF + C * h ** 8
    return F_INF + C * h * h


def run_scene(spec, comm, progress=None):
    kind = os.environ.get("LMEE_STANDIN_LEVELS", "smooth")
    lam_max = spec.loading.lambda_max
    if lam_max == 1.0:  # the plain stand-in divides by λ_max − 1
        spec = spec.model_copy(update={"loading": spec.loading.model_copy(
            update={"lambda_max": 1.2})})
    res = standin.run_scene(spec, comm, progress)
    h = spec.mesh.h
    if lam_max == 1.0:
        return dataclasses.replace(res, lambda_max=1.0, dR_at_lambda_max=0.0,
                                   secant_at_lambda_max=None, steps=res.steps[:1],
                                   omega0=OMEGA_INF * (1 + C * h * h))
    return dataclasses.replace(res, dR_at_lambda_max=value(h, kind))
