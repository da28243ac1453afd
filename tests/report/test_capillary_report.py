"""``lmee report capillary``: G against γ_s/(μR) per scene and reference (synthetic results)."""

from __future__ import annotations

import csv

import pytest

from svc import lmee

pytestmark = pytest.mark.serial


def _pipeline(spec, comm, progress=None):
    """G = 2 + γ̂/10 (pre-loaded), 2 − γ̂/10 (relaxed); the relaxed γ̂ = 10 run fails; the
    pre-loaded γ̂ = 1 run reports an unstable reference."""
    import dataclasses

    import standin
    from lmee_hpc.errors import NewtonDiverged
    from lmee_hpc.pipeline import elastocapillary_number

    g = elastocapillary_number(spec)
    relaxed = spec.material.capillary_reference == "relaxed"
    if relaxed and g == 10.0:
        raise NewtonDiverged("synthetic: the reference state did not converge", lam=1.0)
    res = standin.run_scene(spec, comm, progress)
    checks = dict(res.checks)
    if g > 0:
        checks["capillary_reference"] = {"negative_modes": 2 if (g == 1.0 and not relaxed) else 0}
    return dataclasses.replace(res, gauge_factor=2.0 + (-g if relaxed else g) / 10.0,
                               checks=checks, elastocapillary_number=g)


def test_capillary_report_places_every_run_on_the_elastocapillary_axis(store, db_url, tmp_path):
    from lmee_hpc.spec.job import job_from_data
    from lmee_hpc.store import queue
    from lmee_hpc.worker import run_worker

    # μR = 2e5 Pa × 5e-6 m = 1 N/m: γ̂ equals surface_tension in N/m
    job, _ = job_from_data({
        "name": "cap", "geometry": {"family": "linear", "n": 2, "radius": 5e-6},
        "material": {"mu": 2e5}, "loading": {"lambda_max": 1.2, "steps": 2},
        "sweep": {"zip": {"material.surface_tension": [0.0, 1.0, 10.0, 1.0, 10.0],
                          "material.capillary_reference": ["preloaded", "preloaded",
                                                           "preloaded", "relaxed",
                                                           "relaxed"]}}})
    queue.submit(store, job, job.expand())
    s = run_worker(store=store, pipeline=_pipeline, idle_exit=True, lease_s=5, rich=False,
                   poll_s=0.05, install_signals=False)
    assert (s.done, s.failed) == (4, 1)
    out = tmp_path / "rep"
    r = lmee("report", "capillary", "--job", "cap", "--db", db_url, "--out", out)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "capillary.csv").open()))
    got = {(r["reference"], float(r["gamma_s_over_mu_R"])): r for r in rows}
    assert set(got) == {("preloaded", 0.0), ("preloaded", 1.0), ("preloaded", 10.0),
                        ("relaxed", 1.0), ("relaxed", 10.0)}
    assert float(got[("preloaded", 10.0)]["G"]) == pytest.approx(3.0)
    assert float(got[("relaxed", 1.0)]["G"]) == pytest.approx(1.9)
    failed = got[("relaxed", 10.0)]
    assert (failed["state"], failed["failure_class"], failed["G"]) == ("FAILED",
                                                                       "NEWTON_DIVERGED", "")
    assert got[("preloaded", 1.0)]["reference_negative_modes"] == "2"
    assert {r["scene"] for r in rows} == {"linear k=1.7 n=2"}
    assert (out / "capillary.png").read_bytes()[:4] == b"\x89PNG"
    assert "NEWTON_DIVERGED" in (out / "capillary.txt").read_text()
    assert all(float(r["wall_time_s"]) >= 0.0 for r in rows)  # failed runs: their attempt
