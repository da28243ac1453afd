"""A stand-in pipeline with a known optimum, for the optimisation tests.

G = 1 + ((θ − 47°)/20°)² + 4·(k − 1.6)² on sawtooth scenes (one load step, so G is the secant
ΔΩ/Ω0(λ₁)/(λ₁ − 1)); other families: G = 1 + 4·(k − 1.6)². Its minimum, G = 1, is at
θ = 47°, k = 1.6. Each result carries a two-level-style estimate of ΔΩ/Ω0 at λ_max of
``LMEE_STANDIN_ERR`` (default 1e-4; "none": no estimate).

``LMEE_STANDIN_SLEEP``: seconds to sleep per run; ``LMEE_STANDIN_MARK``: a folder, each call
appends ``<scene hash> <pid>`` to ``calls.txt`` there (to count executions across processes).
``LMEE_STANDIN_TOGETHER``: seconds a run waits (before its sleep) for a run of another process
to be in progress too (``running.<pid>`` files in the mark folder), so that whether two workers
run at once depends on what is queued, not on how busy the machine is.
"""

from __future__ import annotations

import hashlib
import os
import time

from lmee_hpc.result import RunResult, StepRecord


def gauge(g) -> float:
    k = getattr(g, "k", 1.7)
    theta = getattr(g, "theta", None)
    G = 1.0 + 4.0 * (k - 1.6) ** 2
    if theta is not None:
        G += ((theta - 47.0) / 20.0) ** 2
    return G


def run_scene(spec, comm, progress=None):
    g = spec.geometry
    mark = os.environ.get("LMEE_STANDIN_MARK")
    if mark:
        key = hashlib.sha256(spec.model_dump_json().encode()).hexdigest()
        with open(os.path.join(mark, "calls.txt"), "a") as f:
            f.write(f"{key} {os.getpid()}\n")
    sleep = float(os.environ.get("LMEE_STANDIN_SLEEP", "0"))
    together = float(os.environ.get("LMEE_STANDIN_TOGETHER", "0"))
    running = os.path.join(mark, f"running.{os.getpid()}") if mark and together else None
    if running:
        open(running, "w").close()
        end = time.monotonic() + together
        while (sum(n.startswith("running.") for n in os.listdir(mark)) < 2
               and time.monotonic() < end):
            time.sleep(0.01)
    try:
        if sleep:
            time.sleep(sleep)
    finally:
        if running:
            os.remove(running)
    lam = spec.loading.lambda_max
    G = gauge(g)
    dR = G * (lam - 1.0)
    omega0 = 1.0 / (spec.material.sigma * g.radius)
    n = spec.loading.steps  # ΔΩ/Ω0 = G·(λ − 1) at every step
    steps = [StepRecord(lam=l, omega=omega0 * (1 + G * (l - 1)), dR=G * (l - 1), stress=1.0,
                        stress_dimless=1.0)
             for l in (1.0 + (lam - 1.0) * i / n for i in range(n + 1))]
    if progress is not None:
        progress(1, 1, lam)
    err = os.environ.get("LMEE_STANDIN_ERR", "1e-4")
    est = {} if err == "none" else dict(
        error_estimate=float(err), error_method="two_level(p=2)",
        error_detail={"quantity": "dR_at_lambda_max"})
    return RunResult(
        family=g.family, params={}, radius=g.radius, mu=spec.material.mu,
        sigma=spec.material.sigma, length=6 * g.radius, omega0=omega0, omega0_dimless=1.0,
        gauge_factor=G, gauge_fit="secant over the first step" if n == 1 else "quadratic", lambda_max=lam,
        dR_at_lambda_max=dR, secant_at_lambda_max=G, gamma=1.0, gamma_path=1.0,
        tortuosity=1.0, n_necks=2, neck_radii=[0.5, 0.5], n_droplets=3, adjusted_pairs=[],
        steps=steps, dofs={"u": 100}, cells=50, h=spec.mesh.h, symmetry=[],
        timings={"total": 0.01}, wall_time_s=0.01, versions={}, solver_options={},
        ranks=comm.size, memory_peak_mb=1.0, checks={}, **est)
