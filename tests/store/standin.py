"""A cheap stand-in for ``lmee_hpc.pipeline.run_scene`` used by the queue and CLI tests.

Same signature and return type; the numbers are synthetic (ΔΩ/Ω0 = g·(λ² − 1) with g depending
on k). Environment knobs for tests:

* ``LMEE_STANDIN_SLEEP``: seconds to sleep per load step (default 0);
* ``LMEE_STANDIN_MARK``: a folder; each call appends ``<run-hash-of-scene> <pid>`` to
  ``calls.txt`` there (to count executions across processes);
* a scene with ``loading.steps == 7`` fails with NEWTON_DIVERGED;
* a scene with ``loading.steps == 9`` raises a plain RuntimeError (an unexpected error);
* ``outputs.fields`` gives synthetic fields (:func:`synthetic_fields`) in the layout of
  :mod:`lmee_hpc.physics.fields`.
"""

from __future__ import annotations

import hashlib
import math
import os
import time

import numpy as np

from lmee_hpc.errors import NewtonDiverged
from lmee_hpc.result import RunResult, StepRecord


def synthetic_fields(lambdas) -> dict:
    """Fields of two tetrahedra of liquid metal sharing a face and one tetrahedron of elastomer,
    stretched homogeneously along x: u = (λ − 1)·x, φ = x, |j| = 1/λ, det F = 1."""
    lm_x = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    lm_t = np.array([[0, 1, 2, 3], [1, 2, 3, 4]], dtype=np.int64)
    el_x = np.array([[0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=float)
    el_t = np.array([[0, 1, 2, 3]], dtype=np.int64)

    def u(x, lam):
        return np.stack([(lam - 1.0) * x[:, 0], 0 * x[:, 1], 0 * x[:, 2]], axis=1)

    out = {"format": "lmee-fields-1", "lambda": np.asarray(lambdas, dtype=float), "mirror": "z",
           "lm": {"geometry": lm_x, "topology": lm_t, "steps": {}},
           "elastomer": {"geometry": el_x, "topology": el_t, "steps": {}}}
    for i, lam in enumerate(lambdas):
        out["lm"]["steps"][str(i)] = {
            "displacement": u(lm_x, lam), "pressure": np.full(5, -0.01 * i),
            "potential": lm_x[:, 0].copy(), "current_density": np.full(2, 1.0 / lam),
            "det_F": np.ones(2)}
        out["elastomer"]["steps"][str(i)] = {
            "displacement": u(el_x, lam), "pressure": np.full(4, 0.1 * i), "det_F": np.ones(1)}
    return out


def run_scene(spec, comm, progress=None):
    g = spec.geometry
    n = spec.loading.steps
    mark = os.environ.get("LMEE_STANDIN_MARK")
    if mark:
        key = hashlib.sha256(spec.model_dump_json().encode()).hexdigest()
        with open(os.path.join(mark, "calls.txt"), "a") as f:
            f.write(f"{key} {os.getpid()}\n")
    if n == 7:
        raise NewtonDiverged("synthetic divergence at λ = 1.1", lam=1.1)
    if n == 9:
        raise RuntimeError("synthetic unexpected error")
    sleep = float(os.environ.get("LMEE_STANDIN_SLEEP", "0"))
    k = getattr(g, "k", 1.7)
    gain = 0.5 + 0.5 * k / 2.0
    seed = getattr(g, "seed", 0) or 0
    gain *= 1.0 + 0.01 * ((seed * 7919) % 11 - 5)
    lam_max = spec.loading.lambda_max
    steps, omega0 = [], 1.0 / (spec.material.sigma * g.radius)
    for i in range(n + 1):
        lam = 1.0 + (lam_max - 1.0) * i / n
        dR = gain * (lam * lam - 1.0)
        stress = spec.material.mu * (lam - lam ** -2)
        steps.append(StepRecord(lam=lam, omega=omega0 * (1 + dR), dR=dR, stress=stress,
                                stress_dimless=stress / spec.material.mu, lm_pressure=[0.01 * i],
                                lm_pressure_spread=[0.0], newton_iterations=3))
        if i > 0:
            if sleep:
                time.sleep(sleep)
            if progress is not None:
                progress(i, n, lam)
    theta = getattr(g, "theta", None)
    gamma = 1.0 / math.tan(math.radians(theta)) if theta else math.inf
    return RunResult(
        family=g.family, params={"k": k}, radius=g.radius, mu=spec.material.mu,
        sigma=spec.material.sigma, length=6 * g.radius, omega0=omega0, omega0_dimless=1.0,
        gauge_factor=2.0 * gain, gauge_fit="synthetic", lambda_max=lam_max,
        dR_at_lambda_max=steps[-1].dR, secant_at_lambda_max=steps[-1].dR / (lam_max - 1.0),
        gamma=gamma, gamma_path=gamma, tortuosity=1.0 + 0.1 * k, n_necks=2, neck_radii=[0.5, 0.5],
        n_droplets=3, adjusted_pairs=[], steps=steps, dofs={"u": 100, "p": 20, "phi": 50},
        cells=500, h=spec.mesh.h, symmetry=[], timings={"geometry": 0.001, "mesh": 0.002,
                                                        "mechanics": 0.003,
                                                        "electrostatics": 0.001},
        wall_time_s=0.01, versions={"standin": "1"}, solver_options={}, ranks=comm.size,
        memory_peak_mb=10.0, checks={"newton": "ok"},
        fields=synthetic_fields([s.lam for s in steps]) if spec.outputs.fields else {})
