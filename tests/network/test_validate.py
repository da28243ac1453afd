"""The network model against the finite elements, and the error estimate a network run takes
from that comparison, through the real store and CLI.

The "finite-element" runs come from a synthetic pipeline whose curves are known: a straight
chain of spacing k has ΔΩ/Ω0 = (1 + c(k))(λ² − 1), Ω0 = s(k)·Ω0,net and G = 2(1 + c(k)), where
the affine network gives λ² − 1, Ω0,net and G = 2 exactly (Pouillet). So every difference the
validation stores is known in closed form: ΔΩ/Ω0 network − FEM = −c(λ² − 1), and so on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmee_hpc.network.model import run_network
from lmee_hpc.network.validate import compare, latest_validation, save_validation, summarise
from lmee_hpc.result import RunResult, StepRecord
from lmee_hpc.spec.job import RunSpec, job_from_data
from lmee_hpc.store import queue
from lmee_hpc.worker import run_worker

pytestmark = pytest.mark.serial

C = {1.5: 0.1, 1.7: 0.2, 1.9: 0.4}   # FEM above the network by the factor 1 + c(k)
S = {1.5: 1.1, 1.7: 1.3, 1.9: 0.9}   # Ω0,FEM / Ω0,net


def _net(k, lam_max=1.5, steps=5):
    return run_network(RunSpec.model_validate({
        "geometry": {"family": "linear", "k": k, "n": 4},
        "loading": {"lambda_max": lam_max, "steps": steps}, "solver": {"model": "network"}}),
        validated=False)


def synthetic_fem(spec, comm, progress=None):
    g, ld = spec.geometry, spec.loading
    c, om0 = C[g.k], S[g.k] * _net(g.k).omega0
    lams = [1 + (ld.lambda_max - 1) * i / ld.steps for i in range(1, ld.steps + 1)]
    steps = [StepRecord(lam=lam, omega=om0 * (1 + (1 + c) * (lam * lam - 1)),
                        dR=(1 + c) * (lam * lam - 1), stress=0.0, stress_dimless=0.0)
             for lam in lams]
    return RunResult(family=g.family, params={}, radius=g.radius, mu=1.0, sigma=1.0, length=1.0,
                     omega0=om0, omega0_dimless=om0, gauge_factor=2 * (1 + c), gauge_fit="-",
                     lambda_max=ld.lambda_max, dR_at_lambda_max=steps[-1].dR,
                     secant_at_lambda_max=None, gamma=math.inf, gamma_path=math.inf,
                     tortuosity=1.0, n_necks=4, neck_radii=[], n_droplets=5, adjusted_pairs=[],
                     steps=steps, dofs={}, cells=0, h=0.4, symmetry=[], timings={},
                     wall_time_s=1.0, versions={}, solver_options={}, ranks=1,
                     memory_peak_mb=0.0, checks={})


def _fem_job(store):
    job, _ = job_from_data({"name": "val-linear", "geometry": {"family": "linear", "n": 4},
                            "loading": {"lambda_max": 1.5, "steps": 5},
                            "sweep": {"grid": {"k": [1.5, 1.7, 1.9]}}})
    queue.submit(store, job, job.expand())
    run_worker(store=store, pipeline=synthetic_fem, idle_exit=True, lease_s=5, rich=False,
               poll_s=0.05, install_signals=False)


def _rms(v):
    return math.sqrt(sum(x * x for x in v) / len(v))


def test_validation_stores_the_measured_differences(store):
    _fem_job(store)
    rows = compare(store, ["val-linear"], "affine")
    assert len(rows) == 3
    st = summarise(rows)["linear"]
    cs = list(C.values())
    for lam in (1.1, 1.3, 1.5):
        m = st["dR"][f"{lam:g}"]
        assert m["n"] == 3
        assert m["bias"] == pytest.approx(-np.mean(cs) * (lam * lam - 1), rel=1e-9)
        assert m["rms"] == pytest.approx(_rms(cs) * (lam * lam - 1), rel=1e-9)
        assert m["worst"] == pytest.approx(max(cs) * (lam * lam - 1), rel=1e-9)
    rel = [1 / s - 1 for s in S.values()]
    assert st["omega0_rel"]["rms"] == pytest.approx(_rms(rel), rel=1e-9)
    assert st["omega0_rel"]["bias"] == pytest.approx(np.mean(rel), rel=1e-9)
    assert st["G"]["rms"] == pytest.approx(2 * _rms(cs), rel=1e-6)
    assert st["droplets"] == [5, 5] and len(st["jobs"]) == 1
    vid = save_validation(store, "affine", "linear", st)
    assert save_validation(store, "affine", "linear", st) == vid  # idempotent
    assert latest_validation(store, "affine", "linear")["validation_id"] == vid
    assert latest_validation(store, "affine", "sawtooth") is None


def test_a_network_run_takes_its_error_from_the_validation(store):
    _fem_job(store)
    cs = list(C.values())

    def run(lam_max, steps, family="linear"):
        geo = ({"family": "linear", "k": 1.6, "n": 4} if family == "linear" else
               {"family": "sawtooth", "k": 1.7, "theta": 30.0, "n": 4})
        return run_network(RunSpec.model_validate({
            "geometry": geo, "loading": {"lambda_max": lam_max, "steps": steps},
            "solver": {"model": "network"}}), store=store)

    # before a validation: ΔΩ/Ω0 has the affine law's own spread, G no number and the reason
    r = run(1.5, 5)
    assert r.error_method == "affine_vs_eshelby"
    assert r.errors["gauge_factor"]["error"] is None
    assert "lmee network validate" in r.errors["gauge_factor"]["reason"]

    save_validation(store, "affine", "linear", summarise(compare(store, ["val-linear"],
                                                                  "affine"))["linear"])
    r = run(1.5, 5)
    assert r.error_method == "validated_discrepancy"
    assert r.error_estimate == pytest.approx(_rms(cs) * 1.25, rel=1e-9)
    e = r.errors
    assert e["dR_at_lambda_max"]["bias"] == pytest.approx(-np.mean(cs) * 1.25, rel=1e-9)
    assert e["gauge_factor"]["error"] == pytest.approx(2 * _rms(cs), rel=1e-6)
    assert e["omega0"]["error"] == pytest.approx(
        _rms([1 / s - 1 for s in S.values()]) * r.omega0, rel=1e-9)
    assert not e["dR_at_lambda_max"]["extrapolated"] and not r.warnings
    # between validated stretches: linear in λ (1.35 halfway between 1.3 and 1.4)
    r = run(1.35, 7)
    assert r.error_estimate == pytest.approx(_rms(cs) * (0.69 + 0.96) / 2, rel=1e-9)
    # beyond them: in proportion to λ − 1, flagged and warned
    r = run(2.0, 4)
    assert r.error_estimate == pytest.approx(_rms(cs) * 1.25 * 2, rel=1e-9)
    assert r.errors["dR_at_lambda_max"]["extrapolated"]
    assert any("extrapolated" in w for w in r.warnings)
    # another family has no validation of its own
    assert run(1.5, 5, "sawtooth").error_method == "affine_vs_eshelby"


def test_validate_command_prints_and_stores(store):
    from svc import lmee
    _fem_job(store)
    out = lmee("network", "validate", "--job", "val-linear", "--law", "affine", "--dry-run",
               "--db", store.url)
    assert out.returncode == 0, out.stderr
    assert "linear" in out.stdout and "(not stored)" in out.stdout
    assert latest_validation(store, "affine", "linear") is None
    out = lmee("network", "validate", "--job", "val-linear", "--law", "affine", "--db", store.url)
    assert out.returncode == 0, out.stderr
    vid = latest_validation(store, "affine", "linear")["validation_id"]
    assert vid in out.stdout
    out = lmee("network", "validate", "--job", "val-linear", "--law", "law-0123456789abcdef",
               "--db", store.url)
    assert out.returncode == 2 and "law-0123456789abcdef" in out.stderr
    out = lmee("network", "show", "affine", "--db", store.url)
    assert out.returncode == 0, out.stderr
    assert vid in out.stdout and '"family": "linear"' in out.stdout


def test_network_and_fem_agree_on_a_new_random_cluster_within_the_validation_error():
    """A small random cluster that is not in the validation ensemble (φ = 0.3, seed 18 of the
    `network-validation-random` box, 9 droplets): the affine network's ΔΩ/Ω0 at λ = 1.1 lies
    within the worst difference that ensemble measured there, 0.082 (docs/network.md, 17
    clusters, same mesh h = 0.6 R; bias −0.051, RMS 0.054), and below the finite elements',
    as on all 17. Measured: FEM 0.1632, network 0.1325 (difference 0.031)."""
    from lmee_hpc.pipeline import run_scene

    geo = {"family": "random", "Lx": 5.0, "Ly": 4.0, "Lz": 4.0, "margin": 1.0, "a_min": 0.3,
           "phi": 0.3, "seed": 18}
    out = {}
    for model in ("network", "fem"):
        spec = RunSpec.model_validate({"geometry": geo,
                                       "loading": {"lambda_max": 1.1, "steps": 1},
                                       "mesh": {"h": 0.6, "h_far": 1.5},
                                       "solver": {"mechanics": "direct", "model": model}})
        out[model] = run_scene(spec)
    fem, net = out["fem"].steps[-1].dR, out["network"].steps[-1].dR
    assert out["fem"].n_droplets == out["network"].n_droplets == 9
    assert 0.0 < fem - net < 0.082
